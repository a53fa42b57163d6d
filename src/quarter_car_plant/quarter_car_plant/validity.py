"""Is the plant still physical? The monitor behind a run's ``diverged`` and ``limit_exceeded``.

Pure logic, no ROS. Two kinds of finding, checked on every state the plant reaches:

- ``limit_exceeded``: the suspension travel |x1 - x3| went beyond ``travel_limit`` (the actuator's
  stroke; 8 cm in the paper). The model has no end stop, so the run goes on, but a real rig
  would have hit its bump stop: such a run is invalid.
- ``diverged``: a value no real quarter-car reaches: non-finite, a body or wheel more than
  ``POSITION_LIMIT`` from equilibrium, a load pressure beyond ``PRESSURE_LIMIT_FACTOR`` times the
  supply pressure, a spool beyond its stop. The plant stops there (the rig's emergency stop).

The load pressure may exceed the supply pressure in this model: with the valve closed the
actuator is a stiff hydraulic spring (the passive run reaches 5.7 P_s on the paper's bump,
the laws 0.8-1.8 P_s; ``rig simulate`` at 10 kHz). 20 P_s (about 2000 bar) is past the burst
rating of any hydraulic component, so a pressure there is a numerical failure, not a load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from quarter_car_plant.parameters import PlantParameters

POSITION_LIMIT = 1.0  # [m] |x1|, |x3| beyond this: the road profiles stay within 0.1 m
PRESSURE_LIMIT_FACTOR = 20.0  # |P_L| beyond this many supply pressures is non-physical
SPOOL_MARGIN = 1.0 + 1e-9  # the spool is clamped to its stop; beyond it by more is a failure


@dataclass
class ValidityMonitor:
    """Checks states one at a time; keeps the first reason of each kind and the largest travel."""

    params: PlantParameters
    limit_exceeded: bool = False
    diverged: bool = False
    max_abs_travel: float = 0.0
    limit_reason: str = ""
    divergence_reason: str = ""

    def check(self, step: int, x: Sequence[float]) -> str:
        """Check state x_k; returns the divergence reason ("" if the state is physical)."""
        x1, _x2, x3, _x4, x5, x6 = (float(v) for v in x)
        if not all(math.isfinite(float(v)) for v in x):
            return self._diverge(step, f"non-finite state {tuple(float(v) for v in x)}")
        travel = abs(x1 - x3)
        if travel > self.max_abs_travel:
            self.max_abs_travel = travel
        if travel > self.params.travel_limit and not self.limit_exceeded:
            self.limit_exceeded = True
            self.limit_reason = (
                f"suspension travel {travel:.4f} m beyond the {self.params.travel_limit:g} m limit "
                f"at step {step}"
            )
        if max(abs(x1), abs(x3)) > POSITION_LIMIT:
            return self._diverge(
                step, f"body/wheel position ({x1:.3g}, {x3:.3g}) m beyond +-{POSITION_LIMIT:g} m"
            )
        if abs(x5) > PRESSURE_LIMIT_FACTOR * self.params.p_s:
            return self._diverge(
                step, f"load pressure {x5:.3g} Pa beyond {PRESSURE_LIMIT_FACTOR:g} x supply pressure"
            )
        if abs(x6) > self.params.spool_limit * SPOOL_MARGIN:
            return self._diverge(step, f"spool {x6:.3g} m beyond its {self.params.spool_limit:g} m stop")
        return ""

    def _diverge(self, step: int, what: str) -> str:
        if not self.diverged:
            self.diverged = True
            self.divergence_reason = f"diverged at step {step}: {what}"
        return self.divergence_reason
