"""Each law against its promised error dynamics (docs/model.md section 11).

For random states inside the physical box, the error coordinates are differentiated along the
TRUE closed-loop vector field: the quarter_car_plant model driven by the law's u (with the road
r where docs/model.md gives h3 r, h4 r terms) together with the controller's own internal-state ODE
(xb', thetahat'). The derivative is a fourth-order central difference in time along that field;
it is compared with the closed-loop dynamics the design promises, term by term.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pytest

from quarter_car_plant.elementwise import SCALAR
from quarter_car_plant.model import from_scaled, scaled_vector_field, to_scaled
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.servovalve import flow_factor
from suspension_controllers.base import Controller, LawEvaluation
from suspension_controllers.filter_target import target_terms
from suspension_controllers.registry import make_controller

NOMINAL = PlantParameters()
RTOL = 1e-6  # docs/model.md section 11 asks for 1e-4 or better; these laws match to ~1e-9
H = 1e-7  # time step of the central difference [s]; |x5'| reaches 1e11 Pa/s
SAMPLES = 25


def closed_loop(
    ctrl: Controller, plant: PlantParameters, X: np.ndarray, r: float
) -> tuple[np.ndarray, LawEvaluation]:
    """dX/dt for X = (x1..x6, xb, estimator): plant with the law's u, and the law's internal ODE."""
    x = tuple(float(v) for v in X[:6])
    ev = ctrl.evaluate(x, X[6], X[7], SCALAR)
    dx = from_scaled(scaled_vector_field(to_scaled(x, plant), ev.u, r, plant, SCALAR), plant)
    xb_dot, est_dot = ctrl.internal_rates(x, X[6], X[7], ev, SCALAR)
    return np.array([*dx, xb_dot, est_dot]), ev


def time_derivative(
    G: Callable[[np.ndarray], np.ndarray], X: np.ndarray, F: np.ndarray, h: float = H
) -> np.ndarray:
    """d/dt G(X(t)) at X, where X' = F: fourth-order central difference along F."""

    def g(k: float) -> np.ndarray:
        return np.asarray(G(X + k * h * F), dtype=float)

    return (8.0 * (g(1) - g(-1)) - (g(2) - g(-2))) / (12.0 * h)


def errors_of(ctrl: Controller) -> Callable[[np.ndarray], np.ndarray]:
    return lambda X: np.array(ctrl.evaluate(tuple(X[:6]), X[6], X[7], SCALAR).errors)


def random_states(ctrl: Controller, plant: PlantParameters, seed: int, with_road: bool):
    """States in the box |zeta| <= 8 cm, |v| <= 2 m/s, 0.5 mm <= |x6| <= 9 mm, |P_L| < 0.9 P_s.

    States where the difference stencil would cross x6 = 0 or s = 0 (sign switches of the
    vector field and of beta1) are skipped; the stencil must see a smooth field.
    """
    rng = np.random.default_rng(seed)
    found = 0
    while found < SAMPLES:
        x3 = rng.uniform(-0.1, 0.1)
        x1 = x3 + rng.uniform(-0.08, 0.08)
        x2, x4 = rng.uniform(-2.0, 2.0, 2)
        x5 = rng.uniform(-0.9, 0.9) * plant.p_s
        x6 = rng.choice([-1.0, 1.0]) * rng.uniform(5e-4, 9e-3)
        xb = x3 + rng.uniform(-0.05, 0.05)
        x = (x1, x2, x3, x4, x5, x6)
        estimate = ctrl.params.theta * (rng.uniform(0.8, 1.2) if ctrl.adaptive else 1.0)
        X = np.array([*x, xb, ctrl.estimator_from_estimate(x, estimate, SCALAR)])
        r = rng.uniform(-0.05, 0.05) if with_road else 0.0
        F, ev = closed_loop(ctrl, plant, X, r)
        reach = 2.5 * H * np.abs(F)
        if reach[5] > 0.5 * abs(x6) or reach[1] + reach[3] > 0.5 * abs(x2 - x4):
            continue
        found += 1
        yield X, r, F, ev


def assert_matches(
    numeric: np.ndarray, predicted_terms: list[list[float]], what: str, rtol: float = RTOL
) -> None:
    """numeric[i] == sum(predicted_terms[i]) within rtol of the sum of |terms| (cancellation-safe)."""
    for i, terms in enumerate(predicted_terms):
        predicted = math.fsum(terms)
        scale = math.fsum(abs(t) for t in terms)
        assert abs(numeric[i] - predicted) <= rtol * scale, (
            f"{what}[{i}]: numeric {numeric[i]!r} vs promised {predicted!r} (terms {terms})"
        )


