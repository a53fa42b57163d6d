"""LQR: a linear state feedback u = -K x designed with python-control on the plant at rest.

Design (``design_gain``): ``control.lqr(A, B, Q, R)`` on the rest linearisation
(``linear_model.rest_linearisation`` of the *nominal* plant the law believes), with the cost

    J = integral of  q_acc a_b^2 + q_travel (x1 - x3)^2 + q_wheel x3^2 + q_body x1^2 + r_u u^2  dt

a_b = A[1] x the body acceleration (no direct term: u reaches the body through the spool and the
pressure), so Q = C^T diag(q_acc, q_travel, q_wheel, q_body) C with the rows of C those four
outputs, and R = r_u. The road is unmeasured, so the wheel position x3 stands in for the tyre
deflection x3 - r. The weights are the law's gains (``LqrGains``; defaults below).

Nonlinear parts of the plant, and how the law treats them:

- square-root flow law: the design assumes the rest flow gain sqrt(P_s). The law schedules the
  command on the flow gain at the measured load pressure, u = u_lin sqrt(P_s) / w3c(x5, sgn(u_lin))
  (``servovalve.clamped_flow_factor``), so a spool held at u gives the flow the design expected
  while x5 changes slowly next to the spool. The spool lag (tau) is in the design itself.
- spool stop and amplifier limit: not in the design. The plant clips u at 1 V and the spool at
  1 cm; while clipped the loop is open-loop on that stop, and what K promised does not hold.

Where the design stops holding: when the spool or the command saturates (large bumps at high
q_acc / low r_u), when |x5| approaches P_s (the scheduled gain sqrt(P_s)/w3 grows without bound;
w3c caps it at sqrt(P_s)/0.5), and for plants other than the nominal one (alpha +-5 % changes
theta and so the hydraulic stiffness in A). It has no internal state and no estimate (theta is
the nominal alpha A), and reports xb = x3.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from quarter_car_plant.elementwise import Ops
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.servovalve import clamped_flow_factor, flow_factor
from suspension_baselines.linear_model import rest_linearisation
from suspension_controllers.base import FilterlessController, LawEvaluation
from suspension_controllers.gains import NON_NEGATIVE, POSITIVE, ControllerGains, gain

# the weights count only relative to each other; 1e15 is far beyond any design here (the defaults
# span 1..1e6) and keeps the cost's terms within the digits the Riccati solver works in
WEIGHT_MAX = 1.0e15
WEIGHT_BOUND = ("the weights only count relative to each other; beyond 1e15 the Riccati solution loses "
                "its digits")


@dataclass(frozen=True)
class LqrGains(ControllerGains):
    """The LQR cost weights (the gain K follows from them and the nominal plant)."""

    q_acc: float = gain(1.0, "s^4/m^2", "weight on the body acceleration squared", POSITIVE,
                        WEIGHT_MAX, WEIGHT_BOUND)
    q_travel: float = gain(1.0e4, "1/m^2", "weight on the suspension travel (x1 - x3) squared",
                           NON_NEGATIVE, WEIGHT_MAX, WEIGHT_BOUND)
    q_wheel: float = gain(1.0e4, "1/m^2", "weight on the wheel position x3 squared (tyre deflection "
                          "with r unmeasured)", NON_NEGATIVE, WEIGHT_MAX, WEIGHT_BOUND)
    q_body: float = gain(1.0e2, "1/m^2", "weight on the body position x1 squared", NON_NEGATIVE,
                         WEIGHT_MAX, WEIGHT_BOUND)
    r_u: float = gain(1.0e5, "1/V^2", "weight on the valve command squared", POSITIVE,
                      WEIGHT_MAX, WEIGHT_BOUND)


# rig_1khz: the continuous design does not know the 1 kHz hold and the period of delay; with the
# paper weights it rings there (RMS 8.5 m/s^2 on the bump against 1.6 at 20 kHz). A cheaper command
# and a stiffer travel weight keep it calm (4.2 m/s^2, 5.9 cm of travel).
LqrGains.SETS = {"rig_1khz": {"q_travel": 3.0e5, "q_wheel": 1.0e3, "r_u": 1.0e6}}


def cost_matrices(p: PlantParameters, g: LqrGains) -> tuple[np.ndarray, np.ndarray]:
    """(Q (6, 6), R (1, 1)) of the documented cost for plant ``p``."""
    a, _, _ = rest_linearisation(p)
    outputs = np.array([
        a[1],  # body acceleration
        [1.0, 0.0, -1.0, 0.0, 0.0, 0.0],  # suspension travel
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],  # wheel position
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # body position
    ])
    weights = np.diag([g.q_acc, g.q_travel, g.q_wheel, g.q_body])
    q = outputs.T @ weights @ outputs
    return 0.5 * (q + q.T), np.array([[g.r_u]])  # symmetric to the last bit, as lqr checks


@functools.lru_cache(maxsize=64)
def design_gain(p: PlantParameters, g: LqrGains) -> tuple[float, ...]:
    """K (6 entries, u = -K x, x SI with x5 in Pa) from ``control.lqr`` for plant p and weights g."""
    import control  # python-control: imported when an LQR is first built

    a, b, _ = rest_linearisation(p)
    q, r = cost_matrices(p, g)
    k, _, _ = control.lqr(a, b.reshape(6, 1), q, r)
    gain_row = np.asarray(k, dtype=float).reshape(6)
    if not np.all(np.isfinite(gain_row)):
        raise ValueError(f"LQR design gave a non-finite gain {gain_row} for weights {g}")
    return tuple(float(v) for v in gain_row)


class LinearQuadratic(FilterlessController):
    """u = -K x with K from python-control's lqr, the command scheduled on the flow gain."""

    name = "lqr"
    error_names = ()
    gains_type = LqrGains
    gains: LqrGains

    @property
    def gain_row(self) -> tuple[float, ...]:
        """K of u_lin = -K x for the nominal plant and the gains (designed once per pair)."""
        return design_gain(self.params, self.gains)

    def evaluate(self, x: Sequence[Any], xb: Any, estimator: Any, ops: Ops) -> LawEvaluation:
        p = self.params
        k = self.gain_row
        u_linear = -(k[0] * x[0] + k[1] * x[1] + k[2] * x[2] + k[3] * x[3] + k[4] * x[4] + k[5] * x[5])
        # the flow gain at the measured pressure, on the branch the command opens
        w3c = clamped_flow_factor(flow_factor(x[4], u_linear, p.p_s, ops), ops)
        return LawEvaluation(u_linear * (math.sqrt(p.p_s) / w3c), (), estimator, None)
