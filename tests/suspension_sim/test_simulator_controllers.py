"""The simulator with the real control laws of suspension_controllers (registry contract)."""

from __future__ import annotations

import numpy as np
import pytest

from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump
from suspension_controllers.registry import CONTROLLERS, make_controller
from suspension_sim.simulator import simulate

NOMINAL = PlantParameters()
BUMP = CosineBump()  # the paper's 8 cm bump at 0.5-0.75 s


@pytest.mark.parametrize("name", ["backstepping", "adaptive_ii", "adaptive_backstepping"])
def test_laws_ride_the_papers_bump_at_1khz_within_the_travel_limit(name):
    result = simulate(make_controller(name, NOMINAL), BUMP, NOMINAL, duration=1.5)
    m = result.metrics
    assert not m.diverged
    assert m.peak_suspension_travel < NOMINAL.travel_limit
    # the active law isolates the body far better than the closed-valve car (~70 m/s^2)
    assert m.peak_body_acceleration < 40.0
    assert np.isfinite(m.settling_time)
    assert result.controller_name == name


def test_non_adaptive_law_keeps_the_nominal_theta_under_a_perturbed_plant():
    for scale in (0.95, 1.05):
        result = simulate(make_controller("backstepping", NOMINAL), BUMP, NOMINAL,
                          plant_alpha_scale=scale, duration=1.0)
        assert np.all(result.theta_hat == NOMINAL.theta)
        assert result.metrics.final_theta_hat_error == pytest.approx(1.0 / scale - 1.0, rel=1e-12)


def test_adaptive_estimate_starts_where_asked():
    theta0 = 1.1 * NOMINAL.theta
    result = simulate(make_controller("adaptive_ii", NOMINAL), BUMP, NOMINAL, theta_hat0=theta0, duration=1.0)
    assert result.theta_hat[0] == pytest.approx(theta0)
    assert not np.all(result.theta_hat == theta0)  # it adapts during the bump


def test_ii_with_the_papers_gains_misbehaves_at_1khz_but_not_at_20khz():
    """docs/model.md section 10: p = 1200 rad/s needs p Ts < 1; 1 kHz has p Ts = 1.2."""
    early = CosineBump(start=0.05)
    slow = simulate(make_controller("ii", NOMINAL), early, NOMINAL, duration=0.5, on_divergence="stop")
    fast = simulate(make_controller("ii", NOMINAL), early, NOMINAL, duration=0.5, rate_hz=20000.0,
                    substeps=1)
    assert not fast.metrics.diverged
    assert fast.metrics.peak_suspension_travel < NOMINAL.travel_limit
    fast_peak = fast.metrics.peak_body_acceleration
    # With the servo amplifier's 1 V limit the sampled instability shows as chatter: the spool
    # bangs between its stops for most of the run (0.315 of 0.5 s; 0 at 20 kHz) and the RMS body
    # acceleration is 3.5x the 20 kHz one, while the peak stays near it (17.6 vs 16.6 m/s^2).
    assert slow.metrics.spool_saturation_time > 0.2 and fast.metrics.spool_saturation_time == 0.0
    assert slow.metrics.rms_body_acceleration > 3 * fast.metrics.rms_body_acceleration
    # with the amplifier widened the same law's commands reach 1030 m/s^2 of body acceleration
    wide = simulate(make_controller("ii", NOMINAL), early, NOMINAL, duration=0.5, on_divergence="stop",
                    command_limit=1e300)
    assert wide.metrics.diverged or wide.metrics.peak_body_acceleration > 10 * fast_peak


def test_registry_laws_all_run_through_the_simulator():
    for name in CONTROLLERS:
        result = simulate(make_controller(name, NOMINAL), BUMP, NOMINAL, duration=0.1, on_divergence="stop")
        assert result.t.size == 101
        assert {"xb", "theta_hat"} <= set(result.controller_state)
