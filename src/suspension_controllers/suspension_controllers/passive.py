"""The passive law: u = 0, the servovalve commanded closed.

With the spool centred the piston is locked behind the oil column (a hydraulic spring of
A^2 alpha ~ 5e6 N/m in parallel with K_a and C_a), so this is the "actuator does nothing"
baseline, not a soft passive suspension; ``zero_force`` holds P_L near 0 instead.
"""

from __future__ import annotations

from typing import Sequence

from quarter_car_plant.elementwise import Ops
from suspension_controllers.base import FilterlessController, LawEvaluation
from suspension_controllers.gains import PassiveGains
from suspension_controllers.values import Value


class Passive(FilterlessController):
    """u = 0 at every sample; no filter (reports xb = x3) and no estimate."""

    name = "passive"
    error_names = ()
    gains_type = PassiveGains

    def evaluate(self, x: Sequence[Value], xb: Value, estimator: Value, ops: Ops) -> LawEvaluation:
        return LawEvaluation(0.0 * x[0], (), estimator, None)
