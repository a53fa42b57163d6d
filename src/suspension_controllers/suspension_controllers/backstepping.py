"""Backstepping (paper eq. 25-26; Lin & Kanellakopoulos 1997), docs/model.md section 4.

    z3 = mu (x5 - F_d/A),   h3 = -(mu/A)(K_t/M_us) dF_d/dx4            (coefficient of r in z3')
    alpha3 = [-c3 z3 - (A/(mu M_b)) z2 - b3 h3^2 z3]/(mu gamma) + (beta x5 + theta s)/gamma
             + L(F_d)/(A gamma)
    z4 = q - alpha3,  q = x6 w3,   h4 = -(K_t/M_us) dalpha3/dx4              (coefficient of r in z4')
    alpha4 = -c4 z4 - mu gamma z3 - b4 h4^2 z4 + q/tau + |x6| w2/(2|w3c|) + L(alpha3)
    u = tau alpha4 / w3c

Closed loop, any r(t):  z1' = -(c1+e) z1 + z2,  z2' = -z1 - c2 z2 + (A/(mu M_b)) z3,
z3' = -(c3 + b3 h3^2) z3 - (A/(mu M_b)) z2 + mu gamma z4 + h3 r,
z4' = -(c4 + b4 h4^2) z4 - mu gamma z3 + h4 r.
The L(.) terms come from generated_laws (sympy). ``backstepping_terms`` is shared with the
adaptive laws, which evaluate it with their estimate in place of theta.

The law is these module functions, on floats or arrays; ``Backstepping`` runs them, and the
compiled step (``numba_law_step``) compiles these same functions for floats.
"""

from __future__ import annotations

from typing import ClassVar, NamedTuple, Sequence

from quarter_car_plant.elementwise import Ops
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.servovalve import clamped_flow_factor, flow_factor
from suspension_controllers.base import LawEvaluation, LawFunctions, SourcedLaw
from suspension_controllers.filter_target import TargetTerms, advance_filter, filter_rate, target_terms
from suspension_controllers.gains import BacksteppingGains, ControllerGains
from suspension_controllers.values import TermSets, Value


class BacksteppingTerms(NamedTuple):
    target: TargetTerms
    w3: Value  # flow factor [Pa^0.5]
    w3c: Value  # clamped flow factor for denominators
    q: Value  # x6 w3
    w2: Value  # x5' the law assumes, -beta x5 - theta s + gamma q [Pa/s]
    z3: Value
    z4: Value
    h3: Value
    h4: Value
    alpha4: Value
    dz3_dxb: Value  # for the tuning-function update (affine in xb)
    dalpha3_dx5: Value
    dalpha3_dxb: Value


def backstepping_terms(
    x: Sequence[Value], xb: Value, theta: Value, g: BacksteppingGains, p: PlantParameters, ops: Ops,
    terms: TermSets,
) -> BacksteppingTerms:
    """Steps 1-4 of the backstepping design with the given theta (nominal or an estimate).

    terms: ``generated_laws`` or its stand-in (``compiled_law_terms.law_terms``)."""
    x1, x2, x3, x4, x5, x6 = x
    tt = target_terms(x, xb, g, p, ops)
    w3 = flow_factor(x5, x6, p.p_s, ops)
    w3c = clamped_flow_factor(w3, ops)
    q = x6 * w3
    mu, gamma, area = p.mu, p.gamma, p.area
    w2 = -p.beta * x5 - theta * tt.s + gamma * q
    phi0, phi1, phi2, phi3 = tt.phi
    lie_fd, dfd_dx4, dfd_dxb, lie_alpha3, dalpha3_dx4, dalpha3_dx5, dalpha3_dxb = terms.backstepping_terms(
        x1, x2, x3, x4, x5, xb, w2, theta, phi0, phi1, phi2, phi3, p, g
    )
    mu_gamma = mu * gamma
    kt_mus = p.k_t / p.m_us
    z3 = mu * (x5 - tt.f_d / area)
    h3 = -(mu / area) * kt_mus * dfd_dx4
    alpha3 = (
        (-g.c3 * z3 - (area / (mu * p.m_b)) * tt.z2 - g.b3 * h3 * h3 * z3) / mu_gamma
        + (p.beta * x5 + theta * tt.s) / gamma
        + lie_fd / (area * gamma)
    )
    z4 = q - alpha3
    h4 = -kt_mus * dalpha3_dx4
    alpha4 = (
        -g.c4 * z4
        - mu_gamma * z3
        - g.b4 * h4 * h4 * z4
        + q / p.tau
        + ops.fabs(x6) * w2 / (2.0 * ops.fabs(w3c))
        + lie_alpha3
    )
    return BacksteppingTerms(
        tt, w3, w3c, q, w2, z3, z4, h3, h4, alpha4, -(mu / area) * dfd_dxb, dalpha3_dx5, dalpha3_dxb
    )


def evaluate_backstepping(x: Sequence[Value], xb: Value, estimator: Value, p: PlantParameters,
                          g: BacksteppingGains, ops: Ops, terms: TermSets) -> LawEvaluation:
    """u = tau alpha4 / w3c with theta = the estimator state; errors z1..z4."""
    bt = backstepping_terms(x, xb, estimator, g, p, ops, terms)
    u = p.tau * bt.alpha4 / bt.w3c
    return LawEvaluation(u, (bt.target.z1, bt.target.z2, bt.z3, bt.z4), estimator, bt)


def filter_rates(x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, p: PlantParameters,
                 g: ControllerGains, ops: Ops) -> tuple[Value, Value]:
    """(xb', 0): the filter moves, the estimator state does not (``ev.aux.target``: steps 1-2)."""
    return filter_rate(xb, x[2], ev.aux.target.e), estimator * 0.0


def advance_filtered(x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, dt: float,
                     p: PlantParameters, g: ControllerGains, ops: Ops) -> tuple[Value, Value]:
    """xb after dt (exact), the estimator state as it is."""
    return advance_filter(xb, x[2], ev.aux.target.e, dt, ops), estimator


class FilteredLaw(SourcedLaw):
    """A law whose only continuous internal state is the nonlinear filter xb."""


class Backstepping(FilteredLaw):
    """Known-parameter backstepping; theta is the nominal (or seeded) alpha A."""

    name = "backstepping"
    error_names = ("z1", "z2", "z3", "z4")
    gains_type = BacksteppingGains
    gains: BacksteppingGains
    law: ClassVar[LawFunctions[BacksteppingGains]] = LawFunctions(
        evaluate_backstepping, advance_filtered, filter_rates)