def backstepping_dynamics(ctrl: Controller, ev: LawEvaluation, bt, r: float) -> list[list[float]]:
    """Promised z1'..z4' of docs/model.md section 4 as lists of terms."""
    g, p = ctrl.gains, ctrl.params
    z1, z2, z3, z4 = ev.errors
    e = bt.target.e
    coupling = p.area / (p.mu * p.m_b)
    mu_gamma = p.mu * p.gamma
    return [
        [-(g.c1 + e) * z1, z2],
        [-z1, -g.c2 * z2, coupling * z3],
        [-g.c3 * z3, -g.b3 * bt.h3**2 * z3, -coupling * z2, mu_gamma * z4, bt.h3 * r],
        [-g.c4 * z4, -g.b4 * bt.h4**2 * z4, -mu_gamma * z3, bt.h4 * r],
    ]


@pytest.mark.parametrize("gain_set", ["paper", "rig_1khz"])
def test_backstepping_error_dynamics_with_road(gain_set: str) -> None:
    ctrl = make_controller("backstepping", NOMINAL, gain_set)
    for X, r, F, ev in random_states(ctrl, NOMINAL, seed=1, with_road=True):
        numeric = time_derivative(errors_of(ctrl), X, F)
        assert_matches(numeric, backstepping_dynamics(ctrl, ev, ev.aux, r), "backstepping z'")


def test_backstepping_nonlinear_damping_terms() -> None:
    """b3 h3^2 and b4 h4^2 enter as promised (b chosen so b h^2 ~ c; the paper's 0.01 is too stiff)."""
    ctrl = make_controller("backstepping", NOMINAL, b3=1e-4, b4=1e-7)
    g = ctrl.gains
    active = [0, 0]
    for X, r, F, ev in random_states(ctrl, NOMINAL, seed=2, with_road=True):
        numeric = time_derivative(errors_of(ctrl), X, F)
        assert_matches(numeric, backstepping_dynamics(ctrl, ev, ev.aux, r), "backstepping z' with b")
        active[0] += g.b3 * ev.aux.h3**2 > 0.05 * g.c3
        active[1] += g.b4 * ev.aux.h4**2 > 0.05 * g.c4
    assert min(active) >= SAMPLES // 2, f"damping terms too small to be tested: {active}"


def test_tuning_function_error_dynamics_and_lyapunov() -> None:
    plant = NOMINAL.with_alpha_scale(1.05)  # the estimate is wrong: theta-tilde terms are active
    ctrl = make_controller("adaptive_backstepping", NOMINAL)
    g, p = ctrl.gains, ctrl.params
    for X, r, F, ev in random_states(ctrl, plant, seed=3, with_road=True):
        bt, _ = ev.aux
        s = bt.target.s
        theta_tilde = plant.theta - X[7]
        omega4 = s * (abs(X[5]) / (2.0 * abs(bt.w3c)) + bt.dalpha3_dx5)
        terms = backstepping_dynamics(ctrl, ev, bt, r)
        terms[2].append(-p.mu * s * theta_tilde)
        terms[3].append(omega4 * theta_tilde)
        numeric = time_derivative(errors_of(ctrl), X, F)
        assert_matches(numeric, terms, "tuning-function z'")

    for X, _, F, ev in random_states(ctrl, plant, seed=4, with_road=False):
        bt, _ = ev.aux

        def lyapunov(XX: np.ndarray) -> np.ndarray:
            z = errors_of(ctrl)(XX)
            return np.array([0.5 * z @ z + p.mu * (plant.theta - XX[7]) ** 2 / (2.0 * g.adaptation_gain)])

        z1, z2, z3, z4 = ev.errors
        promised = [
            -(g.c1 + bt.target.e) * z1**2,
            -g.c2 * z2**2,
            -(g.c3 + g.b3 * bt.h3**2) * z3**2,
            -(g.c4 + g.b4 * bt.h4**2) * z4**2,
        ]
        v_dot = time_derivative(lyapunov, X, F)
        assert_matches(v_dot, [promised], "tuning-function V'")
        assert v_dot[0] <= RTOL * math.fsum(abs(t) for t in promised)


def test_immersion_invariance_off_manifold_dynamics() -> None:
    """eta1' = A w2 - L(u_a) = -beta eta1 + gamma A eta2 and eta1'' + (p1+p2) eta1' + p1 p2 eta1 = 0."""
    ctrl = make_controller("ii", NOMINAL)
    g, p = ctrl.gains, ctrl.params
    k1 = g.p1 + g.p2 - p.beta
    k2 = g.p1 * g.p2

    def eta1(XX: np.ndarray) -> np.ndarray:
        return errors_of(ctrl)(XX)[:1]

    def eta1_dot(XX: np.ndarray) -> np.ndarray:
        return np.array([ctrl.evaluate(tuple(XX[:6]), XX[6], XX[7], SCALAR).aux.eta1_dot])

    for X, _, F, ev in random_states(ctrl, NOMINAL, seed=5, with_road=False):
        e1, e2 = ev.errors
        d1 = ev.aux.eta1_dot
        assert_matches(time_derivative(eta1, X, F), [[d1]], "I&I eta1'")
        assert_matches(np.array([d1]), [[-p.beta * e1, p.gamma * p.area * e2]], "I&I eta1' identity")
        assert_matches(time_derivative(eta1_dot, X, F), [[-(p.beta + k1) * d1, -k2 * e1]], "I&I eta1''")
        # the same second derivative with no analytic eta1' at all: nested differences of eta1
        def eta1_rate(XX: np.ndarray) -> np.ndarray:
            return time_derivative(eta1, XX, closed_loop(ctrl, NOMINAL, XX, 0.0)[0])

        second = time_derivative(eta1_rate, X, F)
        # (two nested differences carry more truncation error: docs/model.md section 11's 1e-4 holds)
        assert_matches(second, [[-(p.beta + k1) * d1, -k2 * e1]], "I&I eta1'' (nested)", rtol=1e-4)


