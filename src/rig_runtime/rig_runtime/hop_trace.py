"""Hop stamps of the loop's critical path, and which hop took the time of the late steps.

One record per state j, six stamps on CLOCK_MONOTONIC [ns] (one clock for every process of the
machine: Python's ``perf_counter`` and ``monotonic`` both read it on Linux):

=================  ===================================================================
``scheduled``      when the plant's schedule wanted state j out (lockstep: = ``state_sent``)
``state_sent``     the plant is about to publish state j
``state_taken``    the controller's callback for state j starts
``law_done``       its law (and delay compensation) returned u_j
``command_sent``   it is about to publish the command (``ValveCommand.*_ns`` carry these three)
``command_taken``  the plant's callback for that command starts
=================  ===================================================================

The hops are the differences of consecutive stamps, in ``HOPS`` order: ``wake`` (the plant woke
and filled the state), ``state`` (publish, DDS, the controller woke), ``law``, ``reply`` (filling
the command), ``command`` (publish, DDS, the plant woke). A record is *closed* when the plant
decides whether the command answering state j is late (with the deadline it used); a late record
stays open a while longer for the late command's stamps. 0 stands for a stamp that never came (a
command that never arrived, a controller that does not stamp).

``HopTrace`` keeps every late record and a sample of the on-time ones (every ``sample_every``-th),
each in ``capacity`` records at most: when full it drops every other record and keeps every
second one from then on, so a long run is sampled over its whole length in bounded memory, at a
few dictionary operations per step. ``breakdown`` computes, from such records, the hop
percentiles of on-time against late steps and, for each late step, the hop that took the time:
the one furthest above its on-time median (``unanswered`` when no command came at all).
Pure: no rclpy; the plant node and the benchmarks' bare loop record with it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Sequence

STAMPS = ("scheduled", "state_sent", "state_taken", "law_done", "command_sent", "command_taken")
HOPS = ("wake", "state", "law", "reply", "command")
HOP_MEANING = {
    "wake": "plant woke late or filled the state slowly (schedule -> state published)",
    "state": "state publish, DDS and the controller's wake-up (state published -> controller takes it)",
    "law": "the control law and its delay compensation (controller took the state -> law done)",
    "reply": "filling the command (law done -> command published)",
    "command": "command publish, DDS and the plant's wake-up (command published -> plant takes it)",
}
QUANTILES = (50.0, 90.0, 99.0, 100.0)
DEFAULT_SAMPLE_EVERY = 10
DEFAULT_CAPACITY = 4096


@dataclass(frozen=True)
class HopRecord:
    """The stamps [ns, CLOCK_MONOTONIC; 0 = never] of state ``step`` and the plant's decision."""

    step: int
    scheduled: int
    state_sent: int
    state_taken: int
    law_done: int
    command_sent: int
    command_taken: int
    deadline: int  # when the plant decided (0: lockstep, no deadline)
    late: bool

    def stamps(self) -> tuple[int, ...]:
        return (self.scheduled, self.state_sent, self.state_taken, self.law_done, self.command_sent,
                self.command_taken)

    def hops_ns(self) -> tuple[int | None, ...]:
        """Each hop's length [ns], None where either end is missing."""
        s = self.stamps()
        return tuple(s[i + 1] - s[i] if s[i] and s[i + 1] else None for i in range(len(HOPS)))

    def as_list(self) -> list[int]:
        return [self.step, *self.stamps(), self.deadline, int(self.late)]

    @classmethod
    def from_list(cls, values: Sequence[int]) -> "HopRecord":
        if len(values) != 9:
            raise ValueError(f"a hop record has 9 values (step, 6 stamps, deadline, late), got {len(values)}")
        v = [int(x) for x in values]
        return _record(v[0], v[1:7], v[7], bool(v[8]))


def _record(step: int, stamps: Sequence[int], deadline: int, late: bool) -> HopRecord:
    s = stamps
    return HopRecord(step, s[0], s[1], s[2], s[3], s[4], s[5], deadline, late)


