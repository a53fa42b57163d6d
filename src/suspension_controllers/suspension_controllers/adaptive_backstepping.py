"""Tuning-function adaptive backstepping (paper eq. 27; Lin & Kanellakopoulos 1996), docs/model.md section 7.

theta = alpha A enters only x5' (regressor -s), so only steps 3-4 change:

    alpha3, L(alpha3), w2 of the backstepping law evaluated with thetahat
    omega3 = -mu s,   omega4 = s (|x6|/(2|w3c|) + dalpha3/dx5),   tau4 = omega3 z3 + omega4 z4
    mu thetahat' = Gamma tau4
    alpha4_TF = alpha4(thetahat) + (s/gamma) (Gamma/mu) tau4,   u = tau alpha4_TF / w3c

V = sum z_i^2/2 + mu (theta - thetahat)^2/(2 Gamma) has
V' = -(c1+e) z1^2 - c2 z2^2 - (c3 + b3 h3^2) z3^2 - (c4 + b4 h4^2) z4^2 for r = 0.

With x held over a sample, tau4 is affine in (xb, thetahat) (z3 and z4 are affine in xb, z4 in
thetahat with slope -s/gamma), so (xb, thetahat) obey a triangular linear ODE; ``advance``
uses its exact solution.
"""

from __future__ import annotations

from typing import Any, Sequence

from quarter_car_plant.elementwise import Ops
from suspension_controllers.backstepping import BacksteppingTerms, backstepping_terms
from suspension_controllers.base import Controller, LawEvaluation
from suspension_controllers.filter_target import advance_filter, filter_rate, relaxation_factor
from suspension_controllers.gains import AdaptiveBacksteppingGains


class AdaptiveBackstepping(Controller):
    """Backstepping with the tuning-function estimate thetahat."""

    name = "adaptive_backstepping"
    error_names = ("z1", "z2", "z3", "z4")
    gains_type = AdaptiveBacksteppingGains
    gains: AdaptiveBacksteppingGains
    adaptive = True

    def _omega4(self, bt: BacksteppingTerms, x6: Any, ops: Ops) -> Any:
        return bt.target.s * (ops.fabs(x6) / (2.0 * ops.fabs(bt.w3c)) + bt.dalpha3_dx5)

    def evaluate(self, x: Sequence[Any], xb: Any, estimator: Any, ops: Ops) -> LawEvaluation:
        p = self.params
        bt = backstepping_terms(x, xb, estimator, self.gains, p, ops, self.batch_kernel)
        s = bt.target.s
        tau4 = -p.mu * s * bt.z3 + self._omega4(bt, x[5], ops) * bt.z4
        thetahat_dot = (self.gains.adaptation_gain / p.mu) * tau4
        alpha4_tf = bt.alpha4 + (s / p.gamma) * thetahat_dot
        u = p.tau * alpha4_tf / bt.w3c
        errors = (bt.target.z1, bt.target.z2, bt.z3, bt.z4)
        return LawEvaluation(u, errors, estimator, (bt, thetahat_dot))

    def internal_rates(self, x: Sequence[Any], xb: Any, estimator: Any, ev: LawEvaluation,
                       ops: Ops) -> tuple[Any, Any]:
        bt, thetahat_dot = ev.aux
        return filter_rate(xb, x[2], bt.target.e), thetahat_dot

    def advance(self, x: Sequence[Any], xb: Any, estimator: Any, ev: LawEvaluation, dt: float,
                ops: Ops) -> tuple[Any, Any]:
        p = self.params
        bt, thetahat_dot = ev.aux
        e = bt.target.e
        s = bt.target.s
        gain = self.gains.adaptation_gain / p.mu
        omega4 = self._omega4(bt, x[5], ops)
        # thetahat' = thetahat_dot + a (thetahat - thetahat_0) + b (xb(t) - xb_0),
        # xb(t) - xb_0 = (xb_0 - x3) (exp(-e t) - 1)
        a = -gain * omega4 * s / p.gamma
        b = gain * (-p.mu * s * bt.dz3_dxb - omega4 * bt.dalpha3_dxb)
        held = relaxation_factor(-a, dt)  # int_0^dt exp(a (dt - t)) dt
        filtered = ops.exp(a * dt) * relaxation_factor(a + e, dt) - held  # same, times exp(-e t) - 1
        return (
            advance_filter(xb, x[2], e, dt, ops),
            estimator + thetahat_dot * held + b * (xb - x[2]) * filtered,
        )
