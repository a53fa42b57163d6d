"""ISO 8608 random road: class PSD, reproducibility, exact rate, fade-in."""

from __future__ import annotations

import numpy as np
import pytest

from road_profile.iso8608 import CLASS_PSD_AT_REFERENCE, ISO8608Road


def test_class_psd_values_follow_the_standard():
    # Gd(n0 = 0.1 cycles/m): A = 16e-6 m^3 and a factor 4 per class
    assert CLASS_PSD_AT_REFERENCE["A"] == pytest.approx(16e-6)
    assert CLASS_PSD_AT_REFERENCE["H"] == pytest.approx(16e-6 * 4**7)
    road = ISO8608Road(road_class="C")
    assert road.psd(0.1) == pytest.approx(256e-6)
    assert road.psd(0.2) == pytest.approx(256e-6 / 4.0)  # waviness 2


def test_same_seed_same_road_other_seed_other_road():
    t = np.linspace(0.0, 5.0, 501)
    a = ISO8608Road(road_class="D", seed=4).sample(t)
    b = ISO8608Road(road_class="D", seed=4).sample(t)
    c = ISO8608Road(road_class="D", seed=5).sample(t)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert np.max(np.abs(a[0] - c[0])) > 1e-3


def test_variance_matches_the_psd_integral():
    road = ISO8608Road(road_class="C", speed=20.0, fade_in=0.0)
    g0, n0 = CLASS_PSD_AT_REFERENCE["C"], 0.1
    n1, n2 = road.min_spatial_frequency, road.max_spatial_frequency
    integral = g0 * n0**2 * (1.0 / n1 - 1.0 / n2)  # integral of Gd(n0) (n/n0)^-2 over [n1, n2]
    assert road.variance == pytest.approx(integral, rel=0.01)
    # the sampled road has that variance: random times over many of the longest wavelengths,
    # averaged over a few seeds
    t = np.random.default_rng(0).uniform(0.0, 1000.0, 3000)
    variances = [np.var(ISO8608Road(road_class="C", seed=s, fade_in=0.0).sample(t)[0]) for s in range(4)]
    assert np.mean(variances) == pytest.approx(road.variance, rel=0.08)


def test_classes_differ_by_a_factor_four_in_variance():
    variances = [ISO8608Road(road_class=c).variance for c in "ABCD"]
    for a, b in zip(variances, variances[1:]):
        assert b / a == pytest.approx(4.0)


def test_rate_is_the_derivative_of_height_including_the_fade_in():
    road = ISO8608Road(road_class="E", speed=15.0, fade_in=0.4, start=0.2)
    t = np.linspace(0.0, 2.0, 2001)
    h = 1e-6
    numeric = (road.sample(t + h)[0] - road.sample(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(road.sample(t)[1], numeric, rtol=1e-5, atol=1e-6)


def test_road_starts_at_rest_and_is_zero_before_start():
    road = ISO8608Road(road_class="F", fade_in=0.5, start=0.3)
    h, r = road.sample(np.array([0.0, 0.29, 0.3]))
    assert np.all(h == 0.0) and np.all(r == 0.0)
    assert road.sample(1.0)[0] != 0.0


def test_speed_scales_time():
    slow = ISO8608Road(speed=10.0, fade_in=0.0)
    fast = ISO8608Road(speed=20.0, fade_in=0.0)
    t = np.linspace(0.0, 2.0, 101)
    np.testing.assert_allclose(fast.sample(t)[0], slow.sample(2 * t)[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(fast.sample(t)[1], 2 * slow.sample(2 * t)[1], rtol=1e-9, atol=1e-12)


def test_one_sample_equals_the_same_time_in_a_long_array_bit_for_bit():
    # the road node samples one t at a time, the simulator a whole run: they must agree exactly
    road = ISO8608Road()
    t = np.linspace(0.0, 3.0, 10001)  # more than one block of samples
    h, r = road.sample(t)
    for k in (0, 1, 4095, 4096, 5000, 10000):
        assert road.sample(float(t[k])) == (h[k], r[k])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"road_class": "Z"}, "road_class"),
        ({"speed": 0.0}, "speed"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"harmonics": 0}, "harmonics"),
        ({"min_spatial_frequency": 3.0}, "spatial_frequency"),
        ({"fade_in": -1.0}, "fade_in"),
    ],
)
def test_invalid_values_name_the_parameter(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ISO8608Road(**kwargs)
