"""Batch mode: member i of a batch run equals the one-at-a-time run of variation i."""

from __future__ import annotations

import numpy as np
import pytest

from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump, StepRoad
from simulator_support import LinearFeedback
from suspension_controllers.registry import make_controller
from suspension_sim.batch import alpha_variations, simulate_batch
from suspension_sim.simulator import simulate

EARLY_BUMP = CosineBump(start=0.05, duration=0.1)
SHORT = {"duration": 0.2}
NOMINAL = PlantParameters()


def assert_same_run(batch_member, single, rtol=0.0):
    for name in ("states", "u", "u_applied", "body_acceleration", "suspension_travel", "xb", "theta_hat"):
        a, b = getattr(batch_member, name), getattr(single, name)
        if rtol == 0.0:
            np.testing.assert_array_equal(a, b, err_msg=name)
        else:
            # each state component against its own largest excursion
            scale = np.max(np.abs(b), axis=0)
            assert np.all(np.abs(a - b) <= rtol * scale), (name, np.max(np.abs(a - b) / (scale + 1e-300)))


def test_batch_members_equal_single_runs_bit_for_bit():
    params = [NOMINAL.with_alpha_scale(0.95), NOMINAL, NOMINAL.replace(m_b=320.0, c_a=1500.0)]
    batch = simulate_batch(LinearFeedback(), EARLY_BUMP, params, delay_steps=1, **SHORT)
    assert batch.states.shape == (3, 201, 6) and batch.u.shape == (3, 201)
    for i, p in enumerate(params):
        single = simulate(LinearFeedback(), EARLY_BUMP, p, delay_steps=1, **SHORT)
        assert_same_run(batch.member(i), single)
        assert batch.member(i).metrics == single.metrics
    assert batch.metrics.peak_body_acceleration.shape == (3,)


def test_batch_with_one_road_per_member_and_initial_states():
    params = [NOMINAL, NOMINAL]
    roads = [EARLY_BUMP, StepRoad(height=0.02, start=0.05, rise_time=0.05)]
    x0 = np.array([[0.0] * 6, [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]])
    batch = simulate_batch(LinearFeedback(), roads, params, x0=x0, **SHORT)
    for i in range(2):
        single = simulate(LinearFeedback(), roads[i], params[i], x0=x0[i], **SHORT)
        assert_same_run(batch.member(i), single)
    np.testing.assert_array_equal(batch.road[1], roads[1].sample(batch.t)[0])


@pytest.mark.parametrize("name", ["backstepping", "adaptive_ii"])
def test_batch_with_a_real_law_equals_single_runs(name):
    params = alpha_variations([0.95, 1.0, 1.05])
    ctrl = make_controller(name, NOMINAL)
    batch = simulate_batch(ctrl, EARLY_BUMP, params, theta_hat0=1.05 * NOMINAL.theta, **SHORT)
    for i, p in enumerate(params):
        single = simulate(make_controller(name, NOMINAL), EARLY_BUMP, p, theta_hat0=1.05 * NOMINAL.theta,
                          **SHORT)
        # numpy and math may round a power or a division differently in the last bit
        assert_same_run(batch.member(i), single, rtol=1e-9)
        assert batch.member(i).metrics.peak_body_acceleration == pytest.approx(
            single.metrics.peak_body_acceleration, rel=1e-9)


def test_a_diverging_member_is_masked_and_the_others_go_on():
    params = [NOMINAL, NOMINAL, NOMINAL]
    x0 = np.zeros((3, 6))
    x0[1, 1] = 1e300  # member 1 overflows at once
    batch = simulate_batch(LinearFeedback(), EARLY_BUMP, params, x0=x0, **SHORT)
    assert batch.diverged.tolist() == [False, True, False]
    assert batch.diverged_at[1] <= 2e-3
    assert np.all(np.isnan(batch.states[1, 2:]))
    single = simulate(LinearFeedback(), EARLY_BUMP, NOMINAL, **SHORT)
    assert_same_run(batch.member(0), single)
    assert_same_run(batch.member(2), single)
    assert batch.metrics.diverged.tolist() == [False, True, False]


def test_a_diverging_law_member_does_not_stop_a_real_law_batch():
    # a law that blows up for one member must not raise for the whole batch
    params = alpha_variations([0.9, 1.0])
    ctrl = make_controller("backstepping", NOMINAL)
    x0 = np.zeros((2, 6))
    x0[0, 4] = 5.0 * NOMINAL.p_s  # an absurd initial pressure for member 0
    x0[0, 1] = 50.0
    # the law's answer to it is absurd too; with the amplifier widened it reaches the plant
    batch = simulate_batch(ctrl, EARLY_BUMP, params, x0=x0, command_limit=1e300, **SHORT)
    assert batch.diverged.tolist() == [True, False]
    single = simulate(make_controller("backstepping", NOMINAL), EARLY_BUMP, params[1], command_limit=1e300,
                      **SHORT)
    assert_same_run(batch.member(1), single, rtol=1e-9)
    assert ctrl.mask_divergence is False  # restored after the run


def test_batch_needs_parameters_and_matching_roads():
    with pytest.raises(ValueError, match="at least one"):
        simulate_batch(LinearFeedback(), EARLY_BUMP, [], **SHORT)
    with pytest.raises(ValueError, match="2 road profiles for 3"):
        simulate_batch(LinearFeedback(), [EARLY_BUMP] * 2, [NOMINAL] * 3, **SHORT)
    with pytest.raises(ValueError, match="theta_hat0"):
        simulate_batch(LinearFeedback(), EARLY_BUMP, [NOMINAL] * 3, theta_hat0=[1.0, 2.0], **SHORT)
