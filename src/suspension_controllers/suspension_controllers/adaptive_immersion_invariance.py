"""Adaptive I&I (paper eq. 38-39), docs/model.md section 6: theta = alpha A unknown.

    beta1 = k sgn(-s) x5,   theta_est = thetahat + beta1
    u = the backstepping law (section 4) evaluated with theta = theta_est
    thetahat' = -k sgn(-s) (-beta x5 - s theta_est + gamma q)

so that z = theta_est - theta* obeys z' = -k |s| z between sign changes of s (beta1 jumps by
2 k x5 when s changes sign). With x held over a sample, thetahat' is affine in thetahat with
slope -k|s|, and the update uses its exact solution.
"""

from __future__ import annotations

from typing import Any, Sequence

from quarter_car_plant.elementwise import Ops
from suspension_controllers.backstepping import backstepping_terms
from suspension_controllers.base import Controller, LawEvaluation
from suspension_controllers.filter_target import advance_filter, filter_rate, relaxation_factor
from suspension_controllers.gains import AdaptiveImmersionInvarianceGains


class AdaptiveImmersionInvariance(Controller):
    """Backstepping with the I&I parameter estimate theta_est = thetahat + beta1(x)."""

    name = "adaptive_ii"
    error_names = ("z1", "z2", "z3", "z4")
    gains_type = AdaptiveImmersionInvarianceGains
    gains: AdaptiveImmersionInvarianceGains
    adaptive = True

    def beta1(self, x: Sequence[Any], ops: Ops) -> Any:
        """k sgn(-s) x5 [Pa/m]."""
        return self.gains.k * ops.sign(x[3] - x[1]) * x[4]

    def estimate(self, x: Sequence[Any], estimator: Any, ops: Ops) -> Any:
        return estimator + self.beta1(x, ops)

    def estimator_from_estimate(self, x: Sequence[Any], theta_hat: Any, ops: Ops) -> Any:
        return theta_hat - self.beta1(x, ops)

    def evaluate(self, x: Sequence[Any], xb: Any, estimator: Any, ops: Ops) -> LawEvaluation:
        theta_est = estimator + self.beta1(x, ops)
        bt = backstepping_terms(x, xb, theta_est, self.gains, self.params, ops, self.batch_kernel)
        u = self.params.tau * bt.alpha4 / bt.w3c
        return LawEvaluation(u, (bt.target.z1, bt.target.z2, bt.z3, bt.z4), theta_est, bt)

    def internal_rates(self, x: Sequence[Any], xb: Any, estimator: Any, ev: LawEvaluation,
                       ops: Ops) -> tuple[Any, Any]:
        bt = ev.aux
        # bt.w2 = -beta x5 - s theta_est + gamma q, the bracket of eq. 38
        thetahat_dot = -self.gains.k * ops.sign(x[3] - x[1]) * bt.w2
        return filter_rate(xb, x[2], bt.target.e), thetahat_dot

    def advance(self, x: Sequence[Any], xb: Any, estimator: Any, ev: LawEvaluation, dt: float,
                ops: Ops) -> tuple[Any, Any]:
        xb_dot, thetahat_dot = self.internal_rates(x, xb, estimator, ev, ops)
        decay = self.gains.k * ops.fabs(ev.aux.target.s)
        return (
            advance_filter(xb, x[2], ev.aux.target.e, dt, ops),
            estimator + thetahat_dot * relaxation_factor(decay, dt),
        )
