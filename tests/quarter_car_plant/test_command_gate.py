"""The plant's handshake logic without ROS: only a finite answer to the current step is held."""

from __future__ import annotations

import math

import pytest

from quarter_car_plant.command_gate import CommandGate, RoadInput


def test_a_valid_answer_to_the_current_step_is_held() -> None:
    gate = CommandGate("zero")
    assert gate.offer(3, 0.25, current_step=3) == ""
    assert gate.answered(3)
    decision = gate.take(3)
    assert (decision.voltage, decision.fallback) == (0.25, False)
    assert gate.rejected == 0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_answer_is_replaced_by_the_fallback(bad: float) -> None:
    gate = CommandGate("zero")
    gate.offer(0, 0.4, current_step=0)
    gate.take(0)
    reason = gate.offer(1, bad, current_step=1)
    assert "non-finite" in reason
    assert gate.answered(1)  # the controller did answer: no need to wait for a timeout
    decision = gate.take(1)
    assert decision.fallback and decision.voltage == 0.0 and math.isfinite(decision.voltage)
    assert "invalid" in decision.reason
    assert gate.rejected == 1


def test_hold_fallback_repeats_the_last_valid_command() -> None:
    gate = CommandGate("hold")
    gate.offer(0, -0.3, current_step=0)
    gate.take(0)
    gate.offer(1, math.nan, current_step=1)
    assert gate.take(1).voltage == -0.3
    assert gate.take(2).voltage == -0.3  # no answer at all: the same policy


def test_stale_and_future_answers_are_rejected_and_never_held() -> None:
    gate = CommandGate("zero")
    assert "stale" in gate.offer(4, 0.9, current_step=5)
    assert "future" in gate.offer(6, 0.9, current_step=5)
    assert not gate.answered(5)
    decision = gate.take(5)
    assert decision.fallback and decision.voltage == 0.0 and "no command" in decision.reason
    assert gate.rejected == 2


def test_a_repeated_answer_after_a_resent_state_is_not_a_rejection() -> None:
    gate = CommandGate("zero")
    gate.offer(7, 0.1, current_step=7)
    assert gate.offer(7, 0.2, current_step=7) == ""  # repeat while waiting: the first one counts
    assert gate.take(7).voltage == 0.1
    assert gate.offer(7, 0.1, current_step=8) == ""  # the repeat arriving after the step
    assert gate.rejected == 0


def test_late_in_realtime_holds_the_previous_command_whatever_the_policy() -> None:
    gate = CommandGate("zero")
    gate.offer(0, 0.6, current_step=0)
    gate.take(0)
    decision = gate.take(1, late=True)
    assert decision.fallback and decision.voltage == 0.6 and "late" in decision.reason


def test_unknown_fallback_policy_is_an_error_naming_the_choices() -> None:
    with pytest.raises(ValueError, match="zero, hold"):
        CommandGate("brake")


def test_a_missing_road_sample_holds_the_last_height_with_zero_rate_never_extrapolates() -> None:
    road = RoadInput(timeout_steps=5)
    road.offer(2, 0.01, 0.5, current_step=2)
    assert road.take(2, dt=0.001) == (0.01, 0.5, True)
    # the plant ended step 2 at 0.01 + 0.5 dt; it stays there, however long the road is silent
    for k in range(3, 200):
        height, rate, fresh = road.take(k, dt=0.001)
        assert not fresh and rate == 0.0
        assert height == 0.01 + 0.5 * 0.001
    assert road.missing_steps == 197


def test_the_road_is_lost_after_timeout_steps_without_samples_and_stays_lost() -> None:
    road = RoadInput(timeout_steps=3)
    road.offer(0, 0.0, 0.0, current_step=0)
    road.take(0, dt=0.001)
    for k in (1, 2, 3):
        road.take(k, dt=0.001)
        assert not road.lost  # three missing steps are within the timeout
    road.take(4, dt=0.001)
    assert road.lost and road.lost_at == 4
    road.offer(5, 0.02, 0.0, current_step=5)  # it comes back: the run was still damaged
    assert road.take(5, dt=0.001) == (0.02, 0.0, True)
    assert road.lost


def test_a_single_missing_sample_within_the_timeout_does_not_lose_the_road() -> None:
    road = RoadInput(timeout_steps=5)
    for k in range(10):
        if k != 4:
            road.offer(k, 0.0, 0.0, current_step=k)
        road.take(k, dt=0.001)
    assert road.missing_steps == 1 and not road.lost


def test_road_non_finite_sample_is_rejected_and_flat_road_before_any_sample() -> None:
    road = RoadInput()
    assert "non-finite" in road.offer(0, math.nan, 0.0, current_step=0)
    assert road.rejected == 1 and not road.has(0)
    assert road.take(0, dt=0.001) == (0.0, 0.0, False)


def test_hold_lasts_at_most_hold_steps_then_the_safe_zero() -> None:
    gate = CommandGate("hold", hold_steps=3)
    gate.offer(0, 0.3, current_step=0)
    assert gate.take(0).voltage == 0.3
    voltages = [gate.take(k).voltage for k in range(1, 8)]  # the controller died
    assert voltages == [0.3, 0.3, 0.3, 0.0, 0.0, 0.0, 0.0]
    assert gate.fallback_steps == 7 and gate.held_steps == 3


def test_late_commands_are_held_at_most_hold_steps_too() -> None:
    gate = CommandGate("zero", hold_steps=2)
    gate.offer(0, -0.2, current_step=0)
    gate.take(0)
    decisions = [gate.take(k, late=True) for k in (1, 2, 3)]
    assert [d.voltage for d in decisions] == [-0.2, -0.2, 0.0]
    assert [d.held for d in decisions] == [True, True, False]
    assert "0 V" in decisions[2].reason


def test_a_valid_command_resets_the_hold_budget() -> None:
    gate = CommandGate("hold", hold_steps=1)
    gate.offer(0, 0.1, current_step=0)
    gate.take(0)
    assert gate.take(1).voltage == 0.1
    assert gate.take(2).voltage == 0.0
    gate.offer(3, 0.2, current_step=3)
    assert gate.take(3).voltage == 0.2
    assert gate.take(4).voltage == 0.2  # a fresh budget of one step
    assert gate.take(5).voltage == 0.0


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_hold_steps_must_be_a_whole_number_of_samples(bad: object) -> None:
    with pytest.raises(ValueError, match="hold_steps"):
        CommandGate("zero", hold_steps=bad)  # type: ignore[arg-type]
