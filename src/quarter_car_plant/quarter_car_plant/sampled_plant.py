"""The plant's side of the rig timeline, one sample at a time (offline simulator and plant node).

docs/architecture.md "Rig timeline": at sample k (t_k = k / rate_hz) the rig has the plant
state x_k, the road sample (r_k, r'_k) and the controller's answer u_k = step(t_k, x_k, dt).
``SampledPlant.advance(u_k, r_k, r'_k)`` applies u_{k-d} (``delay_steps`` = d extra samples of
transport delay; ``initial_command`` while no delayed command exists yet), held constant over
[t_k, t_{k+1}) with the road held first-order, r(t_k + s) = r_k + r'_k s, and moves to k + 1.
Every command is first clipped to +-``command_limit`` (the servo amplifier's saturation,
``servovalve.COMMAND_LIMIT``); ``clipped_steps`` counts the samples where that changed it.

The offline simulator and the lockstep ROS plant node both step through this class, so given
the same commands and road samples they produce the same states bit for bit.

Command profiles (``compensation = "profile"``, suspension_controllers.delay_compensation): a
command may be a tuple (or list) of M = substeps floats, sub-command m held over RK4 substep m
of the period it is applied in (``QuarterCarPlant.step_profile``); each sub-command is clipped,
the delay line holds profiles as they came, and ``applied_command`` (what PlantState and the
simulator's ``u_applied`` record) is the profile's first sub-command, the command at t_k
(``command_sample``); the whole profile is ``applied_profile``. Only the single plant takes
profiles; a batch plant holds one command per period.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Generic, Protocol, Sequence, TypeVar, overload

import numpy as np

from quarter_car_plant.numeric_types import Flag, FloatArray, FloatOrArray, IntArray, Real
from quarter_car_plant.plant import check_finite_command
from quarter_car_plant.servovalve import COMMAND_LIMIT, CommandProfile

_Command_contra = TypeVar("_Command_contra", float, FloatArray, contravariant=True)


class SteppablePlant(Protocol[_Command_contra]):
    """A plant ``SampledPlant`` can drive: one (``QuarterCarPlant``, float commands) or a batch
    (``BatchQuarterCarPlant``, one command per member)."""

    t: float

    def step(self, u: _Command_contra | float, dt: float, r0: _Command_contra | float = ...,
             r_rate: _Command_contra | float = ...) -> FloatArray:
        """Hold ``u`` [V] for ``dt`` [s] with the road r0 + r_rate s; return the new physical state."""
        ...


ProfileLike = CommandProfile | list[float]
"""A command profile as a controller may give it: a tuple or a list of sub-commands [V]."""


def sample_time(k: int, rate_hz: float) -> float:
    """t_k = k / rate_hz [s]: computed from the index, never accumulated, so no drift."""
    return k / rate_hz


def check_rate(rate_hz: float) -> float:
    """``rate_hz`` as a float; ``ValueError`` unless it is a finite positive rate [Hz]."""
    rate_hz = float(rate_hz)
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be a finite positive rate [Hz], got {rate_hz!r}")
    return rate_hz


def check_command_limit(limit: float) -> float:
    """``limit`` as a float; ``ValueError`` unless it is a finite positive voltage [V]."""
    value = float(limit)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"command_limit must be a finite positive voltage [V], got {value!r}")
    return value


@overload
def clip_command(command: float, limit: float) -> tuple[float, bool]: ...
@overload
def clip_command(command: FloatArray, limit: float) -> tuple[FloatArray, Flag]: ...
def clip_command(command: Real, limit: float) -> tuple[Real, Flag]:
    """(command clipped to [-limit, limit], where it was clipped); floats stay floats, bit for bit."""
    if isinstance(command, float):
        if command > limit:
            return limit, True
        if command < -limit:
            return -limit, True
        return command, False
    clipped = np.clip(command, -limit, limit)
    return clipped, clipped != command


def is_profile(command: object) -> bool:
    """A command profile is a tuple or list of sub-commands (a batch command is an array)."""
    return isinstance(command, (tuple, list))


def command_sample(command: FloatOrArray | float | ProfileLike) -> FloatOrArray | float:
    """The value a record keeps for a command: a profile's first sub-command (the command at the
    start of its period, as a held command is), any other command as it is."""
    return command[0] if isinstance(command, (tuple, list)) else command


def clip_profile(profile: Sequence[float], limit: float) -> tuple[CommandProfile, bool]:
    """(every sub-command finite-checked and clipped to [-limit, limit], whether any was clipped)."""
    subs = tuple(float(c) for c in profile)
    if not subs:
        raise ValueError("a command profile needs at least one sub-command")
    if not all(math.isfinite(c) for c in subs):
        raise ValueError(f"valve command must be finite, got the profile {subs!r}")
    clipped = tuple(clip_command(c, limit)[0] for c in subs)
    return clipped, clipped != subs


def check_delay(delay_steps: float) -> int:
    """``delay_steps`` as an int; ``ValueError`` unless it is a whole number >= 0 [samples]."""
    if isinstance(delay_steps, bool) or int(delay_steps) != delay_steps or delay_steps < 0:
        raise ValueError(f"delay_steps must be an integer >= 0 [samples], got {delay_steps!r}")
    return int(delay_steps)


class SampledPlant(Generic[FloatOrArray]):
    """A plant (``QuarterCarPlant`` or ``BatchQuarterCarPlant``) driven at a fixed sample rate.

    ``SampledPlant[float]`` drives one plant, ``SampledPlant[FloatArray]`` a batch (its counts
    and flags then per member).
    """

    def __init__(
        self,
        plant: SteppablePlant[FloatOrArray],
        rate_hz: float,
        delay_steps: int = 0,
        initial_command: FloatOrArray | float = 0.0,
        command_limit: float = COMMAND_LIMIT,
    ) -> None:
        self.plant: SteppablePlant[FloatOrArray] = plant
        self.rate_hz = check_rate(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.delay_steps = check_delay(delay_steps)
        self.command_limit = check_command_limit(command_limit)
        check_finite_command(initial_command)
        self.initial_command: FloatOrArray | float = clip_command(initial_command, self.command_limit)[0]
        self.clipped_steps: int | IntArray = 0  # per batch member for array commands
        self.last_clipped: Flag = False
        self.k = 0
        self.applied_command: FloatOrArray | float = initial_command
        # the whole applied command (a profile's tuple)
        self.applied_profile: FloatOrArray | float | CommandProfile = initial_command
        self._pending: deque[FloatOrArray | float | CommandProfile] = deque(
            [initial_command] * self.delay_steps)
        self._validate_commands = not getattr(plant, "allow_divergence", False)

    @property
    def t(self) -> float:
        """t_k of the current sample [s]."""
        return sample_time(self.k, self.rate_hz)

    def reset(self, k: int = 0) -> None:
        """Back to sample k with an empty delay line (the plant's state is reset separately)."""
        self.k = int(k)
        self.applied_command = self.initial_command
        self.applied_profile = self.initial_command
        self._pending = deque([self.initial_command] * self.delay_steps)
        self.plant.t = self.t

    def next_applied_command(self, command: FloatOrArray | ProfileLike) -> FloatOrArray | float:
        """The command ``advance(command, ...)`` would hold over [t_k, t_{k+1}) (clipped; a profile's
        first sub-command, ``command_sample``)."""
        if self.delay_steps:
            return command_sample(self._pending[0])
        if isinstance(command, (tuple, list)):
            return clip_command(float(command[0]), self.command_limit)[0]
        return clip_command(command, self.command_limit)[0]

    def advance(self, command: FloatOrArray | ProfileLike, road_height: FloatOrArray | float,
                road_rate: FloatOrArray | float) -> FloatArray:
        """Take u_k and (r_k, r'_k), integrate to t_{k+1} with u_{k-d} held; return x_{k+1}."""
        clipped: FloatOrArray | CommandProfile
        if isinstance(command, (tuple, list)):
            if not hasattr(self.plant, "step_profile"):
                raise ValueError("this plant takes one command per period, not a command profile")
            clipped, self.last_clipped = clip_profile(command, self.command_limit)
        else:
            if self._validate_commands:
                # reject here, not d samples later when the command would reach the plant
                check_finite_command(command)
            clipped, self.last_clipped = clip_command(command, self.command_limit)
        self.clipped_steps = self.clipped_steps + self.last_clipped
        applied: FloatOrArray | float | CommandProfile
        if self.delay_steps:
            self._pending.append(clipped)
            applied = self._pending.popleft()
        else:
            applied = clipped
        if isinstance(applied, tuple):
            state: FloatArray = self.plant.step_profile(  # type: ignore[attr-defined]
                applied, self.dt, road_height, road_rate)
        else:
            state = self.plant.step(applied, self.dt, road_height, road_rate)
        self.applied_command = command_sample(applied)
        self.applied_profile = applied
        self.k += 1
        self.plant.t = self.t
        return state
