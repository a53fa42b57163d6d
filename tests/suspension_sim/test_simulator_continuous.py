"""Continuous mode: the loop at >= 20 kHz converges as the rate grows (docs/simulator.md)."""

from __future__ import annotations

import numpy as np
import pytest

from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump
from suspension_controllers.registry import make_controller
from suspension_sim.simulator import CONTINUOUS_MIN_RATE_HZ, simulate, simulate_continuous

NOMINAL = PlantParameters()
EARLY_BUMP = CosineBump(start=0.05)  # the paper's bump, moved early to keep the runs short
DURATION = 0.3


def run(rate_hz: float):
    # the I&I law is the one most sensitive to the hold (p1 = p2 = 1200 rad/s)
    return simulate_continuous(make_controller("ii", NOMINAL), EARLY_BUMP, NOMINAL, rate_hz=rate_hz,
                               duration=DURATION)


def test_continuous_mode_converges_with_the_rate():
    reference = run(2 * CONTINUOUS_MIN_RATE_HZ)  # 40 kHz
    continuous = run(CONTINUOUS_MIN_RATE_HZ)
    coarse = simulate(make_controller("ii", NOMINAL), EARLY_BUMP, NOMINAL, rate_hz=10000.0, substeps=2,
                      duration=DURATION)
    assert continuous.t.size == 6001
    # on a common 10 kHz grid, body travel x1 against the 40 kHz run
    ref = reference.every(4)
    errors = [
        np.max(np.abs(run_.every(stride).body_position - ref.body_position))
        for run_, stride in ((coarse, 1), (continuous, 2))
    ]
    peak = np.max(np.abs(ref.body_position))
    # the hold's error is first order in Ts: (100 - 25 us) / (50 - 25 us) = 3
    assert 2.0 < errors[0] / errors[1] < 4.5, errors
    # at 20 kHz the body travel is within 0.1 % of its peak of the 40 kHz answer
    assert errors[1] < 1e-3 * peak, (errors, peak)
    m20, m40 = continuous.metrics, reference.metrics
    assert m20.peak_body_acceleration == pytest.approx(m40.peak_body_acceleration, rel=0.01)
    assert m20.peak_suspension_travel == pytest.approx(m40.peak_suspension_travel, rel=0.005)


def test_continuous_mode_rejects_slow_rates_and_delay():
    ctrl = make_controller("backstepping", NOMINAL)
    with pytest.raises(ValueError, match="20000"):
        simulate_continuous(ctrl, rate_hz=5000.0)
    with pytest.raises(ValueError, match="delay"):
        simulate_continuous(ctrl, delay_steps=1)
