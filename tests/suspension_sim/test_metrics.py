"""Metrics from arrays: definitions checked on signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from road_profile.profiles import CosineBump
from simulator_support import LinearFeedback
from suspension_sim.metrics import Metrics, compute_metrics, settling_time
from suspension_sim.simulator import simulate

T = np.linspace(0.0, 2.0, 2001)  # 1 kHz


def metrics_of(accel, travel=None, spool=None, command=None, pressure=None, **kwargs) -> Metrics:
    zero = np.zeros_like(T)
    return compute_metrics(
        T,
        accel,
        zero if travel is None else travel,
        zero if spool is None else spool,
        zero if command is None else command,
        zero if pressure is None else pressure,
        **kwargs,
    )


def test_peaks_are_of_absolute_values():
    m = metrics_of(
        np.sin(2 * np.pi * T) * 3.0,
        travel=-0.09 * np.exp(-((T - 1.0) ** 2) / 0.01),
        spool=np.where(T > 1.0, -0.004, 0.001),
        command=np.cos(T) * -0.02,
        pressure=-2e6 * T,
    )
    assert m.peak_body_acceleration == pytest.approx(3.0, rel=1e-6)
    assert m.peak_suspension_travel == pytest.approx(0.09)
    assert m.peak_spool == 0.004
    assert m.peak_command == pytest.approx(0.02)
    assert m.peak_load_pressure == pytest.approx(4e6)
    assert m.travel_exceeded is True  # 9 cm > 8 cm
    assert m.diverged is False


def test_rms_of_a_sine_over_whole_periods():
    m = metrics_of(2.0 * np.sin(2 * np.pi * 3.0 * T))
    assert m.rms_body_acceleration == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-6)


def test_rms_weights_time_not_samples():
    # the same signal sampled unevenly has the same time-weighted RMS
    t = np.sort(np.concatenate([np.linspace(0, 1, 101), np.linspace(0.0, 0.2, 1001)[1:-1]]))
    a = np.where(t < 0.5, 1.0, 0.0)
    m = compute_metrics(t, a, 0 * t, 0 * t, 0 * t, 0 * t)
    assert m.rms_body_acceleration == pytest.approx(math.sqrt(0.5), rel=0.01)


def test_settling_time_of_a_decay_after_the_disturbance():
    t_ref, rate = 0.75, 5.0
    accel = np.where(T < t_ref, np.sin(20 * T), np.exp(-rate * (T - t_ref)) * np.cos(0 * T))
    m = metrics_of(accel, settle_reference=t_ref)
    # last time |a| > 2 % of its peak (1): exp(-rate s) = 0.02
    assert m.settling_time == pytest.approx(math.log(50.0) / rate, abs=1.5e-3)
    looser = metrics_of(accel, settle_reference=t_ref, settle_fraction=0.1)
    assert looser.settling_time == pytest.approx(math.log(10.0) / rate, abs=1.5e-3)


def test_settling_time_edges():
    # never outside the band after the reference: 0
    quiet_after = np.where(T < 0.5, 1.0, 0.0)
    assert settling_time(T, quiet_after, 0.5) == 0.0
    # still outside the band at the end: not settled
    assert math.isinf(settling_time(T, np.ones_like(T), 0.5))
    # a fixed floor makes the band absolute
    small = np.where(T < 1.0, 0.05, 0.0)
    assert settling_time(T, small, 0.0, fraction=0.02, floor=0.1) == 0.0


def test_spool_saturation_time():
    spool = np.where((T >= 0.2) & (T < 0.5), 0.01, 0.005)
    m = metrics_of(np.zeros_like(T), spool=spool)
    assert m.spool_saturation_time == pytest.approx(0.3, abs=1.5e-3)
    flags = (T >= 1.0) & (T < 1.25)
    flagged = metrics_of(np.zeros_like(T), spool_on_stop=flags)
    assert flagged.spool_saturation_time == pytest.approx(0.25, abs=1.5e-3)


def test_final_theta_hat_error_is_relative_to_the_true_theta():
    theta = 1.5e10
    estimate = np.linspace(1.1 * theta, 1.02 * theta, T.size)
    m = metrics_of(np.zeros_like(T), theta_hat=estimate, theta_true=theta)
    assert m.final_theta_hat_error == pytest.approx(0.02)
    assert math.isnan(metrics_of(np.zeros_like(T)).final_theta_hat_error)


def test_non_finite_samples_mark_the_run_diverged():
    accel = np.where(T < 1.0, np.sin(5 * T), np.nan)
    m = metrics_of(accel)
    assert m.diverged is True
    assert m.peak_body_acceleration == pytest.approx(np.max(np.abs(np.sin(5 * T[T < 1.0]))))
    assert math.isinf(m.settling_time)
    assert math.isfinite(m.rms_body_acceleration)


def test_batch_metrics_equal_row_by_row():
    rng = np.random.default_rng(1)
    series = [rng.normal(size=(4, T.size)) for _ in range(5)]
    theta = np.array([1.0, 2.0, 3.0, 4.0])
    th = rng.normal(size=(4, T.size)) + theta[:, None]
    batch = compute_metrics(T, *series, theta_hat=th, theta_true=theta, settle_reference=0.5)
    for i in range(4):
        row = compute_metrics(T, *(s[i] for s in series), theta_hat=th[i], theta_true=theta[i],
                              settle_reference=0.5)
        assert batch.member(i) == row


def test_result_metrics_are_the_same_function_of_its_arrays():
    # a recorded bag feeds compute_metrics the same arrays
    result = simulate(LinearFeedback(), CosineBump(start=0.05, duration=0.1), duration=0.4)
    from_arrays = compute_metrics(
        result.t, result.body_acceleration, result.suspension_travel, result.spool, result.u_applied,
        result.load_pressure, theta_hat=result.theta_hat, theta_true=result.theta_true,
        spool_on_stop=result.spool_on_stop, settle_reference=0.15,
    )
    assert result.metrics == from_arrays
    assert set(result.metrics.as_dict()) >= {"peak_body_acceleration", "settling_time", "diverged"}


def test_mismatched_series_are_named():
    with pytest.raises(ValueError, match="suspension_travel"):
        compute_metrics(T, T, T[:-1], T, T, T)
    with pytest.raises(ValueError, match="non-decreasing"):
        compute_metrics(T[::-1], T, T, T, T, T)
