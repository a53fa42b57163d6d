"""The passive law of the issue list: u = 0, the servovalve commanded closed.

With the spool centred the piston is locked behind the oil column (a hydraulic spring of
A^2 alpha ~ 5e6 N/m in parallel with K_a and C_a), so this is the "actuator does nothing"
baseline, not a soft passive suspension; ``zero_force`` holds P_L near 0 instead.
"""

from __future__ import annotations

from typing import Any, Sequence

from quarter_car_plant.elementwise import Ops
from suspension_controllers.base import Controller, LawEvaluation
from suspension_controllers.gains import PassiveGains


class Passive(Controller):
    """u = 0 at every sample; no filter (reports xb = x3) and no estimate."""

    name = "passive"
    error_names = ()
    gains_type = PassiveGains

    def evaluate(self, x: Sequence[Any], xb: Any, estimator: Any, ops: Ops) -> LawEvaluation:
        return LawEvaluation(0.0 * x[0], (), estimator, None)

    def advance(self, x: Sequence[Any], xb: Any, estimator: Any, ev: LawEvaluation, dt: float, ops: Ops):
        return x[2], estimator

    def reset(self, x: Any, t: float = 0.0, xb: Any = None, theta_hat: Any = None) -> None:
        super().reset(x, t, xb=None, theta_hat=theta_hat)

    def internal_state(self) -> dict[str, Any]:
        state = super().internal_state()
        state["xb"] = self._last_x[2] if self._last_x is not None else state["xb"]
        return state
