"""The baselines package: found through its entry points, the LQR gain is python-control's for the
documented weights on the plant linearised about rest, and both laws run on the paper's bump."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from quarter_car_plant.model import state_derivative
from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump
from suspension_baselines.linear_model import rest_linearisation
from suspension_baselines.lqr import LinearQuadratic, LqrGains
from suspension_baselines.skyhook import Skyhook
from suspension_controllers.registry import CONTROLLERS, make_controller
from suspension_sim.simulator import simulate

control = pytest.importorskip("control")
NOMINAL = PlantParameters()
SCALES = np.array([0.01, 0.1, 0.01, 0.1, 1.0e6, 1.0e-3])


def jacobian_at_rest(p: PlantParameters) -> tuple[np.ndarray, np.ndarray]:
    """A, B by central differences of the plant's own vector field at x = 0, u = 0, r = 0, with x6
    moved off the flow law's seam by the same step on both sides (its slope is the same there)."""
    x0 = np.zeros(6)
    a = np.zeros((6, 6))
    for j in range(6):
        h = 1e-6 * SCALES[j]
        dx = np.zeros(6)
        dx[j] = h
        a[:, j] = (state_derivative(x0 + dx, 0.0, 0.0, p) - state_derivative(x0 - dx, 0.0, 0.0, p)) / (2 * h)
    b = (state_derivative(x0, 1e-8, 0.0, p) - state_derivative(x0, -1e-8, 0.0, p)) / 2e-8
    return a, b


def test_both_baselines_come_from_their_entry_points() -> None:
    sources = CONTROLLERS.sources()
    for name, cls in (("skyhook", Skyhook), ("lqr", LinearQuadratic)):
        assert CONTROLLERS[name] is cls
        assert sources[name].origin == "plugin"
        assert sources[name].distribution.startswith("suspension_baselines")
        assert not sources[name].compiled_step


def test_rest_linearisation_is_the_plants_jacobian() -> None:
    for p in (NOMINAL, NOMINAL.with_alpha_scale(1.05).replace(beta=3.0)):
        a, b, _ = rest_linearisation(p)
        a_fd, b_fd = jacobian_at_rest(p)
        for i in range(6):
            scale = np.max(np.abs(a[i] * SCALES)) + 1e-300
            np.testing.assert_allclose(a_fd[i] * SCALES, a[i] * SCALES, rtol=0, atol=1e-6 * scale)
        np.testing.assert_allclose(b_fd, b, rtol=1e-7)


@pytest.mark.parametrize("weights", [{}, {"q_acc": 10.0, "r_u": 1e4, "q_wheel": 0.0}])
def test_lqr_gain_is_python_controls_for_the_documented_weights(weights: dict[str, float]) -> None:
    g = LqrGains().replace(**weights)
    # the rest linearisation (the plant's own Jacobian: the test above); the cost written out here
    a, b, _ = rest_linearisation(NOMINAL)
    # the documented cost, written out: q_acc a_b^2 + q_travel (x1-x3)^2 + q_wheel x3^2 + q_body x1^2
    accel = a[1]
    travel = np.array([1.0, 0, -1.0, 0, 0, 0])
    wheel = np.array([0, 0, 1.0, 0, 0, 0])
    body = np.array([1.0, 0, 0, 0, 0, 0])
    q = (g.q_acc * np.outer(accel, accel) + g.q_travel * np.outer(travel, travel)
         + g.q_wheel * np.outer(wheel, wheel) + g.q_body * np.outer(body, body))
    k_ref, _, poles = control.lqr(a, b.reshape(6, 1), q, np.array([[g.r_u]]))
    law = LinearQuadratic(NOMINAL, g)
    k = np.array(law.gain_row)
    np.testing.assert_allclose(k * SCALES, np.asarray(k_ref).reshape(6) * SCALES, rtol=1e-5,
                               atol=1e-9 * np.max(np.abs(k * SCALES)))
    assert np.all(np.real(poles) < 0)
    # at rest the flow gain is sqrt(P_s): the command is exactly -K x
    x = np.array([0.01, 0.05, 0.002, -0.1, 0.0, 0.0])
    assert law.step(0.0, x, 1e-3) == pytest.approx(-(k @ x), rel=1e-12)


def test_lqr_schedules_the_command_on_the_flow_gain() -> None:
    law = LinearQuadratic(NOMINAL, LqrGains())
    k = np.array(law.gain_row)
    x = np.array([0.0, 0.3, 0.0, 0.0, 0.5 * NOMINAL.p_s, 0.0])
    u_linear = -(k @ x)
    # the pressure opposes flow on the branch u opens into when sgn(u) x5 > 0: a larger command
    w3 = np.sqrt(NOMINAL.p_s - np.sign(u_linear) * x[4])
    assert law.step(0.0, x, 1e-3) == pytest.approx(u_linear * np.sqrt(NOMINAL.p_s) / w3, rel=1e-12)


TIMINGS = {"20 kHz": (20000.0, 1, 0, "paper"), "1 kHz, delay 1": (1000.0, 20, 1, "rig_1khz")}


def _bump_run(law: str, timing: str) -> Any:
    rate_hz, substeps, delay, gain_set = TIMINGS[timing]
    return simulate(make_controller(law, NOMINAL, gain_set), CosineBump(), NOMINAL, rate_hz=rate_hz,
                    substeps=substeps, delay_steps=delay, duration=1.5, on_divergence="stop")


@pytest.fixture(scope="module")
def passive_runs() -> dict[str, Any]:
    return {timing: _bump_run("passive", timing).metrics for timing in TIMINGS}


@pytest.mark.parametrize("name", ["skyhook", "lqr"])
@pytest.mark.parametrize("timing", list(TIMINGS))
def test_baselines_ride_the_bump_better_than_the_locked_piston(
    name: str, timing: str, passive_runs: dict[str, Any]
) -> None:
    run = _bump_run(name, timing)
    assert not run.diverged
    assert not run.metrics.travel_exceeded
    # the locked piston (passive, u = 0) passes the whole bump to the body: 5x less at least
    assert run.metrics.rms_body_acceleration < 0.2 * passive_runs[timing].rms_body_acceleration


def test_skyhook_asks_for_the_skyhook_force_through_the_actuator_model() -> None:
    g = Skyhook(NOMINAL).gains
    law = Skyhook(NOMINAL, g)
    # body moving up at 0.1 m/s, everything else at rest: the wanted pressure is -c_sky x2 / A
    x = (0.0, 0.1, 0.0, 0.0, 0.0, 0.0)
    law.reset(x)
    law.step(0.0, x, 1e-3)
    state = law.internal_state()
    assert state["e_pressure"] == pytest.approx(g.c_sky * 0.1 / NOMINAL.area)
    # the spool stage: with x6 = 0, u = tau c_v x6_d = -tau c_v e_spool
    assert state["u"] == pytest.approx(-NOMINAL.tau * g.c_v * state["e_spool"], rel=1e-12)
    # the flow stage: x6_d w3(x5 = 0) = q_d = (theta s + P_d' + c_p P_d) / gamma, with the model's
    # body acceleration a_b = -C_a s / M_b in P_d' = -c_sky a_b / A
    p_d = -g.c_sky * 0.1 / NOMINAL.area
    p_d_rate = -g.c_sky * (-NOMINAL.c_a * 0.1 / NOMINAL.m_b) / NOMINAL.area
    q_d = (NOMINAL.theta * 0.1 + p_d_rate + g.c_p * p_d) / NOMINAL.gamma
    assert -state["e_spool"] * np.sqrt(NOMINAL.p_s) == pytest.approx(q_d, rel=1e-12)
