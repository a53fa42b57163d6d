"""Deterministic road profiles: the paper's bump, steps, sine; rates are exact derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from road_profile.profiles import CosineBump, FlatRoad, RoadProfile, SineRoad, StepRoad


def test_bump_is_the_papers_formula():
    t = np.linspace(0.0, 1.0, 2001)
    height, _ = CosineBump().sample(t)
    paper = np.where((t >= 0.5) & (t <= 0.75), 0.04 * (1.0 - np.cos(8.0 * np.pi * t)), 0.0)
    np.testing.assert_allclose(height, paper, rtol=0, atol=1e-15)
    assert np.max(height) == pytest.approx(0.08)
    assert CosineBump().sample(0.625)[0] == pytest.approx(0.08)
    assert CosineBump().end == 0.75


def test_bump_parameters_shift_and_scale_it():
    bump = CosineBump(amplitude=0.02, start=1.0, duration=0.5)
    assert bump.sample(0.99) == (0.0, 0.0)
    assert bump.sample(1.25)[0] == pytest.approx(0.04)
    assert bump.sample(1.51) == (0.0, 0.0)


PROFILES = [
    CosineBump(),
    CosineBump(amplitude=-0.01, start=0.2, duration=0.1),
    StepRoad(height=0.03, start=0.4, rise_time=0.2),
    SineRoad(amplitude=0.02, frequency=3.0, phase=0.3, start=0.1),
]


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: type(p).__name__)
def test_rate_is_the_derivative_of_height(profile):
    # offset from the breakpoints, so no central difference straddles a kink
    t = np.linspace(0.0, 1.0, 4001) + 1.234e-5
    h = 1e-6
    numeric = (profile.sample(t + h)[0] - profile.sample(t - h)[0]) / (2 * h)
    _, rate = profile.sample(t)
    np.testing.assert_allclose(numeric, rate, rtol=1e-6, atol=1e-6 * np.max(np.abs(rate)))


@pytest.mark.parametrize("profile", [*PROFILES, FlatRoad(), StepRoad()], ids=lambda p: type(p).__name__)
def test_sample_is_vectorised_and_scalar_in_scalar_out(profile):
    assert isinstance(profile, RoadProfile)
    t = np.linspace(0.0, 1.0, 12).reshape(3, 4)
    h, r = profile.sample(t)
    assert h.shape == (3, 4) and r.shape == (3, 4)
    for i, ti in enumerate(t.ravel()):
        hs, rs = profile.sample(float(ti))
        assert isinstance(hs, float) and isinstance(rs, float)
        assert hs == h.ravel()[i] and rs == r.ravel()[i]


def test_ideal_step_jumps_with_zero_rate():
    step = StepRoad(height=0.05, start=0.5)
    h, r = step.sample(np.array([0.499, 0.5, 0.7]))
    assert h.tolist() == [0.0, 0.05, 0.05]
    assert r.tolist() == [0.0, 0.0, 0.0]


def test_smoothed_step_is_continuous_and_reaches_the_height():
    step = StepRoad(height=0.05, start=0.5, rise_time=0.1)
    h, r = step.sample(np.array([0.5, 0.55, 0.6, 0.7]))
    assert h[0] == 0.0 and h[1] == pytest.approx(0.025) and h[2] == pytest.approx(0.05) and h[3] == 0.05
    assert r[1] == pytest.approx(0.05 * math.pi / (2 * 0.1))
    assert step.end == pytest.approx(0.6)


def test_sine_starts_at_start():
    sine = SineRoad(amplitude=0.01, frequency=2.0, start=0.5)
    assert sine.sample(0.4) == (0.0, 0.0)
    assert sine.sample(0.625)[0] == pytest.approx(0.01)
    assert sine.sample(0.5)[1] == pytest.approx(0.01 * 2 * math.pi * 2.0)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: CosineBump(duration=0.0), "duration"),
        (lambda: CosineBump(amplitude=math.nan), "amplitude"),
        (lambda: StepRoad(rise_time=-0.1), "rise_time"),
        (lambda: SineRoad(frequency=0.0), "frequency"),
        (lambda: SineRoad(amplitude="big"), "amplitude"),
    ],
)
def test_invalid_values_name_the_parameter(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_non_finite_times_are_rejected():
    with pytest.raises(ValueError, match="finite"):
        CosineBump().sample(np.array([0.0, math.nan]))
