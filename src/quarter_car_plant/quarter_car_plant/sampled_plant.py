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
    limit = float(limit)
    if not (math.isfinite(limit) and limit > 0.0):
        raise ValueError(f"command_limit must be a finite positive voltage [V], got {limit!r}")
    return limit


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
        self._pending = deque([self.initial_command] * self.delay_steps)
        self.plant.t = self.t

    def next_applied_command(self, command: Any) -> Any:
        """The command ``advance(command, ...)`` would hold over [t_k, t_{k+1}) (clipped)."""
        return self._pending[0] if self.delay_steps else clip_command(command, self.command_limit)[0]

    def advance(self, command: Any, road_height: Any, road_rate: Any) -> np.ndarray:
        """Take u_k and (r_k, r'_k), integrate to t_{k+1} with u_{k-d} held; return x_{k+1}."""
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
        state = self.plant.step(applied, self.dt, road_height, road_rate)
        self.applied_command = applied
        self.k += 1
        self.plant.t = self.t
        return state
