"""An estimate of the road under the tyre from the wheel's one-period prediction error (no rclpy).

The controller does not measure the road (as in the paper), so the delay compensator's prediction
assumes r = r' = 0 over its horizon; on the paper's bump that costs most of the 1 kHz fidelity
(docs/results/compensation: 3 of 12 runs acceptable with r = 0, 10 of 12 with the bump handed to
it). The road reaches the model only through the tyre force k_t (r - x3) on the wheel, so the wheel
velocity the controller measures at t_k, against the one its nominal model predicted from x_(k-1)
with the command the plant applied and the road assumed, tells what the road did over that period:

    x4(t_k) - x4^(t_k) ~ (k_t / m_us) * (r_avg - r_assumed_avg) * dt

A disturbance observer in the usual sense: whatever else the model gets wrong at the wheel (the
actuator force under an alpha error, say) is read as road too, which is what the prediction needs
(the lumped disturbance, not the road itself). The estimate is the period's average, so it lags
by half a period; its slope over the last two periods extrapolates it over the prediction horizon
(the road is held first-order, as the plant holds it). It assumes exact, noise-free measurements
of x3 and x4, which the rig's state message gives; with sensor noise the slope would need a filter.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

from quarter_car_plant.parameters import PlantParameters

ROAD_ESTIMATES = ("none", "wheel")
# what the compensator assumes of the road by default, offline and in the node: "wheel", the one
# that keeps the paper runs within the fidelity bounds at 1 kHz with `profile` (docs/controllers.md)
DEFAULT_ROAD_ESTIMATE = "wheel"

# y_prev (scaled), command over the period, r0, r_rate -> scaled state one period later
OnePeriod = Callable[[Sequence[float], Any, float, float], Sequence[float]]


def check_road_estimate(value: object) -> str:
    if value not in ROAD_ESTIMATES:
        raise ValueError(f"road_estimate must be one of {', '.join(ROAD_ESTIMATES)}, got {value!r}")
    return str(value)


class WheelRoadEstimator:
    """The road over the next periods, from the wheel velocity's prediction error of the last one."""

    def __init__(self, nominal: PlantParameters, period: float, one_period: OnePeriod) -> None:
        self.period = float(period)
        self._gain = nominal.m_us / (nominal.k_t * self.period)  # [m per (m/s)] of x4 error
        self._one_period = one_period
        self._last: tuple[float, Sequence[float], Any, float, float] | None = None  # t, y, u, r0, r'
        self.height = 0.0  # r^: the road's average over the last period [m]
        self.rate = 0.0  # r^': its slope [m/s]
        self._at: float | None = None  # the time r^ belongs to: the middle of the last period [s]

    def reset(self) -> None:
        self._last = None
        self.height = self.rate = 0.0
        self._at = None

    def observe(self, t: float, y: Sequence[float]) -> None:
        """The measured (scaled) state at t: update the estimate from the period that ended at t."""
        if self._last is None:
            return
        t_prev, y_prev, command, r0, r_rate = self._last
        predicted = self._one_period(y_prev, command, r0, r_rate)
        assumed = r0 + r_rate * (0.5 * self.period)
        height = assumed + self._gain * (y[3] - predicted[3])
        if not math.isfinite(height):
            return  # keep the last estimate; the law's own checks report a diverging loop
        at = t_prev + 0.5 * self.period
        # the slope needs two estimates one period apart (the first stays flat)
        self.rate = (height - self.height) / (at - self._at) if self._at is not None else 0.0
        self.height, self._at = height, at

    def applied(self, t: float, y: Sequence[float], command: Any) -> None:
        """What the plant applies over [t, t + period] from the measured (scaled) state y."""
        r0, r_rate = self.preview(t)
        self._last = (t, tuple(y), command, r0, r_rate)

    def preview(self, t: float) -> tuple[float, float]:
        """(r, r') assumed from t on: the estimate extrapolated with its slope."""
        if self._at is None:
            return 0.0, 0.0
        return self.height + self.rate * (t - self._at), self.rate
