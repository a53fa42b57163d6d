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
from typing import Any, Protocol

import numpy as np

from quarter_car_plant.plant import check_finite_command
from quarter_car_plant.servovalve import COMMAND_LIMIT


class SteppablePlant(Protocol):
    t: float

    def step(self, u: Any, dt: float, r0: Any = 0.0, r_rate: Any = 0.0) -> np.ndarray: ...


def sample_time(k: int, rate_hz: float) -> float:
    """t_k = k / rate_hz [s]: computed from the index, never accumulated, so no drift."""
    return k / rate_hz


def check_rate(rate_hz: float) -> float:
    rate_hz = float(rate_hz)
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be a finite positive rate [Hz], got {rate_hz!r}")
    return rate_hz


def check_command_limit(limit: Any) -> float:
    value = float(limit)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"command_limit must be a finite positive voltage [V], got {value!r}")
    return value


def clip_command(command: Any, limit: float) -> tuple[Any, Any]:
    """(command clipped to [-limit, limit], where it was clipped); floats stay floats, bit for bit."""
    if isinstance(command, float):
        if command > limit:
            return limit, True
        if command < -limit:
            return -limit, True
        return command, False
    clipped = np.clip(command, -limit, limit)
    return clipped, clipped != command


def is_profile(command: Any) -> bool:
    """A command profile is a tuple or list of sub-commands (a batch command is an array)."""
    return isinstance(command, (tuple, list))


def command_sample(command: Any) -> Any:
    """The value a record keeps for a command: a profile's first sub-command (the command at the
    start of its period, as a held command is), any other command as it is."""
    return command[0] if is_profile(command) else command


def clip_profile(profile: Any, limit: float) -> tuple[tuple[float, ...], bool]:
    """(every sub-command finite-checked and clipped to [-limit, limit], whether any was clipped)."""
    subs = tuple(float(c) for c in profile)
    if not subs:
        raise ValueError("a command profile needs at least one sub-command")
    if not all(math.isfinite(c) for c in subs):
        raise ValueError(f"valve command must be finite, got the profile {subs!r}")
    clipped = tuple(clip_command(c, limit)[0] for c in subs)
    return clipped, clipped != subs


def check_delay(delay_steps: Any) -> int:
    if isinstance(delay_steps, bool) or int(delay_steps) != delay_steps or delay_steps < 0:
        raise ValueError(f"delay_steps must be an integer >= 0 [samples], got {delay_steps!r}")
    return int(delay_steps)


class SampledPlant:
    """A plant (``QuarterCarPlant`` or ``BatchQuarterCarPlant``) driven at a fixed sample rate."""

    def __init__(
        self,
        plant: SteppablePlant,
        rate_hz: float,
        delay_steps: int = 0,
        initial_command: Any = 0.0,
        command_limit: float = COMMAND_LIMIT,
    ) -> None:
        self.plant = plant
        self.rate_hz = check_rate(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.delay_steps = check_delay(delay_steps)
        self.command_limit = check_command_limit(command_limit)
        check_finite_command(initial_command)
        self.initial_command = clip_command(initial_command, self.command_limit)[0]
        self.clipped_steps: Any = 0  # per batch member for array commands
        self.last_clipped: Any = False
        self.k = 0
        self.applied_command: Any = initial_command
        self.applied_profile: Any = initial_command  # the whole applied command (a profile's tuple)
        self._pending: deque[Any] = deque([initial_command] * self.delay_steps)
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

    def next_applied_command(self, command: Any) -> Any:
        """The command ``advance(command, ...)`` would hold over [t_k, t_{k+1}) (clipped; a profile's
        first sub-command, ``command_sample``)."""
        if self.delay_steps:
            return command_sample(self._pending[0])
        if is_profile(command):
            return clip_command(float(command[0]), self.command_limit)[0]
        return clip_command(command, self.command_limit)[0]

    def advance(self, command: Any, road_height: Any, road_rate: Any) -> np.ndarray:
        """Take u_k and (r_k, r'_k), integrate to t_{k+1} with u_{k-d} held; return x_{k+1}."""
        if is_profile(command):
            if not hasattr(self.plant, "step_profile"):
                raise ValueError("this plant takes one command per period, not a command profile")
            command, self.last_clipped = clip_profile(command, self.command_limit)
        else:
            if self._validate_commands:
                # reject here, not d samples later when the command would reach the plant
                check_finite_command(command)
            command, self.last_clipped = clip_command(command, self.command_limit)
        self.clipped_steps = self.clipped_steps + self.last_clipped
        if self.delay_steps:
            self._pending.append(command)
            applied = self._pending.popleft()
        else:
            applied = command
        if is_profile(applied):
            state: np.ndarray = self.plant.step_profile(  # type: ignore[attr-defined]
                applied, self.dt, road_height, road_rate)
        else:
            state = self.plant.step(applied, self.dt, road_height, road_rate)
        self.applied_command = command_sample(applied)
        self.applied_profile = applied
        self.k += 1
        self.plant.t = self.t
        return state
