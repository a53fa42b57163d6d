"""A road profile replayed from a bag: the /road samples of an earlier run, under a new plant.

The rig holds the road first-order between samples, r(t_k + s) = r_k + r'_k s (see
``plant.integrate_hold``), so the recorded samples (t_k, r_k, r'_k) define the road the earlier
plant saw exactly; this profile evaluates that same hold at any t. Before the first sample the
road is the first height with zero rate; after the last, the last hold is not extrapolated: the
height stays at its end value with zero rate (a recorded road is finite).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rig_runtime.rig_topics import ROAD
from rig_runtime.stamps import seconds
from suspension_bags.errors import BagFormatError
from suspension_bags.reader import BagReader

STAMP_TOLERANCE = 1e-9  # [s]


@dataclass(frozen=True)
class RecordedRoad:
    """Road samples t [s] (strictly increasing), height [m], height rate [m/s]."""

    times: np.ndarray
    heights: np.ndarray
    rates: np.ndarray

    def __post_init__(self) -> None:
        t, h, r = (np.asarray(a, dtype=float) for a in (self.times, self.heights, self.rates))
        if t.ndim != 1 or t.size == 0 or h.shape != t.shape or r.shape != t.shape:
            raise ValueError(
                "a recorded road needs equally long, non-empty 1-D arrays of times, heights, rates"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(h)) and np.all(np.isfinite(r))):
            raise ValueError("a recorded road has non-finite samples")
        if np.any(np.diff(t) <= 0):
            raise ValueError("recorded road sample times must be strictly increasing")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "heights", h)
        object.__setattr__(self, "rates", r)

    @property
    def end_time(self) -> float:
        return float(self.times[-1])

    def sample(self, t: Any) -> tuple[Any, Any]:
        """(height, rate) at t [s], the first-order hold of the recorded samples."""
        times = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(times)):
            raise ValueError("road sample times must be finite")
        # Stamps have 1 ns resolution: a time within STAMP_TOLERANCE of a sample is that sample.
        index = np.searchsorted(self.times, times + STAMP_TOLERANCE, side="right") - 1
        index = np.clip(index, 0, self.times.size - 1)
        since = times - self.times[index]
        since = np.where(np.abs(since) <= STAMP_TOLERANCE, 0.0, since)
        hold = self._hold_lengths()[index]
        height = self.heights[index] + self.rates[index] * np.clip(since, 0.0, hold)
        rate = np.where((since < 0.0) | (since > hold), 0.0, self.rates[index])
        if np.ndim(t) == 0:
            return float(height), float(rate)
        return height, rate

    def _hold_lengths(self) -> np.ndarray:
        """How long each sample's hold lasts: to the next sample; the last one a median period."""
        gaps = np.diff(self.times)
        last = float(np.median(gaps)) if gaps.size else 0.0
        return np.append(gaps, last)

    @classmethod
    def from_bag(cls, bag: Path | str, topic: str = ROAD, time_shift: float = 0.0) -> RecordedRoad:
        """Read RoadSample messages (header.stamp, height, height_rate) from any bag;
        ``time_shift`` [s] is subtracted from the stamps (e.g. a bag that started later)."""
        times, heights, rates = [], [], []
        with BagReader(bag) as reader:
            reader.require_topics([topic])
            for _message, sample in reader.decoded([topic]):
                try:
                    times.append(seconds(sample.header.stamp) - time_shift)
                    heights.append(float(sample.height))
                    rates.append(float(sample.height_rate))
                except AttributeError:
                    raise BagFormatError(
                        f"{topic} in {bag} is not a RoadSample (header, height, height_rate)"
                    ) from None
        if not times:
            raise BagFormatError(f"bag {bag} has no messages on {topic}")
        order = np.argsort(times, kind="stable")
        t = np.asarray(times)[order]
        keep = np.concatenate(([True], np.diff(t) > 0))  # a duplicated sample (re-recorded) once
        return cls(t[keep], np.asarray(heights)[order][keep], np.asarray(rates)[order][keep])
