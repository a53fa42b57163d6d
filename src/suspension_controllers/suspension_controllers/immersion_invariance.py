"""Immersion and invariance (paper eq. 28-37), docs/model.md section 5 with the typos fixed.

Target: the backstepping-stabilised 4-state suspension with actuator force u_a = F_d (steps
1-2). Off-manifold coordinates and law:

    eta1 = A x5 - u_a,   u_b = (theta/gamma) s + (beta u_a + L(u_a))/(gamma A),   eta2 = q - u_b
    eta1' = A w2 - L(u_a)                     (= -beta eta1 + gamma A eta2)
    k1 = p1 + p2 - beta,  k2 = p1 p2
    u = (tau/w3c) [q/tau + |x6| w2/(2|w3c|) - (k1 eta1' + k2 eta1)/(gamma A) + L(u_b)]

so that eta1'' + (p1 + p2) eta1' + p1 p2 eta1 = 0 for r = 0 (poles -p1, -p2).
``evaluate_immersion_invariance`` is the law on floats or arrays, and what the compiled step compiles.
"""

from __future__ import annotations

from typing import ClassVar, NamedTuple, Sequence

from quarter_car_plant.elementwise import Ops
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.servovalve import clamped_flow_factor, flow_factor
from suspension_controllers.backstepping import FilteredLaw, advance_filtered, filter_rates
from suspension_controllers.base import LawEvaluation, LawFunctions
from suspension_controllers.filter_target import TargetTerms, target_terms
from suspension_controllers.gains import ImmersionInvarianceGains
from suspension_controllers.values import TermSets, Value


class ImmersionInvarianceTerms(NamedTuple):
    target: TargetTerms
    eta1_dot: Value  # eta1' along the known field [N/s]


def evaluate_immersion_invariance(
    x: Sequence[Value], xb: Value, estimator: Value, p: PlantParameters, g: ImmersionInvarianceGains,
    ops: Ops, terms: TermSets,
) -> LawEvaluation:
    """u of the I&I law with theta = the estimator state; errors eta1, eta2."""
    x1, x2, x3, x4, x5, x6 = x
    theta = estimator
    tt = target_terms(x, xb, g, p, ops)
    w3 = flow_factor(x5, x6, p.p_s, ops)
    w3c = clamped_flow_factor(w3, ops)
    q = x6 * w3
    gamma, area = p.gamma, p.area
    w2 = -p.beta * x5 - theta * tt.s + gamma * q
    phi0, phi1, phi2, phi3 = tt.phi
    lie_ua, lie_ub = terms.immersion_invariance_terms(
        x1, x2, x3, x4, x5, xb, w2, theta, phi0, phi1, phi2, phi3, p, g)
    u_a = tt.f_d
    eta1 = area * x5 - u_a
    u_b = (theta / gamma) * tt.s + (p.beta * u_a + lie_ua) / (gamma * area)
    eta2 = q - u_b
    eta1_dot = area * w2 - lie_ua
    k1 = g.p1 + g.p2 - p.beta
    k2 = g.p1 * g.p2
    bracket = (
        q / p.tau
        + ops.fabs(x6) * w2 / (2.0 * ops.fabs(w3c))
        - (k1 * eta1_dot + k2 * eta1) / (gamma * area)
        + lie_ub
    )
    u = (p.tau / w3c) * bracket
    return LawEvaluation(u, (eta1, eta2), theta, ImmersionInvarianceTerms(tt, eta1_dot))


class ImmersionInvariance(FilteredLaw):
    """I&I with the nominal (or seeded) theta."""

    name = "ii"
    error_names = ("eta1", "eta2")
    gains_type = ImmersionInvarianceGains
    gains: ImmersionInvarianceGains
    law: ClassVar[LawFunctions[ImmersionInvarianceGains]] = LawFunctions(
        evaluate_immersion_invariance, advance_filtered, filter_rates)
