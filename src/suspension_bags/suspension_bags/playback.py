"""What a bag playback publishes and when: topic selection, remapping, start offset and rate.

Pure (no rclpy) so the timing rule is one testable function: a message logged at ``log_time``
goes out ``(log_time - start_time) / rate`` seconds after playback starts, where
``start_time = bag start + start_offset``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

from rig_runtime.rig_topics import CLOCK
from suspension_bags.errors import BagFormatError
from suspension_bags.reader import BagReader


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    """``["/a:=/b", ...]`` -> {"/a": "/b"}; ValueError naming a malformed entry."""
    remaps: dict[str, str] = {}
    for item in items:
        source, sep, target = item.partition(":=")
        if not sep or not source.startswith("/") or not target.startswith("/"):
            raise ValueError(f"remap {item!r} is not of the form /from:=/to")
        remaps[source] = target
    return remaps


@dataclass(frozen=True)
class PlaybackPlan:
    topic_map: Mapping[str, str]  # bag topic -> published topic
    start_time: int  # [ns] first log time played
    rate: float

    @property
    def bag_topics(self) -> list[str]:
        return list(self.topic_map)

    @classmethod
    def create(
        cls,
        reader: BagReader,
        *,
        topics: Sequence[str] = (),
        remaps: Mapping[str, str] | None = None,
        rate: float = 1.0,
        start_offset: float = 0.0,
        drop_bag_clock: bool = False,
    ) -> PlaybackPlan:
        if not rate > 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        if not (math.isfinite(start_offset) and start_offset >= 0):
            raise ValueError(f"start_offset must be a finite time >= 0 s, got {start_offset}")
        length = (reader.end_time - reader.start_time) * 1e-9
        if start_offset > length:
            raise ValueError(f"start_offset {start_offset:g} s is past the end of the bag ({length:.3f} s "
                             "long): nothing would be played")
        selected = list(topics) if topics else sorted(reader.topics)
        reader.require_topics(selected)
        remaps = dict(remaps or {})
        unknown = sorted(set(remaps) - set(reader.topics))
        if unknown:
            raise BagFormatError(f"remap of {', '.join(unknown)}: no such topic in bag {reader.bag_dir}")
        if drop_bag_clock:
            selected = [t for t in selected if t != CLOCK]
        if not selected:
            raise BagFormatError(f"bag {reader.bag_dir}: nothing to play")
        return cls(
            topic_map={t: remaps.get(t, t) for t in selected},
            start_time=reader.start_time + round(start_offset * 1e9),
            rate=float(rate),
        )

    def wall_offset(self, log_time: int) -> float:
        """Seconds after playback start at which a message logged at ``log_time`` is published."""
        return (log_time - self.start_time) * 1e-9 / self.rate

    def bag_time_at(self, wall_elapsed: float) -> int:
        """Bag time [ns] reached ``wall_elapsed`` seconds after playback start."""
        return self.start_time + round(wall_elapsed * self.rate * 1e9)