def test_immersion_condition_on_the_manifold() -> None:
    """eta1 = eta2 = 0 is invariant and the closed loop there is the target: z2' = -z1 - c2 z2."""
    ctrl = make_controller("ii", NOMINAL)
    p, g = ctrl.params, ctrl.gains

    def z12(XX: np.ndarray) -> np.ndarray:
        tt = target_terms(tuple(XX[:6]), XX[6], g, p, SCALAR)
        return np.array([tt.z1, tt.z2])

    rng = np.random.default_rng(6)
    for _ in range(SAMPLES):
        x3 = rng.uniform(-0.1, 0.1)
        x1 = x3 + rng.uniform(-0.08, 0.08)
        x2, x4 = rng.uniform(-1.0, 1.0, 2)
        xb = x3 + rng.uniform(-0.05, 0.05)
        # x5 = u_a/A gives eta1 = 0; then x6 with x6 w3(x5, x6) = u_b gives eta2 = 0
        # (u_a does not depend on x5, x6; u_b not on x6)
        x5 = -ctrl.evaluate((x1, x2, x3, x4, 0.0, 1e-3), xb, p.theta, SCALAR).errors[0] / p.area
        probe = ctrl.evaluate((x1, x2, x3, x4, x5, 1e-3), xb, p.theta, SCALAR)
        u_b = 1e-3 * flow_factor(x5, 1e-3, p.p_s) - probe.errors[1]
        x6 = u_b / math.sqrt(p.p_s - math.copysign(1.0, u_b) * x5)
        X = np.array([x1, x2, x3, x4, x5, x6, xb, p.theta])
        F, ev = closed_loop(ctrl, NOMINAL, X, 0.0)
        assert abs(ev.errors[0]) <= 1e-9 * abs(p.area * x5) + 1e-9
        assert abs(ev.errors[1]) <= 1e-9 * abs(u_b) + 1e-12
        eta_dot = time_derivative(errors_of(ctrl), X, F)
        assert abs(eta_dot[0]) <= 1e-7 * p.area * abs(F[4]) + 1e-6, "eta1 leaves the manifold"
        assert abs(eta_dot[1]) <= 1e-7 * abs(F[5] * ev.aux.eta1_dot) + 1e-6 * abs(u_b) + 1e-9
        # on the manifold the 4-state + filter dynamics are the target's (paper eq. 28)
        z1, z2 = z12(X)
        e = ev.aux.target.e
        assert_matches(time_derivative(z12, X, F), [[-(g.c1 + e) * z1, z2], [-z1, -g.c2 * z2]], "target z'")


@pytest.mark.parametrize("alpha_scale", [0.95, 1.05])
def test_adaptive_ii_estimation_error(alpha_scale: float) -> None:
    """z = theta_est - theta* obeys z' = -k |s| z (plant alpha off nominal, any estimate)."""
    plant = NOMINAL.with_alpha_scale(alpha_scale)
    ctrl = make_controller("adaptive_ii", NOMINAL)

    def z(XX: np.ndarray) -> np.ndarray:
        return np.array([ctrl.estimate(tuple(XX[:6]), XX[7], SCALAR) - plant.theta])

    for X, _, F, ev in random_states(ctrl, plant, seed=7, with_road=True):
        s = X[1] - X[3]
        z0 = z(X)[0]
        assert ev.theta == pytest.approx(z0 + plant.theta, rel=1e-15)
        assert_matches(time_derivative(z, X, F), [[-ctrl.gains.k * abs(s) * z0]], "adaptive I&I z'")


def test_passive_commands_a_closed_valve() -> None:
    ctrl = make_controller("passive", NOMINAL)
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.normal(size=6) * np.array([0.05, 1.0, 0.05, 1.0, 5e6, 0.005])
        assert ctrl.step(0.0, x, 1e-3) == 0.0


def test_zero_force_error_dynamics_with_road() -> None:
    ctrl = make_controller("zero_force", NOMINAL)
    g, p = ctrl.gains, ctrl.params
    for X, r, F, ev in random_states(ctrl, NOMINAL, seed=8, with_road=True):
        z3, z4 = ev.errors
        h4 = (p.theta / p.gamma) * (p.k_t / p.m_us)
        mu_gamma = p.mu * p.gamma
        numeric = time_derivative(errors_of(ctrl), X, F)
        promised = [[-g.c3 * z3, mu_gamma * z4], [-g.c4 * z4, -mu_gamma * z3, h4 * r]]
        assert_matches(numeric, promised, "zero_force z'")
