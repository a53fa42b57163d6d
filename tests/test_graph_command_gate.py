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


def test_road_sample_of_the_step_is_used_else_the_last_one_is_extrapolated() -> None:
    road = RoadInput()
    road.offer(2, 0.01, 0.5, current_step=2)
    assert road.take(2, dt=0.001) == (0.01, 0.5, True)
    height, rate, fresh = road.take(4, dt=0.001)  # steps 3 and 4 missing
    assert not fresh and rate == 0.5
    assert height == pytest.approx(0.01 + 0.5 * 2 * 0.001, rel=1e-12)


def test_road_non_finite_sample_is_rejected_and_flat_road_before_any_sample() -> None:
    road = RoadInput()
    assert "non-finite" in road.offer(0, math.nan, 0.0, current_step=0)
    assert road.rejected == 1 and not road.has(0)
    assert road.take(0, dt=0.001) == (0.0, 0.0, False)
