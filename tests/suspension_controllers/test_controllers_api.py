"""Controller contract: registry, gains, bad input, scalar vs batch, reset/seeding, internal state."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from quarter_car_plant.elementwise import SCALAR
from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.base import ControllerDivergedError
from suspension_controllers.gains import (
    BacksteppingGains,
    ImmersionInvarianceGains,
)
from suspension_controllers.registry import (
    BUILTIN_LAWS,
    CONTROLLERS,
    describe,
    gain_parameters,
    gain_sets,
    make_controller,
    make_gains,
)

NAMES = ("passive", "zero_force", "backstepping", "ii", "adaptive_ii", "adaptive_backstepping")
NOMINAL = PlantParameters()


def states(n: int, seed: int = 0) -> np.ndarray:
    """n states in the physical box, shape (n, 6)."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 6))
    x[:, 2] = rng.uniform(-0.05, 0.05, n)
    x[:, 0] = x[:, 2] + rng.uniform(-0.08, 0.08, n)
    x[:, 1] = rng.uniform(-1.0, 1.0, n)
    x[:, 3] = rng.uniform(-1.0, 1.0, n)
    x[:, 4] = rng.uniform(-0.9, 0.9, n) * NOMINAL.p_s
    x[:, 5] = rng.uniform(-0.009, 0.009, n)
    return x


def test_registry_has_every_law() -> None:
    # the built-ins first, in this order; plugins (suspension_baselines, ...) after them
    assert tuple(CONTROLLERS)[: len(NAMES)] == NAMES == tuple(BUILTIN_LAWS)
    for name, cls in BUILTIN_LAWS.items():
        assert cls.name == name
        # u = 0 has no error coordinates; every designed law has some
        assert bool(cls.error_names) == (name != "passive")


def test_unknown_controller_names_it_and_lists_valid_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown controller 'h_infinity'.*backstepping.*adaptive_ii"):
        make_controller("h_infinity")


def test_unknown_gain_set_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"unknown gain set 'fast'.*paper.*rig_1khz"):
        make_controller("ii", gain_set="fast")


def test_unknown_gain_names_it_and_lists_valid_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown gain\(s\) c3 for ImmersionInvarianceGains.*p1, p2"):
        make_controller("ii", c3=10.0)


@pytest.mark.parametrize(
    ("name", "gain", "value", "message"),
    [
        ("ii", "p1", 0.0, "must be > 0"),
        ("ii", "p2", -3.0, "must be > 0"),
        ("backstepping", "c1", math.nan, "must be finite"),
        ("backstepping", "b3", -0.01, "must be >= 0"),
        ("adaptive_ii", "k", math.inf, "must be finite"),
        ("adaptive_backstepping", "adaptation_gain", 0.0, "must be > 0"),
        ("zero_force", "c4", "fast", "must be a number"),
        ("backstepping", "m2", 0.0, "must be > 0"),
    ],
)
def test_invalid_gain_values_are_named(name: str, gain: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=rf"{gain} {message}"):
        make_controller(name, **{gain: value})


def test_paper_gains() -> None:
    g = make_gains("backstepping", "paper")
    assert (g.eps0, g.m1, g.m2, g.kappa1) == (1.5, 0.055, 0.005, 0.0125)
    assert (g.c1, g.c2, g.c3, g.c4) == (200.0, 200.0, 200.0, 200.0)
    assert (g.b3, g.b4) == (0.0, 0.0)
    assert make_gains("backstepping", "paper_literal").b3 == 0.01
    assert make_gains("adaptive_backstepping", "paper_literal").b4 == 0.01
    assert (make_gains("ii").p1, make_gains("ii").p2) == (1200.0, 1200.0)
    assert make_gains("adaptive_ii").k == 20.0
    assert make_gains("adaptive_backstepping").adaptation_gain == 1e10


def test_gain_overrides_apply_on_top_of_the_set() -> None:
    g = make_gains("ii", "rig_1khz", p2=250.0)
    assert g.p2 == 250.0 and g.p1 == make_gains("ii", "rig_1khz").p1


def test_gain_parameters_for_the_node() -> None:
    params = gain_parameters("rig_1khz")
    by_name = {p.name: p for p in params}
    assert by_name["ii.p1"].default == make_gains("ii", "rig_1khz").p1
    assert by_name["ii.p1"].unit == "1/s"
    assert by_name["adaptive_ii.k"].unit == "1/m"
    assert by_name["backstepping.b3"].minimum == 0.0 and not by_name["backstepping.b3"].exclusive_minimum
    assert by_name["ii.p1"].minimum == 0.0 and by_name["ii.p1"].exclusive_minimum
    # every law with gains, plugins too; u = 0 has none
    laws = {p.name.split(".", 1)[0] for p in params}
    assert laws == {n for n, c in CONTROLLERS.items() if c.gains_type.fields()}
    assert set(NAMES) - {"passive"} <= laws
    assert all(p.description and p.unit for p in params)
    assert set(gain_sets()) == {"paper", "paper_literal", "rig_1khz"}
    assert describe()["controllers"]["ii"]["error_names"] == ("eta1", "eta2")


