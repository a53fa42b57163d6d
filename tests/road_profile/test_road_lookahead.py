"""The road node's refill rule (road_profile.road_lookahead), without ROS."""

from __future__ import annotations

import pytest

from road_profile.road_lookahead import RoadLookahead, steps_between

PERIOD_NS = 10_000_000  # the sampled copy's grid (rig_runtime.reader_sampling.SAMPLED_PERIOD_NS)


def copy_steps(rate_hz: float, n: int, period_ns: int = PERIOD_NS) -> list[int]:
    """The steps whose state is the first of its grid cell, stamped as the plant stamps them."""
    out, cell = [], -1
    for k in range(n):
        c = round(k * 1_000_000_000 / rate_hz) // period_ns
        if c != cell:
            out.append(k)
            cell = c
    return out


def run(rule: RoadLookahead, heard: list[int], n: int) -> tuple[list[int], list[int]]:
    """Hear ``heard`` in turn while the plant walks 0..n; returns every step sent (in order) and,
    for each step the plant needs, how many samples were ahead of it when it needed them."""
    sent: list[int] = []
    slack: list[int] = []
    heard_set = set(heard)
    for k in range(n + 1):
        if k in heard_set:
            sent.extend(rule.heard(k))
        slack.append(rule.sent_up_to - k)
    return sent, slack


@pytest.mark.parametrize("rate_hz", [50.0, 100.0, 333.0, 1000.0, 1500.0, 3000.0, 10000.0, 20000.0, 44100.0])
def test_steps_between_copies_is_never_less_than_the_grid_gives(rate_hz: float) -> None:
    steps = copy_steps(rate_hz, 20000)
    widest = max(b - a for a, b in zip(steps, steps[1:]))
    assert widest <= steps_between(rate_hz, PERIOD_NS) <= widest + 1


def test_whole_cells_are_exact() -> None:
    assert steps_between(1000.0, PERIOD_NS) == 10
    assert steps_between(10000.0, PERIOD_NS) == 100
    assert steps_between(50.0, PERIOD_NS) == 1  # every state is a cell's first


@pytest.mark.parametrize(("rate_hz", "lookahead"), [(1000.0, 100), (10000.0, 100), (1000.0, 7), (333.0, 40),
                                                    (50.0, 100)])
def test_hearing_only_the_copies_the_plant_never_waits_and_keeps_half_a_lookahead(
        rate_hz: float, lookahead: int) -> None:
    n = 5000
    gap = steps_between(rate_hz, PERIOD_NS)
    rule = RoadLookahead(lookahead, gap, last_sample=n)
    sent, slack = run(rule, copy_steps(rate_hz, n + 1), n)
    assert sent == list(range(n + 1)), "every sample once, in order"
    # when the road wakes on a copy, the plant still has half a lookahead beyond that step, and
    # between copies it never reaches a step that was not sent (until the table ends)
    for k, ahead in enumerate(slack):
        assert ahead >= min((lookahead + 1) // 2 - 1, n - k), (k, ahead)


def test_every_state_heard_is_the_old_rule_blocks_of_half_a_lookahead() -> None:
    rule = RoadLookahead(100, 1, last_sample=1000)
    blocks = [(k, list(rule.heard(k))) for k in range(300)]
    refills = [(k, b[0], b[-1]) for k, b in blocks if b]
    # the first state sends up to k + 100, then a refill whenever fewer than 50 are ahead
    assert refills[0] == (0, 0, 100)
    assert refills[1] == (51, 101, 151)
    assert all(last - k == 100 for k, _first, last in refills)


def test_lookahead_zero_sends_exactly_each_state() -> None:
    rule = RoadLookahead(0, 1, last_sample=10)
    assert [list(rule.heard(k)) for k in range(4)] == [[0], [1], [2], [3]]


def test_refills_stop_at_the_table_end_unless_a_state_asks_beyond_it() -> None:
    rule = RoadLookahead(100, 10, last_sample=30)
    assert list(rule.heard(0)) == list(range(31))
    assert list(rule.heard(10)) == []
    assert list(rule.heard(31)) == [31]  # past the table: that state's own sample only


def test_a_lower_step_is_a_plant_that_started_again() -> None:
    rule = RoadLookahead(20, 10, last_sample=1000)
    assert list(rule.heard(0)) == list(range(30))
    assert list(rule.heard(500)) == list(range(500, 530))
    assert list(rule.heard(0)) == list(range(30)), "sent again from the new start"


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="gap >= 1"):
        RoadLookahead(10, 0)
    with pytest.raises(ValueError, match="lookahead must be >= 0"):
        RoadLookahead(-1, 1)
