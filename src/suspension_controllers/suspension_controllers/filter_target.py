"""The nonlinear filter and steps 1-2 shared by backstepping and the I&I target (docs/model.md section 3).

    phi(zeta) = ((|zeta| - m1)/m2)^4 outside the dead band |zeta| <= m1, 0 inside
    e = eps0 + kappa1 phi(zeta),   e' = kappa1 phi'(zeta)  (derivative in zeta)
    xb' = -e (xb - x3)
    z1 = x1 - xb,  alpha1 = -c1 z1 - e zeta,  z2 = x2 - alpha1
    F_d = K_a zeta + C_a s + M_b [-(c1+c2) z2 + (c1^2 - 1 + c1 e) z1 - e s - e' s zeta]

F_d is the actuator force that gives z1' = -(c1 + e) z1 + z2 and z2' = -z1 - c2 z2.
Everything runs on floats or on numpy arrays (``ops`` from quarter_car_plant.elementwise).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import numpy as np

from quarter_car_plant.elementwise import Ops
from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.gains import TargetGains
from suspension_controllers.values import Batch, Value


def phi_derivatives(zeta: Value, m1: float, m2: float, ops: Ops) -> tuple[Value, Value, Value, Value]:
    """phi, phi', phi'', phi''' at zeta (all derivatives in zeta).

    With d = zeta - clip(zeta, -m1, m1) (0 in the dead band, zeta -+ m1 outside), every branch
    of the paper's eq. 24 is (d/m2)^4, so no branch selection is needed and the derivatives
    4 d^3/m2^4, 12 d^2/m2^4, 24 d/m2^4 are continuous at +-m1 (phi is C^3).
    """
    d = zeta - ops.minimum(ops.maximum(zeta, -m1), m1)
    d_over_m2 = d / m2
    d2 = d_over_m2 * d_over_m2
    inv_m2 = 1.0 / m2
    return (
        d2 * d2,
        4.0 * d2 * d_over_m2 * inv_m2,
        12.0 * d2 * inv_m2 * inv_m2,
        24.0 * d_over_m2 * inv_m2 * inv_m2 * inv_m2,
    )


def filter_rate(xb: Value, x3: Value, e: Value) -> Value:
    """xb' = -e (xb - x3) [m/s]."""
    return -e * (xb - x3)


def advance_filter(xb: Value, x3: Value, e: Value, dt: float, ops: Ops) -> Value:
    """xb after dt with x3 and e held: the exact solution of the linear filter ODE."""
    xb_next: Value = x3 + (xb - x3) * ops.exp(-e * dt)
    return xb_next


class TargetTerms(NamedTuple):
    """Steps 1-2 at one state (floats or arrays)."""

    zeta: Value  # suspension travel x1 - x3 [m]
    s: Value  # suspension velocity x2 - x4 [m/s]
    phi: tuple[Value, Value, Value, Value]  # phi, phi', phi'', phi''' at zeta
    e: Value  # filter rate eps0 + kappa1 phi [1/s]
    z1: Value  # x1 - xb [m]
    z2: Value  # x2 - alpha1 [m/s]
    f_d: Value  # desired actuator force F_d [N]


def target_terms(x: Sequence[Value], xb: Value, g: TargetGains, p: PlantParameters, ops: Ops) -> TargetTerms:
    """z1, z2 and F_d of steps 1-2 for the physical state x (x1..x4 used) and filter state xb."""
    x1, x2, x3, x4 = x[0], x[1], x[2], x[3]
    zeta = x1 - x3
    s = x2 - x4
    phi = phi_derivatives(zeta, g.m1, g.m2, ops)
    e = g.eps0 + g.kappa1 * phi[0]
    e_prime = g.kappa1 * phi[1]
    c1 = g.c1
    z1 = x1 - xb
    alpha1 = -c1 * z1 - e * zeta
    z2 = x2 - alpha1
    f_d = p.k_a * zeta + p.c_a * s + p.m_b * (
        -(c1 + g.c2) * z2 + (c1 * c1 - 1.0 + c1 * e) * z1 - e * s - e_prime * s * zeta
    )
    return TargetTerms(zeta, s, phi, e, z1, z2, f_d)


def relaxation_factor(a: Value, dt: float) -> Value:
    """(1 - exp(-a dt)) / a, the weight of a constant forcing over dt in y' = -a y + c.

    Equals dt at a = 0 and stays accurate for |a dt| << 1 (series) and for a < 0 (growth).
    """
    if isinstance(a, np.ndarray):
        x = a * dt
        small = np.abs(x) < 1e-6
        safe = np.where(small, 1.0, x)
        weight: Batch = dt * np.where(small, 1.0 - 0.5 * x, -np.expm1(-safe) / safe)
        return weight
    return scalar_relaxation_factor(a, dt)


def scalar_relaxation_factor(a: float, dt: float) -> float:
    """``relaxation_factor`` on a float: what the compiled step compiles in its place."""
    x = a * dt
    if abs(x) < 1e-6:
        return dt * (1.0 - 0.5 * x)
    return dt * (-math.expm1(-x) / x)


#: for the compiled step (floats only): the float form that stands in for an elementwise function
#: whose array branch numba cannot compile
FLOAT_FORMS = {relaxation_factor: scalar_relaxation_factor}