def test_gains_type_is_checked() -> None:
    with pytest.raises(TypeError, match="BacksteppingGains"):
        CONTROLLERS["backstepping"](NOMINAL, ImmersionInvarianceGains())


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ([0.0, 0.0, 0.0, 0.0, math.nan, 0.0], "state x5 is not finite"),
        ([0.0, math.inf, 0.0, 0.0, 0.0, 0.0], "state x2 is not finite"),
        ([0.0] * 5, "6 components"),
        (np.zeros((3, 5)), r"shape \(6,\) or \(N, 6\)"),
        (["a", 0, 0, 0, 0, 0], "must be numbers"),
    ],
)
def test_bad_state_is_a_clear_value_error(name: str, bad: object, message: str) -> None:
    ctrl = make_controller(name)
    with pytest.raises(ValueError, match=message):
        ctrl.step(0.0, bad, 1e-3)
    with pytest.raises(ValueError, match=message):
        ctrl.reset(bad)


def test_bad_batch_state_names_the_member() -> None:
    x = states(4)
    x[2, 3] = math.nan
    with pytest.raises(ValueError, match="state x4 of batch member 2 is not finite"):
        make_controller("ii").step(0.0, x, 1e-3)


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan])
def test_bad_dt(dt: float) -> None:
    with pytest.raises(ValueError, match="dt must be"):
        make_controller("backstepping").step(0.0, [0.0] * 6, dt)


def test_bad_seed_values() -> None:
    ctrl = make_controller("adaptive_ii")
    with pytest.raises(ValueError, match="theta_hat must be finite"):
        ctrl.reset([0.0] * 6, theta_hat=math.nan)
    with pytest.raises(ValueError, match="xb must be"):
        ctrl.reset([0.0] * 6, xb="left")


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("gain_set", ["paper", "rig_1khz"])
def test_scalar_and_batch_give_the_same_numbers(name: str, gain_set: str) -> None:
    n = 16
    x = states(n, seed=11)
    xb = x[:, 2] + np.linspace(-0.02, 0.02, n)
    theta = NOMINAL.theta * np.linspace(0.9, 1.1, n)
    batch = make_controller(name, NOMINAL, gain_set)
    batch.reset(x, xb=xb, theta_hat=theta)
    singles = [make_controller(name, NOMINAL, gain_set) for _ in range(n)]
    for i, c in enumerate(singles):
        c.reset(x[i], xb=xb[i], theta_hat=theta[i])
    for k in range(3):  # the internal state advances identically too
        xk = x + 1e-3 * k
        u = batch.step(k * 1e-3, xk, 1e-3)
        assert isinstance(u, np.ndarray) and u.shape == (n,)
        state = batch.internal_state()
        for i, c in enumerate(singles):
            ui = c.step(k * 1e-3, xk[i], 1e-3)
            assert isinstance(ui, float)
            assert ui == pytest.approx(u[i], rel=1e-12, abs=1e-15)
            si = c.internal_state()
            for key, value in si.items():
                assert value == pytest.approx(state[key][i], rel=1e-12, abs=1e-12), key


def test_component_sequence_batch_equals_n_by_6_batch() -> None:
    x = states(5, seed=3)
    a = make_controller("ii").step(0.0, x, 1e-3)
    b = make_controller("ii").step(0.0, [x[:, i] for i in range(6)], 1e-3)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("name", NAMES)
def test_internal_state_keys(name: str) -> None:
    ctrl = make_controller(name)
    x = states(1)[0]
    ctrl.reset(x)
    u = ctrl.step(0.0, x, 1e-3)
    state = ctrl.internal_state()
    assert state["u"] == u
    assert {"xb", "theta_hat", "xb_next", "theta_hat_next", *ctrl.error_names} <= set(state)
    if not ctrl.adaptive:
        assert state["theta_hat"] == NOMINAL.theta == state["theta_hat_next"]


def test_internal_state_before_use_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="before reset"):
        make_controller("ii").internal_state()


def test_step_resets_from_the_first_measurement() -> None:
    x = states(1, seed=5)[0]
    a, b = make_controller("backstepping"), make_controller("backstepping")
    b.reset(x)
    assert a.step(0.0, x, 1e-3) == b.step(0.0, x, 1e-3)
    assert a.internal_state()["xb"] == x[2]


