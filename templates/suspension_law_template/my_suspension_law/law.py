"""My law: a soft skyhook made directly with the spool.

u = -k_v x2 - k_p x5 / P_s: the spool opens against the body velocity x2 (the flow then builds a
force against it), and the load pressure term keeps the force from winding up. Replace
``evaluate`` with your law; keep the signature. Units are SI (x5 in Pa), u in V.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from quarter_car_plant.elementwise import Ops
from suspension_controllers.base import FilterlessController, LawEvaluation
from suspension_controllers.gains import ControllerGains, gain


@dataclass(frozen=True)
class MyLawGains(ControllerGains):
    """Every gain: default, unit, one-line doc, "positive" or "non_negative", upper bound and why."""

    k_v: float = gain(2.0e-3, "V s/m", "spool command per body velocity", "positive",
                      1.0, "at 1 V s/m, 1 cm/s of body velocity already opens the spool to its stop")
    k_p: float = gain(5.0e-3, "V", "spool command per load pressure, relative to P_s", "non_negative",
                      1.0, "at 1 V, P_L = P_s already asks for the amplifier's whole 1 V")


class MyLaw(FilterlessController):
    """u = -k_v x2 - k_p x5 / P_s (no filter, no estimate: xb = x3, theta nominal)."""

    name = "my_law"  # = the entry point's name; ROS parameters are my_law.k_v, my_law.k_p
    error_names = ()  # the law's error coordinates, reported in ControllerStatus
    gains_type = MyLawGains
    gains: MyLawGains

    def evaluate(self, x: Sequence[Any], xb: Any, estimator: Any, ops: Ops) -> LawEvaluation:
        # x: 6 floats (one plant) or 6 arrays (a batch): write it with + - * / and ops.*
        x1, x2, x3, x4, x5, x6 = x
        u = -self.gains.k_v * x2 - self.gains.k_p * x5 / self.params.p_s
        return LawEvaluation(u, (), estimator, None)