class _Decimated:
    """Every ``stride``-th offered record, at most ``capacity``: when full, every other is dropped
    and the stride doubles (the kept ones stay evenly spread over everything offered)."""

    def __init__(self, stride: int, capacity: int) -> None:
        self.stride = stride
        self.capacity = capacity
        self.offered = 0
        self.kept: list[HopRecord] = []

    def offer(self, record: HopRecord) -> None:
        if self.offered % self.stride == 0:
            self.kept.append(record)
            if len(self.kept) > self.capacity:
                self.kept = self.kept[::2]
                self.stride *= 2
        self.offered += 1


class HopTrace:
    """The plant's side of the stamps: open a record when a state goes out, fill it when its
    command comes in, close it when the step decides whether that command was late. A late
    record stays open for ``LATE_WINDOW`` more steps, so the late command's own stamps (which say
    where its time went) still reach it."""

    LATE_WINDOW = 100  # [steps] a late command arriving later than this counts as unanswered

    def __init__(self, sample_every: int = DEFAULT_SAMPLE_EVERY, capacity: int = DEFAULT_CAPACITY) -> None:
        if sample_every < 1 or capacity < 2:
            raise ValueError(f"sample_every must be >= 1 and capacity >= 2, got {sample_every}, {capacity}")
        self._open: dict[int, list[int]] = {}
        self._pending: dict[int, tuple[list[int], int]] = {}  # late, waiting for their command
        self._late = _Decimated(1, capacity)
        self._on_time = _Decimated(sample_every, capacity)

    def sent(self, step: int, scheduled_ns: int, sent_ns: int) -> None:
        """State ``step`` goes out (a re-sent state keeps its first stamps)."""
        if step not in self._open and step not in self._pending:
            self._open[step] = [scheduled_ns, sent_ns, 0, 0, 0, 0]

    def taken(self, step: int, state_taken_ns: int, law_done_ns: int, command_sent_ns: int,
              command_taken_ns: int) -> None:
        """The command answering ``step`` came in (the first one counts; unknown steps are ignored)."""
        stamps = self._open.get(step)
        if stamps is None and step in self._pending:
            stamps = self._pending[step][0]
        if stamps is not None and not stamps[5]:
            stamps[2:6] = (state_taken_ns, law_done_ns, command_sent_ns, command_taken_ns)

    def close(self, step: int, late: bool, deadline_ns: int = 0) -> None:
        """The plant decided about the command answering ``step``: an on-time record is kept if
        sampled, a late one after its window; records of earlier steps still open are dropped."""
        stamps = self._open.pop(step, None)
        if stamps is not None:
            if late:
                self._pending[step] = (stamps, deadline_ns)
            else:
                self._on_time.offer(_record(step, stamps, deadline_ns, False))
        self._finish(step - self.LATE_WINDOW)
        if len(self._open) > 64:  # bounded: states never decided (a restart of the schedule)
            for old in [j for j in self._open if j < step]:
                del self._open[old]

    def _finish(self, before: int) -> None:
        for j in [j for j in self._pending if j < before]:
            stamps, deadline = self._pending.pop(j)
            self._late.offer(_record(j, stamps, deadline, True))

    @property
    def late_closed(self) -> int:
        return self._late.offered + len(self._pending)

    @property
    def on_time_closed(self) -> int:
        return self._on_time.offered

    def records(self) -> list[HopRecord]:
        """The kept records, in step order (the late ones still in their window included)."""
        self._finish(2**63)
        return sorted(self._late.kept + self._on_time.kept, key=lambda r: r.step)

    def summary(self) -> dict[str, Any]:
        """``breakdown`` of the kept records with what was closed in all (for a summary line)."""
        out = breakdown(self.records())
        out["closed"] = {"late": self.late_closed, "on_time": self.on_time_closed}
        out["on_time_sample_every"] = self._on_time.stride
        return out


def _quantile(sorted_values: Sequence[float], q: float) -> float:
    """Nearest-rank percentile (q in [0, 100]) of sorted values; NaN for none."""
    if not sorted_values:
        return math.nan
    index = min(len(sorted_values) - 1, max(0, math.ceil(q / 100.0 * len(sorted_values)) - 1))
    return sorted_values[index]


