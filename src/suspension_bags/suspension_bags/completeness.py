"""Is a bag complete? The publishers' counts per topic against what the bag holds.

Every rig node says at its exit what it sent per topic (``rig_runtime.ros_runtime``: a count and
the sim-time stamps of its first and last message). A recorded topic that holds fewer messages
than its publishers sent is incomplete; the missing part is named in steps (stamp x rate) from
the gaps in the bag's own stamps: before its first message, between two messages further apart
than the topic's usual spacing, after its last one.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from mcap.exceptions import McapError
from mcap.reader import make_reader

from suspension_bags.errors import BagFormatError
from suspension_bags.reader import find_mcap_file

MAX_RANGES = 4  # step ranges named per topic (the rest: "and N more")
GAP_FACTOR = 1.5  # a gap: consecutive stamps further apart than this many usual spacings


@dataclass(frozen=True)
class SentTopic:
    """What the publishers of one topic sent: how many messages, and the stamps of the first and
    last (ns, sim time; None for a message without a stamp)."""

    count: int
    first_ns: int | None = None
    last_ns: int | None = None

    def merged(self, other: SentTopic) -> SentTopic:
        """Two publishers of one topic (a re-started node): counts add, stamps span both."""
        firsts = [t for t in (self.first_ns, other.first_ns) if t is not None]
        lasts = [t for t in (self.last_ns, other.last_ns) if t is not None]
        return SentTopic(self.count + other.count, min(firsts) if firsts else None,
                         max(lasts) if lasts else None)

    @classmethod
    def from_record(cls, record: Mapping[str, object]) -> SentTopic:
        def stamp(key: str) -> int | None:
            value = record.get(key)
            return int(value) if isinstance(value, (int, float)) else None

        count = record.get("count", 0)
        return cls(int(count) if isinstance(count, (int, float)) else 0, stamp("first_ns"), stamp("last_ns"))


def merge_sent(records: Iterable[Mapping[str, SentTopic]]) -> dict[str, SentTopic]:
    """topic -> what every publisher of it sent, over several nodes."""
    out: dict[str, SentTopic] = {}
    for record in records:
        for topic, sent in record.items():
            out[topic] = out[topic].merged(sent) if topic in out else sent
    return out


def recorded_stamps(bag: Path | str) -> dict[str, list[int]]:
    """topic -> the log times (ns) of its messages in the bag, sorted. In a sim-time recording the
    log time of a stamped message is its stamp. BagFormatError for a bag that cannot be read."""
    _bag_dir, mcap_path = find_mcap_file(bag)
    stamps: dict[str, list[int]] = {}
    try:
        with mcap_path.open("rb") as stream:
            reader = make_reader(stream)
            for _schema, channel, message in reader.iter_messages():
                stamps.setdefault(channel.topic, []).append(message.log_time)
    except (OSError, McapError, ValueError, EOFError) as exc:
        raise BagFormatError(f"cannot read {mcap_path} to check it is complete ({exc})") from None
    for values in stamps.values():
        values.sort()
    return stamps


def _step(ns: int, rate_hz: float) -> int:
    return round(ns * rate_hz / 1e9)


def missing_ranges(stamps: Sequence[int], sent: SentTopic, rate_hz: float) -> list[tuple[int, int]]:
    """The step ranges (first, last, inclusive) a topic's bag stamps lack against what was sent:
    the head before the first recorded stamp, gaps wider than ``GAP_FACTOR`` usual spacings, the
    tail after the last one. Empty when the stamps do not say (no stamps sent)."""
    if sent.first_ns is None or sent.last_ns is None:
        return []
    first, last = _step(sent.first_ns, rate_hz), _step(sent.last_ns, rate_hz)
    steps = sorted({_step(t, rate_hz) for t in stamps if sent.first_ns <= t <= sent.last_ns})
    if not steps:
        return [(first, last)]
    spacings = [b - a for a, b in zip(steps, steps[1:])]
    usual = round(statistics.median(spacings)) if spacings else 1
    out: list[tuple[int, int]] = []
    if steps[0] > first:
        out.append((first, steps[0] - usual))
    out.extend((a + usual, b - usual) for a, b in zip(steps, steps[1:]) if b - a > GAP_FACTOR * usual)
    if steps[-1] < last:
        out.append((steps[-1] + usual, last))
    return [(a, b) for a, b in out if b >= a]


def _ranges_text(ranges: Sequence[tuple[int, int]]) -> str:
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in ranges[:MAX_RANGES]]
    more = f" and {len(ranges) - MAX_RANGES} more ranges" if len(ranges) > MAX_RANGES else ""
    return ", ".join(parts) + more


def incomplete_topics(
    sent: Mapping[str, SentTopic], stamps: Mapping[str, Sequence[int]], rate_hz: float,
    topics: Iterable[str] | None = None,
) -> list[str]:
    """One reason per topic the bag holds fewer messages of than were sent, e.g.
    ``/plant/state: 2468 of 10001 messages missing (none recorded in steps 7533-10000)``; ``topics``:
    only these. The ranges are where the bag has nothing; a publisher that skips steps (a controller
    that did not answer a state) leaves gaps there that were never sent."""
    wanted = set(topics) if topics is not None else set(sent)
    reasons = []
    for topic in sorted(wanted & set(sent)):
        expected = sent[topic].count
        held = len(stamps.get(topic, ()))
        if held >= expected:
            continue
        ranges = missing_ranges(stamps.get(topic, ()), sent[topic], rate_hz)
        where = f" (none recorded in steps {_ranges_text(ranges)})" if ranges else ""
        reasons.append(f"{topic}: {expected - held} of {expected} messages missing{where}")
    return reasons
