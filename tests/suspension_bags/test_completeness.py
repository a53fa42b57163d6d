"""A bag is complete or says what it lacks: the publishers' counts against the bag's stamps, the
missing part named in steps (the head, gaps wider than the topic's usual spacing, the tail)."""

from __future__ import annotations

from pathlib import Path

from bag_fixtures import write_test_bag
from suspension_bags.completeness import (
    SentTopic,
    incomplete_topics,
    merge_sent,
    missing_ranges,
    recorded_stamps,
)

RATE_HZ = 1000.0
MS = 1_000_000  # [ns] one step at 1 kHz


def sent_steps(first: int, last: int, count: int | None = None) -> SentTopic:
    return SentTopic(count if count is not None else last - first + 1, first * MS, last * MS)


def test_a_lost_tail_is_named_in_steps() -> None:
    stamps = [k * MS for k in range(7533)]
    assert missing_ranges(stamps, sent_steps(0, 10000), RATE_HZ) == [(7533, 10000)]
    (reason,) = incomplete_topics({"/plant/state": sent_steps(0, 10000)}, {"/plant/state": stamps}, RATE_HZ)
    assert reason == "/plant/state: 2468 of 10001 messages missing (none recorded in steps 7533-10000)"


def test_a_lost_head_and_a_gap_are_named_too() -> None:
    kept = [k for k in range(1000) if k >= 5 and not 400 <= k <= 409]
    ranges = missing_ranges([k * MS for k in kept], sent_steps(0, 999), RATE_HZ)
    assert ranges == [(0, 4), (400, 409)]


def test_a_sampled_topic_is_judged_on_its_own_grid() -> None:
    # every 10th step (a 100 Hz copy): the usual spacing is no gap, a missing sample is
    sampled = [k * MS for k in range(0, 1001, 10) if k != 500]
    assert missing_ranges(sampled, sent_steps(0, 1000, 101), RATE_HZ) == [(500, 500)]


def test_a_complete_topic_and_a_repeat_are_no_loss() -> None:
    stamps = [k * MS for k in range(101)] + [50 * MS]  # step 50 re-sent and recorded twice
    sent = {"/plant/state": SentTopic(102, 0, 100 * MS)}
    assert incomplete_topics(sent, {"/plant/state": sorted(stamps)}, RATE_HZ) == []


def test_a_topic_absent_from_the_bag_is_missing_whole() -> None:
    (reason,) = incomplete_topics({"/rig/verdict": SentTopic(1, 10 * MS, 10 * MS)}, {}, RATE_HZ)
    assert reason == "/rig/verdict: 1 of 1 messages missing (none recorded in steps 10)"


def test_only_the_named_topics_are_judged() -> None:
    sent = {"/a": SentTopic(3, 0, 2 * MS), "/b": SentTopic(3, 0, 2 * MS)}
    assert incomplete_topics(sent, {"/a": [0, MS, 2 * MS]}, RATE_HZ, topics=["/a"]) == []
    assert incomplete_topics(sent, {"/a": [0, MS, 2 * MS]}, RATE_HZ)[0].startswith("/b: 3 of 3")


def test_unstamped_messages_are_counted_without_ranges() -> None:
    (reason,) = incomplete_topics({"/x": SentTopic(5)}, {"/x": [1, 2]}, RATE_HZ)
    assert reason == "/x: 3 of 5 messages missing"


def test_two_publishers_of_one_topic_add_up() -> None:
    merged = merge_sent([{"/t": SentTopic(2, 5, 9)}, {"/t": SentTopic(3, 1, 7)}, {"/u": SentTopic(1)}])
    assert merged == {"/t": SentTopic(5, 1, 9), "/u": SentTopic(1)}
    assert SentTopic.from_record({"count": 4, "first_ns": 0, "last_ns": None}) == SentTopic(4, 0, None)


def test_recorded_stamps_are_the_bags_log_times(tmp_path: Path) -> None:
    write_test_bag(tmp_path / "bag", n=50, chunk_size=1024)
    stamps = recorded_stamps(tmp_path / "bag")
    assert set(stamps) == {"/header", "/array", "/clock"}
    assert stamps["/header"] == [k * MS for k in range(50)]