def _hop_table(records: Sequence[HopRecord]) -> dict[str, dict[str, float]]:
    table: dict[str, dict[str, float]] = {}
    columns: list[list[float]] = [[] for _ in HOPS]
    totals: list[float] = []
    for r in records:
        for i, h in enumerate(r.hops_ns()):
            if h is not None:
                columns[i].append(h / 1e3)
        if r.state_sent and r.command_taken:
            totals.append((r.command_taken - r.state_sent) / 1e3)
    for name, values in (*zip(HOPS, columns), ("round_trip", totals)):
        values.sort()
        row: dict[str, float] = {"n": float(len(values))}
        for q in QUANTILES:
            row["max_us" if q == 100.0 else f"p{q:g}_us"] = _quantile(values, q)
        table[name] = row
    return table


UNANSWERED = "unanswered"  # late, and no command for the state came within the window
UNSTAMPED = "controller"  # late, answered by a controller that does not stamp its commands


def late_cause(record: HopRecord, reference_us: dict[str, float]) -> str:
    """The hop that took a late step's time: the hop furthest above ``reference_us`` (the on-time
    medians; 0 where unknown); ``UNANSWERED`` without a command, ``UNSTAMPED`` when the
    controller's hops are unknown and the plant's own are not above their medians."""
    if not record.command_taken:
        return UNANSWERED
    hops = record.hops_ns()
    excess = [(h / 1e3 - reference_us.get(name, 0.0)) if h is not None else -math.inf
              for name, h in zip(HOPS, hops)]
    best = max(range(len(HOPS)), key=lambda i: excess[i])
    if not record.state_taken and excess[best] <= 0:
        return UNSTAMPED
    return HOPS[best]


def breakdown(records: Iterable[HopRecord]) -> dict[str, Any]:
    """Hop percentiles [us] of on-time and late records, and the cause of each late one."""
    recs = list(records)
    on_time = [r for r in recs if not r.late]
    late = [r for r in recs if r.late]
    on_table = _hop_table(on_time)
    reference = {h: on_table[h]["p50_us"] for h in HOPS if math.isfinite(on_table[h]["p50_us"])}
    causes = {h: 0 for h in (*HOPS, UNANSWERED, UNSTAMPED)}
    for r in late:
        causes[late_cause(r, reference)] += 1
    return {
        "hops": list(HOPS), "meaning": dict(HOP_MEANING),
        "on_time": {"records": len(on_time), "hops": on_table},
        "late": {"records": len(late), "hops": _hop_table(late)},
        # late records by the hop that took the most over its on-time median (or unanswered)
        "late_cause": causes,
    }


def breakdown_lines(b: dict[str, Any], indent: str = "    ") -> list[str]:
    """The breakdown as text: one row per hop, on-time against late, then the causes."""
    def cell(row: dict[str, float]) -> str:
        if not row["n"]:
            return f"{'-':>23s}"
        return f"{row['p50_us']:7.0f} {row['p99_us']:7.0f} {row['max_us']:7.0f}"

    on, late = b["on_time"], b["late"]
    lines = [f"{indent}{'hop [us]':12s} on time p50/p99/max ({on['records']:>5d})   "
             f"late p50/p99/max ({late['records']:>4d})   late steps it took"]
    for hop in (*b["hops"], "round_trip"):
        cause = f"{b['late_cause'][hop]:5d}" if hop in b["late_cause"] else ""
        lines.append(f"{indent}{hop:12s} {cell(on['hops'][hop])}      {cell(late['hops'][hop])}   {cause}")
    others = {k: v for k, v in b["late_cause"].items() if k not in b["hops"] and v}
    if others:
        lines.append(f"{indent}late steps without their hops: "
                     + ", ".join(f"{k} {v}" for k, v in others.items()))
    return lines


def records_from_json(rows: Iterable[Sequence[int]]) -> list[HopRecord]:
    return [HopRecord.from_list(row) for row in rows]


def records_to_json(records: Iterable[HopRecord]) -> list[list[int]]:
    return [r.as_list() for r in records]


def as_dict(record: HopRecord) -> dict[str, Any]:
    return asdict(record)
