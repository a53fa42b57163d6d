"""controller_rules: each contract rule on synthetic observations, a good controller and one break each."""

from __future__ import annotations

import dataclasses
import math

import pytest

from suspension_rig.controller_rules import (
    RULES,
    CommandSeen,
    Phase,
    StateSeen,
    check_all,
    fidelity,
    latency,
)

RUN = "run-0123456789ab"
RATE = 500.0
SKIP = 4


def _stamp(k: int, rate: float = RATE) -> int:
    return round(k * 1e9 / rate)


def lockstep(answer=None, steps: int = 12) -> Phase:
    """One state at a time, each answered 0.1 ms after it went out (``answer(k, command)`` edits)."""
    states, commands = [], []
    t = 0.0
    for k in range(steps):
        if k == SKIP:
            continue
        states.append(StateSeen(k, _stamp(k), t))
        c = CommandSeen(k, _stamp(k), RUN, 0.01, (), 0, "good", t + 1e-4)
        c = answer(k, c) if answer else c
        if c is not None:
            commands.append(c)
        t += 1e-3
    return Phase("lockstep", RUN, RATE, 0, 10, 1.0, tuple(states), tuple(commands), one_in_flight=True,
                 skipped_step=SKIP)


def realtime(delay: float = 2e-4, steps: int = 50) -> Phase:
    """Pipelined d = 1; step 0 is the plant's handshake (state 1 waits for its answer), then every
    answer comes ``delay`` after its state."""
    period = 1e-3
    states = tuple(StateSeen(k, _stamp(k, 1000.0), k * period) for k in range(steps))
    commands = tuple(CommandSeen(k, _stamp(k, 1000.0), RUN, 0.0, (), 1, "good",
                                 k * period + (delay if k else period / 2)) for k in range(steps))
    return Phase("realtime", RUN, 1000.0, 1, 10, 1.0, states, commands, deadline=period)


def failing(phases: tuple[Phase, ...], max_late_share: float = 0.02) -> dict[str, str]:
    return {r.rule: r.detail for r in check_all(phases, max_late_share) if not r.passed}


def test_a_good_controller_passes_every_rule() -> None:
    results = check_all((lockstep(), realtime()), 0.02)
    assert [r.rule for r in results] == list(RULES)
    assert all(r.passed and r.judged for r in results), [r.line() for r in results]


@pytest.mark.parametrize(("edit", "rule", "expected"), [
    (lambda k, c: dataclasses.replace(c, state_step=k + 1), "echo_state_step", "expected state_step 0"),
    (lambda k, c: dataclasses.replace(c, stamp_ns=0), "echo_state_step", "got state_step 1 and stamp 0 ns"),
    (lambda k, c: dataclasses.replace(c, run_id="run-other"), "echo_run_id", "got 'run-other'"),
    (lambda k, c: dataclasses.replace(c, run_id=""), "echo_run_id", "got ''"),
    (lambda k, c: dataclasses.replace(c, voltage=math.nan), "finite_within_limit", "a finite command"),
    (lambda k, c: dataclasses.replace(c, voltage=1.5), "finite_within_limit", "|u| <= 1 V"),
    (lambda k, c: dataclasses.replace(c, profile=(0.0,) * 3), "finite_within_limit", "a profile of 10"),
    (lambda k, c: dataclasses.replace(c, pipeline_steps=2), "declared_delay", "got 2"),
    (lambda k, c: None if k == 10 else c, "answers_every_state", "first: state 10"),
    (lambda k, c: None if k > SKIP else c, "skipped_state", "after skipped state 4"),
    (lambda k, c: None if k == 0 else c, "parameter_free_start", "its first state 0, got none"),
])
def test_each_break_fails_exactly_its_rule_with_what_was_expected(edit, rule: str, expected: str) -> None:
    failures = failing((lockstep(edit), realtime()))
    if rule == "skipped_state":  # silence after the gap is also states left unanswered
        failures.pop("answers_every_state")
    assert set(failures) == {rule}
    assert expected in failures[rule] and failures[rule].startswith("lockstep")


def test_answering_the_skipped_state_after_the_next_one_fails_skipped_state() -> None:
    def counts_instead_of_echoing(k: int, c: CommandSeen) -> CommandSeen:
        return dataclasses.replace(c, state_step=k - 1) if k == SKIP + 1 else c

    failures = failing((lockstep(counts_instead_of_echoing), realtime()))
    assert "skipped_state" in failures and "expected no answer to state 4" in failures["skipped_state"]


def test_an_off_by_one_echo_is_not_blamed_on_the_skipped_state() -> None:
    failures = failing((lockstep(lambda k, c: dataclasses.replace(c, state_step=k + 1)), realtime()))
    assert set(failures) == {"echo_state_step"}


def test_deadline_counts_states_whose_next_command_came_after_d_periods() -> None:
    assert failing((lockstep(), realtime(delay=2e-4))) == {}
    failures = failing((lockstep(), realtime(delay=3e-3)))
    assert set(failures) == {"deadline"} and "got 100.0 %" in failures["deadline"]
    lat = latency(realtime(delay=3e-3))
    assert lat.p50 == pytest.approx(3e-3) and lat.samples == 50 - 1 - 2  # no handshake, no last d + 1


def test_a_wrong_echo_in_time_is_judged_by_arrival_not_blamed_on_the_deadline() -> None:
    good = realtime()
    off_by_one = dataclasses.replace(good, commands=tuple(
        dataclasses.replace(c, state_step=c.state_step + 1) for c in good.commands))
    assert set(failing((lockstep(), off_by_one))) == {"echo_state_step"}


def test_a_run_too_short_to_judge_the_deadline_is_a_skip_not_a_pass() -> None:
    short = dataclasses.replace(realtime(), states=realtime().states[:2])
    (result,) = [r for r in check_all((lockstep(), short), 0.02) if r.rule == "deadline"]
    assert not result.judged and result.line().startswith("SKIP deadline")


def test_fidelity_is_zero_for_the_same_run_and_scales_with_the_error() -> None:
    ref = [0.0, 1.0, -1.0, 2.0]
    assert fidelity(ref, ref) == 0.0
    assert fidelity([2 * v for v in ref], ref) == pytest.approx(1.0)
    assert math.isnan(fidelity([1.0], [0.0]))
