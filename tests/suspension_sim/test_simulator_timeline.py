"""The offline simulator keeps the rig timeline: x_k -> (r_k, r'_k) -> u_k -> x_{k+1} with u_{k-d}."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from road_profile.profiles import CosineBump, SineRoad
from simulator_support import BlowsUpAt, LinearFeedback, Recording, ZeroCommand
from suspension_sim.simulator import SimulationSettings, simulate

SHORT = {"duration": 0.3, "rate_hz": 1000.0}
EARLY_BUMP = CosineBump(start=0.05, duration=0.1)


def step_by_step(controller, road, params, rate_hz, substeps, delay, n, initial_command=0.0):
    """What a lockstep node does, one sample at a time, written without the simulator."""
    plant = QuarterCarPlant(params, None, substeps)
    controller.reset(np.zeros(6))
    pending = [initial_command] * delay
    states, commands, applied = [], [], []
    for k in range(n + 1):
        t = k / rate_hz
        x = tuple(float(v) for v in plant.state)
        u = controller.step(t, x, 1.0 / rate_hz)
        r, r_rate = road.sample(t)  # one scalar sample, as the road node publishes it
        pending.append(u)
        held = pending.pop(0)
        states.append(x)
        commands.append(u)
        applied.append(held)
        if k < n:
            plant.step(held, 1.0 / rate_hz, r, r_rate)
    return np.array(states), np.array(commands), np.array(applied)


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_simulator_equals_a_step_by_step_loop_bit_for_bit(delay):
    params = PlantParameters().with_alpha_scale(1.05)
    result = simulate(LinearFeedback(), EARLY_BUMP, params, delay_steps=delay, substeps=7, **SHORT)
    states, commands, applied = step_by_step(LinearFeedback(), EARLY_BUMP, params, 1000.0, 7, delay, 300)
    np.testing.assert_array_equal(result.states, states)
    np.testing.assert_array_equal(result.u, commands)
    np.testing.assert_array_equal(result.u_applied, applied)
    assert result.states.shape == (301, 6)
    assert np.max(np.abs(result.states[:, 0])) > 1e-4  # the bump moved the car


def test_controller_sees_t_k_and_x_k():
    ctrl = Recording()
    result = simulate(ctrl, EARLY_BUMP, **SHORT)
    assert len(ctrl.calls) == result.t.size == 301
    for k, (t, x, dt) in enumerate(ctrl.calls):
        assert t == k / 1000.0 == result.t[k]
        assert x == tuple(result.states[k])
        assert dt == 1e-3


def test_delay_shifts_the_applied_command_by_d_samples():
    result = simulate(LinearFeedback(), EARLY_BUMP, delay_steps=3, initial_command=0.0002, **SHORT)
    np.testing.assert_array_equal(result.u_applied[3:], result.u[:-3])
    assert result.u_applied[:3].tolist() == [0.0002] * 3
    undelayed = simulate(LinearFeedback(), EARLY_BUMP, **SHORT)
    np.testing.assert_array_equal(undelayed.u_applied, undelayed.u)
    assert np.max(np.abs(undelayed.states - result.states)) > 0.0


def test_road_is_held_first_order_from_its_samples():
    # a ramp is exact under a first-order hold: halving the hold interval (same RK4 step) changes
    # nothing but rounding; a zero-order hold of the road would differ by ~ r' dt
    ramp = SineRoad(amplitude=0.02, frequency=1e-3)  # r ~ 0.02 * 2 pi 1e-3 t, a ramp over 0.3 s
    coarse = simulate(ZeroCommand(), ramp, duration=0.3, rate_hz=1000.0, substeps=10)
    fine = simulate(ZeroCommand(), ramp, duration=0.3, rate_hz=2000.0, substeps=5)
    scale = np.max(np.abs(coarse.states[:, :5]), axis=0)  # the closed valve keeps x6 = 0
    assert np.all(scale > 0.0)
    mismatch = np.max(np.abs(fine.states[::2, :5] - coarse.states[:, :5]) / scale)
    assert mismatch < 1e-9

    class HeldRoad:  # the same samples with the rate dropped: a zero-order hold of the road
        def sample(self, t):
            return ramp.sample(t)[0], 0.0 * np.asarray(ramp.sample(t)[1])

    coarse_zoh = simulate(ZeroCommand(), HeldRoad(), duration=0.3, rate_hz=1000.0, substeps=10)
    fine_zoh = simulate(ZeroCommand(), HeldRoad(), duration=0.3, rate_hz=2000.0, substeps=5)
    assert np.max(np.abs(fine_zoh.states[::2, :5] - coarse_zoh.states[:, :5]) / scale) > 1e3 * mismatch
    assert coarse.road.tolist() == [float(ramp.sample(t)[0]) for t in coarse.t]


def test_result_series_and_outputs():
    p = PlantParameters()
    result = simulate(LinearFeedback(), EARLY_BUMP, p, **SHORT)
    x = result.states
    accel = (p.area * x[:, 4] - p.k_a * (x[:, 0] - x[:, 2]) - p.c_a * (x[:, 1] - x[:, 3])) / p.m_b
    np.testing.assert_allclose(result.body_acceleration, accel, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(result.suspension_travel, x[:, 0] - x[:, 2])
    np.testing.assert_array_equal(result.road, EARLY_BUMP.sample(result.t)[0])
    assert result.xb.shape == result.theta_hat.shape == result.t.shape
    assert result.spool_on_stop.dtype == bool and result.travel_exceeded.dtype == bool
    assert "u" in result.controller_state
    assert result.settle_reference == EARLY_BUMP.end
    assert result.every(10).t.tolist() == result.t[::10].tolist()
    assert result.every(10).states.shape == (31, 6)


def test_plant_perturbation_does_not_reach_the_controller():
    nominal = PlantParameters()
    result = simulate(LinearFeedback(), EARLY_BUMP, nominal, plant_alpha_scale=1.05, **SHORT)
    assert result.plant_params.alpha == pytest.approx(1.05 * nominal.alpha)
    assert result.theta_true == pytest.approx(1.05 * nominal.theta)
    # LinearFeedback reports a fixed theta_hat of 1.5e10; the error is relative to the *true* theta
    assert result.metrics.final_theta_hat_error == pytest.approx(1.5e10 / (1.05 * nominal.theta) - 1.0)


def test_controller_divergence_stops_the_run_or_raises():
    with pytest.raises(ValueError, match="command must be finite"):
        simulate(BlowsUpAt(0.1), EARLY_BUMP, **SHORT)
    result = simulate(BlowsUpAt(0.1), EARLY_BUMP, on_divergence="stop", **SHORT)
    assert result.diverged and result.diverged_at == pytest.approx(0.1)
    k = 100
    assert np.all(np.isfinite(result.states[:k])) and np.all(np.isnan(result.states[k:]))
    assert result.metrics.diverged and math.isinf(result.metrics.settling_time)


def test_plant_divergence_is_reported_with_the_state():
    class Absurd(ZeroCommand):
        def step(self, t, x, dt):
            return 1e308 if t >= 0.05 else 0.0

    # the amplifier (command_limit, 1 V) keeps such a command out of the plant; widened to let it
    # through, the plant itself must report the divergence
    with pytest.raises(FloatingPointError, match=r"plant state x\d"):
        simulate(Absurd(), EARLY_BUMP, command_limit=1e308, **SHORT)
    result = simulate(Absurd(), EARLY_BUMP, on_divergence="stop", command_limit=1e308, **SHORT)
    assert result.diverged and result.diverged_at == pytest.approx(0.051)


def test_the_amplifier_limit_keeps_an_absurd_command_out_of_the_plant():
    class Absurd(ZeroCommand):
        def step(self, t, x, dt):
            return 1e308 if t >= 0.05 else 0.0

    result = simulate(Absurd(), EARLY_BUMP, **SHORT)
    assert not result.diverged and np.all(np.isfinite(result.states))
    assert np.max(result.u_applied) == 1.0  # what the valve got: the amplifier's saturation


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"duration": 0.0}, "duration"),
        ({"duration": 0.0015, "rate_hz": 1000.0}, "whole number"),
        ({"rate_hz": -5.0}, "rate_hz"),
        ({"substeps": 0}, "substeps"),
        ({"delay_steps": 1.5}, "delay_steps"),
        ({"initial_command": math.nan}, "initial_command"),
    ],
)
def test_invalid_settings_name_the_setting(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimulationSettings(**kwargs)


def test_unknown_setting_and_bad_mode_are_rejected():
    with pytest.raises(ValueError, match="unknown simulation setting.*rate"):
        simulate(ZeroCommand(), rate=1000.0)
    with pytest.raises(ValueError, match="on_divergence"):
        simulate(ZeroCommand(), on_divergence="ignore", **SHORT)
