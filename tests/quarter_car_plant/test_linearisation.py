"""The plant's linear part against a linearisation written by hand from docs/model.md's equations.

On the x6 > 0, |x5| < P_s branch the vector field is smooth; its Jacobian there must equal
the A, B, E matrices below (docs/model.md section 2), and small perturbations of an equilibrium must
follow the linear model.
"""

from __future__ import annotations

import math

import numpy as np

from quarter_car_plant.integrator import rk4_integrate
from quarter_car_plant.model import state_derivative
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant


def hand_linearisation(p: PlantParameters, x5: float, x6: float):
    """A = df/dx, B = df/du, E = df/dr at (x5, x6) with x6 > 0 and x5 < P_s (docs/model.md section 2)."""
    root = math.sqrt(p.p_s - x5)  # w3 on this branch
    theta = p.alpha * p.area
    a = np.zeros((6, 6))
    a[0, 1] = 1.0
    a[1] = [-p.k_a / p.m_b, -p.c_a / p.m_b, p.k_a / p.m_b, p.c_a / p.m_b, p.area / p.m_b, 0.0]
    a[2, 3] = 1.0
    a[3] = [
        p.k_a / p.m_us,
        p.c_a / p.m_us,
        -(p.k_a + p.k_t) / p.m_us,
        -p.c_a / p.m_us,
        -p.area / p.m_us,
        0.0,
    ]
    a[4] = [0.0, -theta, 0.0, theta, -p.beta - p.gamma * x6 / (2.0 * root), p.gamma * root]
    a[5, 5] = -1.0 / p.tau
    b = np.zeros(6)
    b[5] = 1.0 / p.tau
    e = np.zeros(6)
    e[3] = p.k_t / p.m_us
    return a, b, e


STATE_SCALES = np.array([0.01, 0.1, 0.01, 0.1, 1.0e6, 1.0e-3])


def finite_difference_jacobian(p, x, u, r):
    a = np.zeros((6, 6))
    for j in range(6):
        h = 1e-5 * STATE_SCALES[j]
        dx = np.zeros(6)
        dx[j] = h
        a[:, j] = (state_derivative(x + dx, u, r, p) - state_derivative(x - dx, u, r, p)) / (2 * h)
    hu = 1e-8
    b = (state_derivative(x, u + hu, r, p) - state_derivative(x, u - hu, r, p)) / (2 * hu)
    hr = 1e-8
    e = (state_derivative(x, u, r + hr, p) - state_derivative(x, u, r - hr, p)) / (2 * hr)
    return a, b, e


def test_jacobian_matches_the_hand_written_linearisation():
    rng = np.random.default_rng(7)
    for p in (PlantParameters(), PlantParameters().with_alpha_scale(1.05).replace(beta=3.0)):
        for _ in range(5):
            x5 = rng.uniform(-0.8, 0.8) * p.p_s
            x6 = rng.uniform(1e-4, 9e-3)
            x = np.array([*rng.uniform(-0.05, 0.05, 1), *rng.uniform(-1, 1, 1), *rng.uniform(-0.05, 0.05, 1),
                          *rng.uniform(-1, 1, 1), x5, x6])
            u = rng.uniform(-0.009, 0.009)
            a_fd, b_fd, e_fd = finite_difference_jacobian(p, x, u, 0.01)
            a, b, e = hand_linearisation(p, x5, x6)
            for i in range(6):
                # each row relative to its largest entry (rows mix units: Pa/s next to 1/s)
                scale = np.max(np.abs(a[i] * STATE_SCALES)) + 1e-300
                np.testing.assert_allclose(
                    a_fd[i] * STATE_SCALES, a[i] * STATE_SCALES, rtol=0, atol=1e-6 * scale
                )
            np.testing.assert_allclose(b_fd, b, rtol=1e-7, atol=1e-9)
            np.testing.assert_allclose(e_fd, e, rtol=1e-7, atol=1e-9)


def equilibrium(p: PlantParameters, x5: float) -> np.ndarray:
    """x' = 0 with r = 0: load pressure x5 held by the spring, valve open just enough for leakage."""
    zeta = p.area * x5 / p.k_a
    x6 = p.beta * x5 / (p.gamma * math.sqrt(p.p_s - x5))
    return np.array([zeta, 0.0, 0.0, 0.0, x5, x6])


def test_small_perturbations_follow_the_linear_model():
    p = PlantParameters()
    x_eq = equilibrium(p, 2.0e6)
    u_eq = x_eq[5]
    assert x_eq[5] > 0.0
    assert np.max(np.abs(state_derivative(x_eq, u_eq, 0.0, p)) / STATE_SCALES) < 1e-9
    a, b, _ = hand_linearisation(p, x_eq[4], x_eq[5])
    # small enough that x6 stays > 0 and the products of deviations stay small
    direction = np.array([1e-4, 1e-3, -1e-4, 2e-3, 1e3, 1e-7])
    du = 1e-7
    dt, samples = 1e-3, 50

    def relative_mismatch(size: float) -> float:
        plant = QuarterCarPlant(p, x_eq + size * direction, substeps=10)
        dev = tuple(size * direction)
        nonlinear, linear = [], []
        for _ in range(samples):
            nonlinear.append(plant.step(u_eq + size * du, dt) - x_eq)
            dev = rk4_integrate(lambda t, y: tuple(a @ np.array(y) + b * size * du), 0.0, dev, dt, 10)
            linear.append(np.array(dev))
        nonlinear_a, linear_a = np.array(nonlinear), np.array(linear)
        assert np.all(plant.state[5] > 0.0)
        scale = np.max(np.abs(linear_a), axis=0)  # each component against its own excursion
        return float(np.max(np.abs(nonlinear_a - linear_a) / scale))

    errors = [relative_mismatch(size) for size in (1.0, 0.5)]
    # right to first order: the mismatch is small and halves with the perturbation
    assert errors[0] < 2e-3, errors
    assert 1.7 < errors[0] / errors[1] < 2.3, errors
