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
"""

from __future__ import annotations

from typing import Any, NamedTuple, Sequence

from quarter_car_plant.elementwise import Ops
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.servovalve import clamped_flow_factor, flow_factor
from suspension_controllers.base import Controller, LawEvaluation
from suspension_controllers.compiled_law_terms import law_terms
from suspension_controllers.filter_target import TargetTerms, advance_filter, filter_rate, target_terms
from suspension_controllers.gains import BacksteppingGains


class BacksteppingTerms(NamedTuple):
    target: TargetTerms
    w3: Any  # flow factor [Pa^0.5]
    w3c: Any  # clamped flow factor for denominators
    q: Any  # x6 w3
    w2: Any  # x5' the law assumes, -beta x5 - theta s + gamma q [Pa/s]
    z3: Any
    z4: Any
    h3: Any
    h4: Any
    alpha4: Any
    dz3_dxb: Any  # for the tuning-function update (affine in xb)
    dalpha3_dx5: Any
    dalpha3_dxb: Any


def backstepping_terms(
    x: Sequence[Any], xb: Any, theta: Any, g: BacksteppingGains, p: PlantParameters, ops: Ops,
    kernel: str = "auto",
) -> BacksteppingTerms:
    """Steps 1-4 of the backstepping design with the given theta (nominal or an estimate).

    kernel: ``Controller.batch_kernel``, how the generated terms run on a batch."""
    x1, x2, x3, x4, x5, x6 = x
    tt = target_terms(x, xb, g, p, ops)
    w3 = flow_factor(x5, x6, p.p_s, ops)
    w3c = clamped_flow_factor(w3, ops)
    q = x6 * w3
    mu, gamma, area = p.mu, p.gamma, p.area
    w2 = -p.beta * x5 - theta * tt.s + gamma * q
    phi0, phi1, phi2, phi3 = tt.phi
    generated_terms = law_terms("backstepping_terms", ops, kernel)
    lie_fd, dfd_dx4, dfd_dxb, lie_alpha3, dalpha3_dx4, dalpha3_dx5, dalpha3_dxb = generated_terms(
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


class FilteredLaw(Controller):
    """A law whose only continuous internal state is the nonlinear filter xb."""

    def internal_rates(self, x: Sequence[Any], xb: Any, estimator: Any, ev: LawEvaluation,
                       ops: Ops) -> tuple[Any, Any]:
        return filter_rate(xb, x[2], ev.aux.target.e), estimator * 0.0

    def advance(self, x: Sequence[Any], xb: Any, estimator: Any, ev: LawEvaluation, dt: float,
                ops: Ops) -> tuple[Any, Any]:
        return advance_filter(xb, x[2], ev.aux.target.e, dt, ops), estimator


class Backstepping(FilteredLaw):
    """Known-parameter backstepping; theta is the nominal (or seeded) alpha A."""

    name = "backstepping"
    error_names = ("z1", "z2", "z3", "z4")
    gains_type = BacksteppingGains
    gains: BacksteppingGains

    def evaluate(self, x: Sequence[Any], xb: Any, estimator: Any, ops: Ops) -> LawEvaluation:
        bt = backstepping_terms(x, xb, estimator, self.gains, self.params, ops, self.batch_kernel)
        u = self.params.tau * bt.alpha4 / bt.w3c
        return LawEvaluation(u, (bt.target.z1, bt.target.z2, bt.z3, bt.z4), estimator, bt)
