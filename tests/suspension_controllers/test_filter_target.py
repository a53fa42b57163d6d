"""phi and its derivatives, the filter update, and steps 1-2 (docs/model.md section 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quarter_car_plant.elementwise import SCALAR, VECTOR
from suspension_controllers.filter_target import (
    advance_filter,
    filter_rate,
    phi_derivatives,
    relaxation_factor,
)

M1, M2 = 0.055, 0.005


def phi_paper(zeta: float) -> float:
    """Paper eq. 24, branch by branch."""
    if zeta > M1:
        return ((zeta - M1) / M2) ** 4
    if zeta < -M1:
        return ((zeta + M1) / M2) ** 4
    return 0.0


EDGES = [-0.08, -0.0565, -0.0551, -0.055, -0.03, 0.0, 0.03, 0.055, 0.0551, 0.0565, 0.08]


@pytest.mark.parametrize("zeta", EDGES)
def test_phi_matches_the_paper(zeta: float) -> None:
    assert phi_derivatives(zeta, M1, M2, SCALAR)[0] == pytest.approx(phi_paper(zeta), rel=1e-12, abs=1e-300)


def central(f, zeta: float, h: float) -> float:
    return (8.0 * (f(zeta + h) - f(zeta - h)) - (f(zeta + 2 * h) - f(zeta - 2 * h))) / (12.0 * h)


# near +-m1 (outside the dead band by 0.05 mm to 1 mm), inside, and far out
ZETAS = [-0.08, -0.056, -0.05505, -0.04, 0.0, 0.04, 0.05505, 0.056, 0.08]


@pytest.mark.parametrize("zeta", ZETAS)
@pytest.mark.parametrize("order", [1, 2, 3])
def test_phi_derivatives_against_finite_differences(zeta: float, order: int) -> None:
    h = 1e-6 if abs(abs(zeta) - M1) > 1e-4 else 1e-6 / 4

    def lower(z: float) -> float:
        return phi_derivatives(z, M1, M2, SCALAR)[order - 1]

    numeric = central(lower, zeta, h)
    analytic = phi_derivatives(zeta, M1, M2, SCALAR)[order]
    scale = 24.0 / M2**4 * 1e-3  # phi''' at 0.2 mm outside the band, the smallest nonzero scale here
    assert numeric == pytest.approx(analytic, rel=1e-6, abs=1e-9 * scale)


def test_phi_is_continuous_through_the_dead_band_edges() -> None:
    """phi, phi', phi'', phi''' -> 0 at +-m1 from outside (phi is C^3)."""
    for edge in (M1, -M1):
        outside = edge + math.copysign(1e-9, edge)
        values = phi_derivatives(outside, M1, M2, SCALAR)
        inside = phi_derivatives(edge, M1, M2, SCALAR)
        assert inside == (0.0, 0.0, 0.0, 0.0)
        d = 1e-9 / M2
        assert abs(values[0]) <= d**4 * 1.01
        assert abs(values[1]) <= 4.0 * d**3 / M2 * 1.01
        assert abs(values[2]) <= 12.0 * d**2 / M2**2 * 1.01
        assert abs(values[3]) <= 24.0 * d / M2**3 * 1.01


def test_phi_odd_derivatives_have_the_sign_of_zeta() -> None:
    for zeta in (0.06, -0.06):
        _, d1, d2, d3 = phi_derivatives(zeta, M1, M2, SCALAR)
        assert math.copysign(1.0, d1) == math.copysign(1.0, zeta)
        assert math.copysign(1.0, d3) == math.copysign(1.0, zeta)
        assert d2 > 0.0


def test_phi_on_arrays_equals_scalar() -> None:
    zetas = np.array(ZETAS)
    batch = phi_derivatives(zetas, M1, M2, VECTOR)
    for i, zeta in enumerate(ZETAS):
        assert tuple(float(b[i]) for b in batch) == phi_derivatives(zeta, M1, M2, SCALAR)


def test_filter_update_is_the_exact_solution() -> None:
    x3, e, dt = 0.02, 7.5, 1e-3
    xb0 = -0.01
    # fine RK4 of xb' = -e (xb - x3)
    xb, h = xb0, dt / 1000
    for _ in range(1000):
        k1 = filter_rate(xb, x3, e)
        k2 = filter_rate(xb + 0.5 * h * k1, x3, e)
        k3 = filter_rate(xb + 0.5 * h * k2, x3, e)
        k4 = filter_rate(xb + h * k3, x3, e)
        xb += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert advance_filter(xb0, x3, e, dt, SCALAR) == pytest.approx(xb, rel=1e-13)


@pytest.mark.parametrize("a", [-50.0, -1e-9, 0.0, 1e-9, 3.0, 2e4])
def test_relaxation_factor(a: float) -> None:
    dt = 1e-3
    x = a * dt
    # int_0^dt exp(-a t) dt: series where 1 - exp(-x) would cancel
    exact = dt * (1 - x / 2 + x**2 / 6 - x**3 / 24) if abs(x) < 1e-3 else -math.expm1(-x) / a
    assert relaxation_factor(a, dt) == pytest.approx(exact, rel=1e-12)
    assert float(relaxation_factor(np.array([a]), dt)[0]) == pytest.approx(exact, rel=1e-12)
