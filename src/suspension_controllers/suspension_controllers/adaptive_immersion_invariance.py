"""Adaptive I&I (paper eq. 38-39), docs/model.md section 6: theta = alpha A unknown.

    beta1 = k sgn(-s) x5,   theta_est = thetahat + beta1
    u = the backstepping law (section 4) evaluated with theta = theta_est
    thetahat' = -k sgn(-s) (-beta x5 - s theta_est + gamma q)

so that z = theta_est - theta* obeys z' = -k |s| z between sign changes of s (beta1 jumps by
2 k x5 when s changes sign). With x held over a sample, thetahat' is affine in thetahat with
slope -k|s|, and the update uses its exact solution. The module functions are the law on floats
or arrays, and what the compiled step compiles.
"""

from __future__ import annotations

from typing import ClassVar, Sequence

from quarter_car_plant.elementwise import Ops
from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.backstepping import backstepping_terms
from suspension_controllers.base import LawEvaluation, LawFunctions, SourcedLaw
from suspension_controllers.filter_target import advance_filter, filter_rate, relaxation_factor
from suspension_controllers.gains import AdaptiveImmersionInvarianceGains
from suspension_controllers.values import TermSets, Value


def beta1(x: Sequence[Value], g: AdaptiveImmersionInvarianceGains, ops: Ops) -> Value:
    """k sgn(-s) x5 [Pa/m]."""
    value: Value = g.k * ops.sign(x[3] - x[1]) * x[4]
    return value


def theta_estimate(x: Sequence[Value], estimator: Value, g: AdaptiveImmersionInvarianceGains,
                   ops: Ops) -> Value:
    """theta_est = thetahat + beta1(x), the theta the law uses."""
    return estimator + beta1(x, g, ops)


def estimator_for(x: Sequence[Value], theta_hat: Value, g: AdaptiveImmersionInvarianceGains,
                  ops: Ops) -> Value:
    """thetahat = theta_est - beta1(x)."""
    return theta_hat - beta1(x, g, ops)


def evaluate_adaptive_immersion_invariance(
    x: Sequence[Value], xb: Value, estimator: Value, p: PlantParameters,
    g: AdaptiveImmersionInvarianceGains, ops: Ops, terms: TermSets,
) -> LawEvaluation:
    """The backstepping law with theta = theta_est."""
    theta_est = estimator + beta1(x, g, ops)
    bt = backstepping_terms(x, xb, theta_est, g, p, ops, terms)
    u = p.tau * bt.alpha4 / bt.w3c
    return LawEvaluation(u, (bt.target.z1, bt.target.z2, bt.z3, bt.z4), theta_est, bt)


def adaptive_immersion_invariance_rates(
    x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, p: PlantParameters,
    g: AdaptiveImmersionInvarianceGains, ops: Ops,
) -> tuple[Value, Value]:
    """(xb', thetahat')."""
    bt = ev.aux
    # bt.w2 = -beta x5 - s theta_est + gamma q, the bracket of eq. 38
    thetahat_dot = -g.k * ops.sign(x[3] - x[1]) * bt.w2
    return filter_rate(xb, x[2], bt.target.e), thetahat_dot


def advance_adaptive_immersion_invariance(
    x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, dt: float, p: PlantParameters,
    g: AdaptiveImmersionInvarianceGains, ops: Ops,
) -> tuple[Value, Value]:
    """(xb, thetahat) after dt: thetahat' is affine in thetahat with slope -k|s|."""
    xb_dot, thetahat_dot = adaptive_immersion_invariance_rates(x, xb, estimator, ev, p, g, ops)
    decay = g.k * ops.fabs(ev.aux.target.s)
    return (
        advance_filter(xb, x[2], ev.aux.target.e, dt, ops),
        estimator + thetahat_dot * relaxation_factor(decay, dt),
    )


class AdaptiveImmersionInvariance(SourcedLaw):
    """Backstepping with the I&I parameter estimate theta_est = thetahat + beta1(x)."""

    name = "adaptive_ii"
    error_names = ("z1", "z2", "z3", "z4")
    gains_type = AdaptiveImmersionInvarianceGains
    gains: AdaptiveImmersionInvarianceGains
    adaptive = True
    law: ClassVar[LawFunctions[AdaptiveImmersionInvarianceGains]] = LawFunctions(
        evaluate_adaptive_immersion_invariance, advance_adaptive_immersion_invariance,
        adaptive_immersion_invariance_rates, estimate=theta_estimate, estimator_from_estimate=estimator_for)

    def beta1(self, x: Sequence[Value], ops: Ops) -> Value:
        """k sgn(-s) x5 [Pa/m]."""
        return beta1(x, self.gains, ops)
