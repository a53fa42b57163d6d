"""RK4: fourth-order accuracy, and the three forms of the scheme agree bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quarter_car_plant.batch_integrator import StackedHoldIntegrator
from quarter_car_plant.elementwise import SCALAR
from quarter_car_plant.integrator import rk4_hold_scalar6, rk4_integrate
from quarter_car_plant.model import scaled_vector_field, to_scaled
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import StackedParameters, integrate_hold


def oscillator(t: float, y):
    # y'' = -w^2 y + cos(t): smooth, with a known solution below
    w = 3.0
    return (y[1], -w * w * y[0] + math.cos(t))


def oscillator_exact(t: float) -> float:
    # y(0) = 1, y'(0) = 0: particular cos(t)/(w^2 - 1) plus the homogeneous part
    w = 3.0
    c = 1.0 / (w * w - 1.0)
    return (1.0 - c) * math.cos(w * t) + c * math.cos(t)


def test_rk4_error_ratio_is_16_on_a_known_ode():
    errors = []
    for steps in (80, 160, 320, 640):
        y = rk4_integrate(oscillator, 0.0, (1.0, 0.0), 2.0, steps)
        errors.append(abs(y[0] - oscillator_exact(2.0)))
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    # 2^4 = 16 asymptotically; at these step sizes the next-order term still adds ~10 %
    assert all(15.0 < r < 18.0 for r in ratios), ratios


# A smooth region of the plant: x6 > 0 and away from the stop, |x5| < P_s, road ramping.
SMOOTH_STATE = (0.01, 0.2, 0.004, -0.3, 2.0e6, 0.002)


def test_rk4_error_ratio_is_16_on_the_plant():
    p = PlantParameters()
    y0 = to_scaled(SMOOTH_STATE, p)
    reference = integrate_hold(y0, 0.003, 0.01, 0.2, 0.005, 1024, p)
    errors = []
    for substeps in (8, 16, 32):
        y = integrate_hold(y0, 0.003, 0.01, 0.2, 0.005, substeps, p)
        assert 0.0 < y[5] < p.spool_limit  # the run stayed in the smooth region
        # error relative to each component's scale
        errors.append(max(abs(a - b) / max(abs(b), 1e-12) for a, b in zip(y, reference)))
    ratios = [a / b for a, b in zip(errors, errors[1:])]
    assert all(13.0 < r < 19.0 for r in ratios), ratios


def plant_field(p, ops, u=0.003, r0=0.01, r_rate=0.2):
    def f(s, y):
        return scaled_vector_field(y, u, r0 + r_rate * s, p, ops)

    return f


def test_unrolled_and_batch_rk4_match_the_generic_scheme_bit_for_bit():
    p = PlantParameters()
    y0 = to_scaled(SMOOTH_STATE, p)
    generic = rk4_integrate(plant_field(p, SCALAR), 0.0, y0, 1e-3, 10)
    unrolled = rk4_hold_scalar6(scaled_vector_field, y0, 0.003, 0.01, 0.2, p, SCALAR, 1e-3, 10)
    assert generic == unrolled

    stacked_params = StackedParameters([p, p.with_alpha_scale(1.05)])
    y_batch = np.array([[v, v] for v in y0])
    batch = StackedHoldIntegrator(stacked_params, 10).integrate(y_batch, np.full(2, 0.003), 0.01, 0.2, 1e-3)
    assert tuple(batch[:, 0].tolist()) == generic
    alone = rk4_integrate(plant_field(p.with_alpha_scale(1.05), SCALAR), 0.0, y0, 1e-3, 10)
    assert tuple(batch[:, 1].tolist()) == alone
    np.testing.assert_array_equal(y_batch[:, 0], y0)  # the input block is left as it was


class EveryStageTestsTheStop(StackedHoldIntegrator):
    """The plain rule of servovalve.spool_rate at every stage, without the per-interval plan."""

    def _spool_plan(self, x6, u, dt, h):
        np.copyto(self._u, u)
        self._threshold.fill(self.spool_limit)
        return True


def test_batch_rk4_skips_the_stop_test_only_where_it_cannot_matter():
    """The per-interval spool plan must give what testing the stop at every stage gives."""
    rng = np.random.default_rng(11)
    n = 64
    params = StackedParameters([PlantParameters().with_alpha_scale(s) for s in rng.uniform(0.9, 1.1, n)])
    lim = params.spool_limit
    y = np.empty((6, n))
    y[:4] = rng.uniform(-0.05, 0.05, (4, n))
    y[4] = rng.uniform(-1.2, 1.2, n) * params.p_s * params.mu
    y[5] = rng.uniform(-1.0, 1.0, n) * lim
    y[5, :4] = [lim, -lim, lim * (1 - 1e-12), 0.0]  # on, at and just inside the stops
    skipped = 0
    # the members that matter: pushing outward on a stop, arriving at one, leaving one
    special = {4: (lim, 1.5 * lim), 5: (-lim, -1.2 * lim), 6: (0.99 * lim, 2.0 * lim),
               7: (-0.995 * lim, -3.0 * lim), 8: (lim, 0.0), 9: (-lim, 0.5 * lim)}
    for u in (rng.uniform(-0.99, 0.99, n) * lim, rng.uniform(-1.5, 1.5, n) * lim, np.full(n, lim)):
        fast = StackedHoldIntegrator(params, 10)
        checked = EveryStageTestsTheStop(params, 10)
        for y0 in (y, y * np.array([[1.0]] * 5 + [[0.5]])):  # all spools inside the stops
            skipped += not fast._spool_plan(y0[5], u, 1e-3, 1e-4)
            with np.errstate(all="ignore"):
                np.testing.assert_array_equal(fast.integrate(y0, u, 0.01, 0.3, 1e-3),
                                              checked.integrate(y0, u, 0.01, 0.3, 1e-3))
    y0, u = y.copy(), rng.uniform(-0.5, 0.5, n) * lim
    for i, (x6, ui) in special.items():
        y0[5, i], u[i] = x6, ui
    fast, checked = StackedHoldIntegrator(params, 10), EveryStageTestsTheStop(params, 10)
    with np.errstate(all="ignore"):
        expected = checked.integrate(y0, u, 0.01, 0.3, 1e-3)
        np.testing.assert_array_equal(fast.integrate(y0, u, 0.01, 0.3, 1e-3), expected)
    # the reference really applies the stop: pushed spools stay put, arriving ones stop near it
    assert expected[5, 4] == lim and expected[5, 5] == -lim
    assert lim < expected[5, 6] < 1.01 * lim and -1.01 * lim < expected[5, 7] < -lim
    assert expected[5, 8] < lim and expected[5, 9] > -lim
    assert skipped >= 1  # the shortcut was exercised, not only the full test


@pytest.mark.parametrize("substeps", [0, -1])
def test_substeps_must_be_positive(substeps):
    with pytest.raises(ValueError, match="substeps"):
        rk4_hold_scalar6(
            scaled_vector_field, (0.0,) * 6, 0.0, 0.0, 0.0, PlantParameters(), SCALAR, 1e-3, substeps
        )


def test_dt_must_be_positive():
    with pytest.raises(ValueError, match="dt"):
        rk4_integrate(oscillator, 0.0, (1.0, 0.0), 0.0, 1)
