"""Performance metrics of one run (or a batch of runs), computed from recorded arrays.

The single implementation used by the simulator, the studies, the paper comparisons and the
bag comparison: it takes plain arrays (time on the last axis, optional leading batch axes),
so a simulation result and a recorded bag feed the same function.

Definitions (docs/simulator.md "Metrics"):

- peaks are max |.| over the record; RMS body acceleration is the time-weighted (trapezoidal)
  root mean square over the record;
- settling time: with band = max(settle_fraction * peak |body acceleration|, settle_floor),
  the time from ``settle_reference`` (the end of the disturbance, e.g. the bump's end at
  0.75 s) to the last sample at or after it where |body acceleration| > band; 0 if it never
  leaves the band after the reference, inf if it is still outside the band at the last
  sample (not settled within the record);
- spool saturation time: total time with the spool on its hard stop, each sample counting
  for the interval to the next sample;
- final theta_hat error: (theta_hat(t_end) - theta) / theta, relative to the plant's true
  theta = alpha A (NaN when no estimate is given);
- a run is ``diverged`` if any sample of the inputs is non-finite; peaks and RMS then cover
  the finite samples and the settling time is inf.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from quarter_car_plant.numeric_types import BoolArray, Flag, FloatArray, Real

DEFAULT_SETTLE_FRACTION = 0.02
SPOOL_STOP_TOLERANCE = 1e-12  # [m], the same tolerance as quarter_car_plant.servovalve.on_stop

METRIC_UNITS = {
    "peak_body_acceleration": "m/s^2",
    "rms_body_acceleration": "m/s^2",
    "peak_suspension_travel": "m",
    "peak_spool": "m",
    "peak_command": "V",
    "peak_load_pressure": "Pa",
    "settling_time": "s",
    "spool_saturation_time": "s",
    "final_theta_hat_error": "1",
    "travel_exceeded": "bool",
    "diverged": "bool",
}


@dataclass(frozen=True)
class Metrics:
    """One value per run: floats for one run, arrays of the batch shape for a batch."""

    peak_body_acceleration: Real  # max |x2'| [m/s^2]
    rms_body_acceleration: Real  # RMS x2' over the record [m/s^2]
    peak_suspension_travel: Real  # max |x1 - x3| [m]
    peak_spool: Real  # max |x6| [m]
    peak_command: Real  # max |u| [V] (unit valve gain: m)
    peak_load_pressure: Real  # max |P_L| [Pa]
    settling_time: Real  # [s] after settle_reference, inf if not settled (see module doc)
    spool_saturation_time: Real  # time on the spool hard stop [s]
    final_theta_hat_error: Real  # (theta_hat_end - theta)/theta [1]
    travel_exceeded: Flag  # peak |x1 - x3| beyond the travel limit [bool]
    diverged: Flag  # any non-finite sample [bool]

    def as_dict(self) -> dict[str, Real | Flag]:
        """name -> value, with numpy scalars turned into Python floats/bools (JSON friendly)."""
        out: dict[str, Real | Flag] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if np.ndim(value) == 0:
                value = bool(value) if isinstance(value, (bool, np.bool_)) else float(value)
            out[f.name] = value
        return out

    def member(self, index: int) -> "Metrics":
        """The metrics of one batch member."""
        values: dict[str, Any] = {}  # Metrics(**values): one value per field, by name
        for f in dataclasses.fields(self):
            v = np.asarray(getattr(self, f.name))[index]
            values[f.name] = bool(v) if v.dtype == bool else float(v)
        return Metrics(**values)


def _peak_abs(x: FloatArray) -> Real:
    """max |x| over the last axis ignoring non-finite samples (NaN if none is finite)."""
    a = np.abs(x)
    finite = np.isfinite(a)
    peak = np.max(np.where(finite, a, -np.inf), axis=-1)
    return _scalar(np.where(np.any(finite, axis=-1), peak, np.nan))


def _scalar(v: FloatArray | np.float64) -> Real:
    """A Python float for one run (a 0-d array or a numpy scalar), the array for a batch."""
    if isinstance(v, np.ndarray) and v.ndim > 0:
        return v
    return float(v)


def _flag(v: BoolArray | np.bool_) -> Flag:
    """A Python bool for one run (a 0-d array or a numpy scalar), the array for a batch."""
    if isinstance(v, np.ndarray) and v.ndim > 0:
        return v
    return bool(v)


def _interval_weights(t: FloatArray) -> FloatArray:
    """dt of each sample to the next; the last sample gets the previous interval."""
    if t.shape[-1] < 2:
        return np.zeros_like(t)
    dt = np.diff(t, axis=-1)
    return np.concatenate([dt, dt[..., -1:]], axis=-1)


def _trapezoid_weights(t: FloatArray) -> FloatArray:
    if t.shape[-1] < 2:
        return np.ones_like(t)
    dt = np.diff(t, axis=-1)
    w = np.zeros_like(t)
    w[..., :-1] += 0.5 * dt
    w[..., 1:] += 0.5 * dt
    return w


def settling_time(
    t: ArrayLike,
    signal: ArrayLike,
    reference_time: float = 0.0,
    fraction: float = DEFAULT_SETTLE_FRACTION,
    floor: float = 0.0,
) -> Real:
    """Time from ``reference_time`` until |signal| stays within max(fraction * peak, floor).

    0 if |signal| never exceeds the band at or after the reference; inf if it still exceeds
    it at the last sample or the signal has a non-finite sample.
    """
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(signal, dtype=float))
    finite = np.all(np.isfinite(a), axis=-1)
    band = np.maximum(fraction * np.max(np.where(np.isfinite(a), a, 0.0), axis=-1), floor)
    outside = (a > band[..., None]) & (t >= reference_time)
    k = t.shape[-1]
    # index of the last sample outside the band (-1 when none)
    last = np.where(np.any(outside, axis=-1), k - 1 - np.argmax(outside[..., ::-1], axis=-1), -1)
    settle = np.where(last >= 0, t[np.maximum(last, 0)] - reference_time, 0.0)
    settle = np.where((last == k - 1) | ~finite, np.inf, settle)
    return _scalar(settle)


def compute_metrics(
    t: ArrayLike,
    body_acceleration: ArrayLike,
    suspension_travel: ArrayLike,
    spool: ArrayLike,
    command: ArrayLike,
    load_pressure: ArrayLike,
    *,
    theta_hat: ArrayLike | None = None,
    theta_true: ArrayLike | None = None,
    spool_on_stop: ArrayLike | None = None,
    spool_limit: float = 0.01,
    travel_limit: float = 0.08,
    settle_reference: float = 0.0,
    settle_fraction: float = DEFAULT_SETTLE_FRACTION,
    settle_floor: float = 0.0,
) -> Metrics:
    """Metrics of one run (series of shape (K,)) or a batch (shape (..., K)); t has shape (K,).

    ``spool_on_stop`` (bool series, e.g. a bag's PlantState.spool_on_stop) overrides the
    on-stop test |spool| >= spool_limit - 1e-12. ``theta_true`` is the plant's true
    theta = alpha A (a scalar or one per batch member).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t must be a non-empty 1-D array of sample times, got shape {t.shape}")
    if np.any(np.diff(t) < 0.0):
        raise ValueError("sample times t must be non-decreasing")
    series = {
        "body_acceleration": body_acceleration,
        "suspension_travel": suspension_travel,
        "spool": spool,
        "command": command,
        "load_pressure": load_pressure,
    }
    arrays = {}
    for name, values in series.items():
        a = np.asarray(values, dtype=float)
        if a.shape[-1:] != t.shape:
            raise ValueError(f"{name} must have {t.size} samples on its last axis, got shape {a.shape}")
        arrays[name] = a
    accel = arrays["body_acceleration"]
    travel = arrays["suspension_travel"]
    spool_a = arrays["spool"]

    finite_all = np.ones(accel.shape[:-1], dtype=bool)
    for a in arrays.values():
        finite_all = finite_all & np.all(np.isfinite(a), axis=-1)

    w = _trapezoid_weights(t) * np.isfinite(accel)
    total = np.sum(w, axis=-1)
    with np.errstate(over="ignore"):  # a diverging run may square to inf: that is its RMS
        mean_square = np.sum(np.where(np.isfinite(accel), accel, 0.0) ** 2 * w, axis=-1)
    rms = np.where(total > 0.0, np.sqrt(mean_square / np.where(total > 0.0, total, 1.0)), np.nan)
    if t.size == 1:
        rms = np.abs(accel[..., 0])

    if spool_on_stop is None:
        on_stop = np.abs(spool_a) >= spool_limit - SPOOL_STOP_TOLERANCE
    else:
        on_stop = np.asarray(spool_on_stop, dtype=bool)
        if on_stop.shape[-1:] != t.shape:
            raise ValueError(f"spool_on_stop must have {t.size} samples on its last axis")
    saturation = np.sum(on_stop * _interval_weights(t), axis=-1)

    if theta_hat is None or theta_true is None:
        theta_error: Real = math.nan if accel.ndim == 1 else np.full(accel.shape[:-1], np.nan)
    else:
        th = np.asarray(theta_hat, dtype=float)
        if th.shape[-1:] != t.shape:
            raise ValueError(f"theta_hat must have {t.size} samples on its last axis, got shape {th.shape}")
        theta_true = np.asarray(theta_true, dtype=float)
        theta_error = (th[..., -1] - theta_true) / theta_true
        finite_all = finite_all & np.all(np.isfinite(th), axis=-1)

    peak_travel = _peak_abs(travel)
    settle = settling_time(t, accel, settle_reference, settle_fraction, settle_floor)
    settle = np.where(finite_all, settle, np.inf)
    return Metrics(
        peak_body_acceleration=_peak_abs(accel),
        rms_body_acceleration=_scalar(rms),
        peak_suspension_travel=peak_travel,
        peak_spool=_peak_abs(spool_a),
        peak_command=_peak_abs(arrays["command"]),
        peak_load_pressure=_peak_abs(arrays["load_pressure"]),
        settling_time=_scalar(settle),
        spool_saturation_time=_scalar(np.asarray(saturation, dtype=float)),
        final_theta_hat_error=_scalar(np.asarray(theta_error, dtype=float)),
        travel_exceeded=_flag(np.asarray(peak_travel) > travel_limit),
        diverged=_flag(~finite_all),
    )
