"""Deterministic road profiles under the tyre: flat, the paper's cosine bump, step, sine.

Every profile gives the height r(t) [m] and its rate r'(t) [m/s] at any time, vectorised over
numpy arrays of t. The rig holds the road first-order between samples,
r(t_k + s) = r_k + r'_k s, so the rate must be the exact derivative, not a finite difference.

Parameters are dataclass fields with ``unit`` and ``doc`` metadata; ``registry`` builds the
parameter table (and the ROS road node its parameter declarations) from them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, overload, runtime_checkable

import numpy as np

from quarter_car_plant.numeric_types import FloatArray, FloatOrArray, Real


@runtime_checkable
class RoadProfile(Protocol):
    """A road height under the tyre as a function of time."""

    def sample(self, t: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray]:
        """(height [m], height rate [m/s]) at time(s) t [s].

        Floats for a scalar t, else arrays of t's shape.
        """
        ...


def as_times(t: Real) -> FloatArray:
    """t as a float array; non-finite times are an error (they would poison the plant)."""
    times = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(times)):
        raise ValueError("road sample times must be finite")
    return times


@overload
def shaped_like_input(t: float, height: FloatArray, rate: FloatArray) -> tuple[float, float]: ...
@overload
def shaped_like_input(t: FloatArray, height: FloatArray,
                      rate: FloatArray) -> tuple[FloatArray, FloatArray]: ...
def shaped_like_input(t: Real, height: FloatArray, rate: FloatArray) -> tuple[Real, Real]:
    """Floats for a scalar time (what a node publishes), arrays otherwise."""
    if np.ndim(t) == 0:  # a 0-d array of times gets floats too, as a float time does
        return float(height), float(rate)
    return height, rate


def require(condition: bool, message: str) -> None:
    """``ValueError(message)`` unless ``condition`` holds."""
    if not condition:
        raise ValueError(message)


def finite(name: str, value: float) -> None:
    """``ValueError`` unless ``value`` is a finite real number (not a bool)."""
    require(
        isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value),
        f"{name} must be a finite number, got {value!r}",
    )


@dataclass(frozen=True)
class FlatRoad:
    """r = 0: the response to initial conditions alone."""

    def sample(self, t: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray]:
        """(height [m], height rate [m/s]) at time(s) t [s]: floats for a float t, else arrays."""
        times = as_times(t)
        return shaped_like_input(t, np.zeros_like(times), np.zeros_like(times))


@dataclass(frozen=True)
class CosineBump:
    """One cosine bump: r = a (1 - cos(2 pi (t - start) / duration)) on [start, start + duration].

    With the defaults this is the paper's r = a (1 - cos 8 pi t), 0.5 <= t <= 0.75 s, a = 0.04 m:
    the peak height is 2a = 8 cm at the middle of the bump. r and r' are continuous.
    """

    amplitude: float = field(default=0.04, metadata={"unit": "m", "doc": "a; the bump's peak height is 2a"})
    start: float = field(default=0.5, metadata={"unit": "s", "doc": "time the tyre reaches the bump"})
    duration: float = field(default=0.25, metadata={"unit": "s", "doc": "time the tyre spends on the bump"})

    def __post_init__(self) -> None:
        finite("bump amplitude", self.amplitude)
        finite("bump start", self.start)
        finite("bump duration", self.duration)
        require(self.duration > 0.0, f"bump duration must be > 0 s, got {self.duration!r}")

    @property
    def end(self) -> float:
        """Time the tyre leaves the bump [s]."""
        return self.start + self.duration

    def sample(self, t: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray]:
        """(height [m], height rate [m/s]) at time(s) t [s]: floats for a float t, else arrays."""
        times = as_times(t)
        on_bump = (times >= self.start) & (times <= self.end)
        omega = 2.0 * math.pi / self.duration
        phase = omega * (times - self.start)
        height = np.where(on_bump, self.amplitude * (1.0 - np.cos(phase)), 0.0)
        rate = np.where(on_bump, self.amplitude * omega * np.sin(phase), 0.0)
        return shaped_like_input(t, height, rate)


@dataclass(frozen=True)
class StepRoad:
    """A step of ``height`` at ``start``, ideal or smoothed by a half-cosine rise.

    With ``rise_time`` = 0 the step is ideal (rate 0 everywhere; the sampled rig sees the jump
    between two samples). With ``rise_time`` > 0 the height rises as
    height (1 - cos(pi (t - start) / rise_time)) / 2, so r is C^1.
    """

    height: float = field(default=0.05, metadata={"unit": "m", "doc": "step height"})
    start: float = field(default=0.5, metadata={"unit": "s", "doc": "time the step begins"})
    rise_time: float = field(
        default=0.0, metadata={"unit": "s", "doc": "half-cosine rise time; 0 = ideal step"}
    )

    def __post_init__(self) -> None:
        finite("step height", self.height)
        finite("step start", self.start)
        finite("step rise_time", self.rise_time)
        require(self.rise_time >= 0.0, f"step rise_time must be >= 0 s, got {self.rise_time!r}")

    @property
    def end(self) -> float:
        """Time the road reaches its final height [s]."""
        return self.start + self.rise_time

    def sample(self, t: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray]:
        """(height [m], height rate [m/s]) at time(s) t [s]: floats for a float t, else arrays."""
        times = as_times(t)
        if self.rise_time == 0.0:
            height = np.where(times >= self.start, self.height, 0.0)
            return shaped_like_input(t, height, np.zeros_like(times))
        rising = (times >= self.start) & (times < self.start + self.rise_time)
        omega = math.pi / self.rise_time
        phase = omega * (times - self.start)
        height = np.where(
            times >= self.start + self.rise_time,
            self.height,
            np.where(rising, 0.5 * self.height * (1.0 - np.cos(phase)), 0.0),
        )
        rate = np.where(rising, 0.5 * self.height * omega * np.sin(phase), 0.0)
        return shaped_like_input(t, height, rate)


@dataclass(frozen=True)
class SineRoad:
    """r = amplitude sin(2 pi f (t - start) + phase) for t >= start, 0 before."""

    amplitude: float = field(default=0.01, metadata={"unit": "m", "doc": "sine amplitude"})
    frequency: float = field(default=1.0, metadata={"unit": "Hz", "doc": "temporal frequency"})
    phase: float = field(default=0.0, metadata={"unit": "rad", "doc": "phase at start"})
    start: float = field(default=0.0, metadata={"unit": "s", "doc": "time the sine begins"})

    def __post_init__(self) -> None:
        finite("sine amplitude", self.amplitude)
        finite("sine frequency", self.frequency)
        finite("sine phase", self.phase)
        finite("sine start", self.start)
        require(self.frequency > 0.0, f"sine frequency must be > 0 Hz, got {self.frequency!r}")

    def sample(self, t: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray]:
        """(height [m], height rate [m/s]) at time(s) t [s]: floats for a float t, else arrays."""
        times = as_times(t)
        started = times >= self.start
        omega = 2.0 * math.pi * self.frequency
        arg = omega * (times - self.start) + self.phase
        height = np.where(started, self.amplitude * np.sin(arg), 0.0)
        rate = np.where(started, self.amplitude * omega * np.cos(arg), 0.0)
        return shaped_like_input(t, height, rate)