@pytest.mark.parametrize("name", ["backstepping", "ii", "adaptive_ii", "adaptive_backstepping"])
def test_seeding_hands_over_the_internal_state(name: str) -> None:
    """A controller reset with another's xb_next/theta_hat_next continues like it.

    Exactly for the laws whose estimator is the estimate; adaptive I&I's estimate
    thetahat + beta1(x) is carried over as the estimate, so it continues without the beta1 change.
    """
    x = states(3, seed=9)
    running = make_controller(name)
    running.reset(x[0], xb=x[0][2] + 0.01, theta_hat=1.05 * NOMINAL.theta)
    running.step(0.0, x[0], 1e-3)
    seed = running.internal_state()
    fresh = make_controller(name)
    fresh.reset(x[1], t=1e-3, xb=seed["xb_next"], theta_hat=seed["theta_hat_next"])
    u_running = running.step(1e-3, x[1], 1e-3)
    u_fresh = fresh.step(1e-3, x[1], 1e-3)
    if name == "adaptive_ii":
        assert fresh.internal_state()["theta_hat"] == pytest.approx(seed["theta_hat_next"], rel=1e-15)
        assert u_fresh != u_running  # beta1(x) changed between the two states
    else:
        assert u_fresh == pytest.approx(u_running, rel=1e-12)
        assert fresh.internal_state()["theta_hat"] == pytest.approx(running.internal_state()["theta_hat"])


def test_adaptive_seed_is_the_estimate_the_law_uses() -> None:
    x = states(1, seed=2)[0]
    for name in ("adaptive_ii", "adaptive_backstepping", "backstepping"):
        ctrl = make_controller(name)
        ctrl.reset(x, theta_hat=1.1 * NOMINAL.theta)
        ctrl.step(0.0, x, 1e-3)
        assert ctrl.internal_state()["theta_hat"] == pytest.approx(1.1 * NOMINAL.theta, rel=1e-15)


def integrate_internal(
    ctrl, x: tuple, xb: float, est: float, dt: float, n: int = 2000
) -> tuple[float, float]:
    """RK4 of the internal-state ODE with x held."""

    def f(y: np.ndarray) -> np.ndarray:
        ev = ctrl.evaluate(x, y[0], y[1], SCALAR)
        return np.array(ctrl.internal_rates(x, y[0], y[1], ev, SCALAR))

    y, h = np.array([xb, est]), dt / n
    for _ in range(n):
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return float(y[0]), float(y[1])


@pytest.mark.parametrize("name", ["backstepping", "ii", "adaptive_ii", "adaptive_backstepping"])
@pytest.mark.parametrize("dt", [1e-3, 2e-2])
def test_internal_update_is_the_exact_solution_with_x_held(name: str, dt: float) -> None:
    # a large TF gain makes its estimator stiff, so the exact update matters
    overrides = {"adaptation_gain": 1e11} if name == "adaptive_backstepping" else {}
    ctrl = make_controller(name, **overrides)
    for x in states(4, seed=21):
        x = tuple(x.tolist())
        xb, est = x[2] + 0.015, 0.95 * NOMINAL.theta
        ev = ctrl.evaluate(x, xb, est, SCALAR)
        xb_exact, est_exact = ctrl.advance(x, xb, est, ev, dt, SCALAR)
        xb_rk4, est_rk4 = integrate_internal(ctrl, x, xb, est, dt)
        assert xb_exact == pytest.approx(xb_rk4, rel=1e-12, abs=1e-15)
        assert est_exact == pytest.approx(est_rk4, rel=1e-10)


def test_divergence_is_reported() -> None:
    # the largest Gamma the bounds allow (1e14) still runs away on this state: the bounds refuse
    # absurd values, the divergence check reports what is left
    ctrl = make_controller("adaptive_backstepping", adaptation_gain=1e14)
    x = states(1, seed=4)[0]
    with pytest.raises(ControllerDivergedError, match="adaptive_backstepping"):
        for k in range(50):
            ctrl.step(k * 1e-3, x, 1e-3)


def test_plant_parameters_are_checked() -> None:
    with pytest.raises(TypeError, match="PlantParameters"):
        CONTROLLERS["ii"]({"m_b": 290.0})  # type: ignore[arg-type]


def test_gains_are_typed_dataclasses() -> None:
    g = BacksteppingGains(c1=100)
    assert isinstance(g.c1, float)
    assert {f.name for f in BacksteppingGains.fields()} >= {"c1", "b3", "b4"}


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_every_gain_has_an_upper_bound_with_a_reason_and_the_sets_keep_within_it(name: str) -> None:
    gains_type = CONTROLLERS[name].gains_type
    for gain_set in ("paper", "paper_literal", "rig_1khz"):
        values = gains_type.from_set(gain_set).as_dict()
        for f in gains_type.fields():
            assert f.maximum is not None and math.isfinite(f.maximum) and f.maximum_reason, f.name
            assert values[f.name] <= f.maximum, (gain_set, f.name)
    for f in gains_type.fields():
        assert gains_type().replace(**{f.name: f.maximum}).as_dict()[f.name] == f.maximum  # inclusive
        bound = re.escape(f"{f.name} must be <= {f.maximum:g} (")
        with pytest.raises(ValueError, match=bound + r".+\), got 1e\+308"):
            gains_type().replace(**{f.name: 1e308})
