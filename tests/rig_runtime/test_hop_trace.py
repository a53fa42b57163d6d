"""The hop trace's bookkeeping and its breakdown, on synthetic stamps (no ROS, no timing)."""

from __future__ import annotations

import math

import pytest

from rig_runtime.hop_trace import (
    HOPS,
    UNANSWERED,
    UNSTAMPED,
    HopRecord,
    HopTrace,
    breakdown,
    breakdown_lines,
    late_cause,
    records_from_json,
    records_to_json,
)

US = 1000  # ns


def record(step: int, hops_us: tuple[float, ...], late: bool = False, start: int = 10**9) -> HopRecord:
    """A record whose hops (wake, state, law, reply, command) take ``hops_us``."""
    stamps = [start + step * 1000 * US]
    for h in hops_us:
        stamps.append(stamps[-1] + round(h * US))
    return HopRecord(step, *stamps, deadline=stamps[0] + 1000 * US, late=late)


def test_hops_are_the_differences_of_consecutive_stamps() -> None:
    r = record(3, (5, 200, 80, 7, 150))
    assert r.hops_ns() == (5 * US, 200 * US, 80 * US, 7 * US, 150 * US)
    missing = HopRecord(3, 1, 2, 0, 0, 0, 0, deadline=0, late=True)
    assert missing.hops_ns() == (1, None, None, None, None)


def test_json_round_trip_and_bad_length() -> None:
    rows = [record(1, (1, 2, 3, 4, 5)), record(2, (5, 4, 3, 2, 1), late=True)]
    assert records_from_json(records_to_json(rows)) == rows
    with pytest.raises(ValueError, match="9 values"):
        HopRecord.from_list([1, 2, 3])


def test_trace_keeps_late_records_with_their_late_command_and_samples_on_time_ones() -> None:
    trace = HopTrace(sample_every=4, capacity=1000)
    for j in range(400):
        trace.sent(j, 10 * j, 10 * j + 1)
        trace.sent(j, 99, 99)  # a re-sent state keeps its first stamps
        late = j % 50 == 7
        if not late:
            trace.taken(j, 10 * j + 2, 10 * j + 3, 10 * j + 4, 10 * j + 5)
        trace.close(j, late, 10 * j + 9)
        if late:  # its command arrives after the decision: still recorded
            trace.taken(j, 10 * j + 20, 10 * j + 30, 10 * j + 40, 10 * j + 50)
        trace.taken(j, 1, 1, 1, 1)  # a second command for the same state does not overwrite
    records = trace.records()
    late = [r for r in records if r.late]
    assert [r.step for r in late] == [j for j in range(400) if j % 50 == 7]
    assert all(r.command_taken == 10 * r.step + 50 and r.scheduled == 10 * r.step for r in late)
    on_time = [r for r in records if not r.late]
    assert len(on_time) == 392 // 4
    assert all(r.command_taken == 10 * r.step + 5 for r in on_time)
    assert trace.late_closed == 8 and trace.on_time_closed == 392
    assert [r.step for r in records] == sorted(r.step for r in records)


def test_trace_memory_is_bounded_and_spread_over_the_run() -> None:
    trace = HopTrace(sample_every=1, capacity=10)
    for j in range(1000):
        trace.sent(j, j, j)
        trace.close(j, False)
    kept = [r.step for r in trace.records()]
    assert 5 <= len(kept) <= 10
    assert kept[0] == 0 and kept[-1] > 500  # the end of the run is sampled too
    gaps = {b - a for a, b in zip(kept, kept[1:])}
    assert len(gaps) == 1  # evenly


def test_undecided_states_are_dropped() -> None:
    trace = HopTrace(sample_every=1)
    for j in range(200):
        trace.sent(j, j, j)
    trace.close(199, False)
    assert [r.step for r in trace.records()] == [199]


def test_late_command_beyond_the_window_counts_as_unanswered() -> None:
    trace = HopTrace(sample_every=1)
    trace.sent(0, 1, 2)
    trace.close(0, True, 3)
    for j in range(1, HopTrace.LATE_WINDOW + 2):
        trace.sent(j, 10 + j, 11 + j)
        trace.taken(j, 12 + j, 13 + j, 14 + j, 15 + j)
        trace.close(j, False)
    trace.taken(0, 5, 6, 7, 8)  # too late: the record is finished
    (late,) = [r for r in trace.records() if r.late]
    assert late.command_taken == 0
    assert late_cause(late, {}) == UNANSWERED


def test_breakdown_names_the_hop_that_took_the_time() -> None:
    # on time: every hop at its usual length; late: one hop each far above its median
    usual = (10.0, 200.0, 80.0, 5.0, 150.0)
    records = [record(j, tuple(h * (1 + 0.01 * (j % 5)) for h in usual)) for j in range(100)]
    culprits = ["state", "state", "command", "wake", "law", "state"]
    for i, hop in enumerate(culprits):
        hops = list(usual)
        hops[HOPS.index(hop)] += 900.0 + 10 * i
        records.append(record(100 + i, tuple(hops), late=True))
    records.append(HopRecord(200, 1, 2, 0, 0, 0, 0, deadline=5, late=True))  # never answered
    b = breakdown(records)
    assert b["on_time"]["records"] == 100 and b["late"]["records"] == 7
    assert b["late_cause"] == {"wake": 1, "state": 3, "law": 1, "reply": 0, "command": 1,
                               UNANSWERED: 1, UNSTAMPED: 0}
    on = b["on_time"]["hops"]
    for hop, h in zip(HOPS, usual):  # nearest-rank median of h * (1, 1.01, ..., 1.04)
        assert on[hop]["p50_us"] == pytest.approx(h * 1.02, rel=1e-6)
        assert on[hop]["max_us"] == pytest.approx(h * 1.04, rel=1e-6)
        assert on[hop]["n"] == 100
    late_state = b["late"]["hops"]["state"]
    assert late_state["n"] == 6 and late_state["max_us"] == pytest.approx(200 + 950, rel=1e-6)
    assert b["late"]["hops"]["round_trip"]["n"] == 6  # the unanswered one has no round trip
    text = "\n".join(breakdown_lines(b))
    assert "unanswered 1" in text and "round_trip" in text


def test_a_slow_hop_is_judged_against_its_own_median_not_its_length() -> None:
    # the state hop is always long; a late record with a slightly longer state hop but a law
    # 500 us above its median was made by the law
    on = [record(j, (10, 400, 50, 5, 100)) for j in range(20)]
    late = record(99, (10, 450, 550, 5, 100), late=True)
    assert late_cause(late, {h: breakdown(on)["on_time"]["hops"][h]["p50_us"] for h in HOPS}) == "law"


def test_unstamped_controller() -> None:
    late = HopRecord(5, 100, 110, 0, 0, 0, 2000, deadline=1500, late=True)
    assert late_cause(late, {"wake": 10.0}) == UNSTAMPED
    woke_late = HopRecord(5, 100, 900_100, 0, 0, 0, 2_000_000, deadline=1_000_000, late=True)
    assert late_cause(woke_late, {"wake": 10.0}) == "wake"


def test_empty_breakdown() -> None:
    b = breakdown([])
    assert b["late"]["records"] == 0 and math.isnan(b["on_time"]["hops"]["law"]["p50_us"])
    assert breakdown_lines(b)
