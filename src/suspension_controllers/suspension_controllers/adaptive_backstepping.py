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
uses its exact solution. The module functions are the law on floats or arrays, and what the
compiled step compiles.
"""

from __future__ import annotations

from typing import ClassVar, Sequence

from quarter_car_plant.elementwise import Ops
from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.backstepping import BacksteppingTerms, backstepping_terms
from suspension_controllers.base import LawEvaluation, LawFunctions, SourcedLaw
from suspension_controllers.filter_target import advance_filter, filter_rate, relaxation_factor
from suspension_controllers.gains import AdaptiveBacksteppingGains
from suspension_controllers.values import TermSets, Value


def omega4(bt: BacksteppingTerms, x6: Value, ops: Ops) -> Value:
    """s (|x6|/(2|w3c|) + dalpha3/dx5), the regressor of step 4."""
    value: Value = bt.target.s * (ops.fabs(x6) / (2.0 * ops.fabs(bt.w3c)) + bt.dalpha3_dx5)
    return value


def evaluate_adaptive_backstepping(
    x: Sequence[Value], xb: Value, estimator: Value, p: PlantParameters, g: AdaptiveBacksteppingGains,
    ops: Ops, terms: TermSets,
) -> LawEvaluation:
    """u = tau alpha4_TF / w3c with thetahat = the estimator state; aux: (terms, thetahat')."""
    bt = backstepping_terms(x, xb, estimator, g, p, ops, terms)
    s = bt.target.s
    tau4 = -p.mu * s * bt.z3 + omega4(bt, x[5], ops) * bt.z4
    thetahat_dot = (g.adaptation_gain / p.mu) * tau4
    alpha4_tf = bt.alpha4 + (s / p.gamma) * thetahat_dot
    u = p.tau * alpha4_tf / bt.w3c
    errors = (bt.target.z1, bt.target.z2, bt.z3, bt.z4)
    return LawEvaluation(u, errors, estimator, (bt, thetahat_dot))


def adaptive_backstepping_rates(x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation,
                                p: PlantParameters, g: AdaptiveBacksteppingGains,
                                ops: Ops) -> tuple[Value, Value]:
    """(xb', thetahat')."""
    bt, thetahat_dot = ev.aux
    return filter_rate(xb, x[2], bt.target.e), thetahat_dot


def advance_adaptive_backstepping(
    x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, dt: float, p: PlantParameters,
    g: AdaptiveBacksteppingGains, ops: Ops,
) -> tuple[Value, Value]:
    """(xb, thetahat) after dt: the exact solution of their triangular linear ODE with x held."""
    bt, thetahat_dot = ev.aux
    e = bt.target.e
    s = bt.target.s
    gain = g.adaptation_gain / p.mu
    w4 = omega4(bt, x[5], ops)
    # thetahat' = thetahat_dot + a (thetahat - thetahat_0) + b (xb(t) - xb_0),
    # xb(t) - xb_0 = (xb_0 - x3) (exp(-e t) - 1)
    a = -gain * w4 * s / p.gamma
    b = gain * (-p.mu * s * bt.dz3_dxb - w4 * bt.dalpha3_dxb)
    held = relaxation_factor(-a, dt)  # int_0^dt exp(a (dt - t)) dt
    filtered = ops.exp(a * dt) * relaxation_factor(a + e, dt) - held  # same, times exp(-e t) - 1
    return (
        advance_filter(xb, x[2], e, dt, ops),
        estimator + thetahat_dot * held + b * (xb - x[2]) * filtered,
    )


class AdaptiveBackstepping(SourcedLaw):
    """Backstepping with the tuning-function estimate thetahat."""

    name = "adaptive_backstepping"
    error_names = ("z1", "z2", "z3", "z4")
    gains_type = AdaptiveBacksteppingGains
    gains: AdaptiveBacksteppingGains
    adaptive = True
    law: ClassVar[LawFunctions[AdaptiveBacksteppingGains]] = LawFunctions(
        evaluate_adaptive_backstepping, advance_adaptive_backstepping, adaptive_backstepping_rates)
