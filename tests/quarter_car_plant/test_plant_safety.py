"""The plant's physical limits without ROS: command clip, validity monitor, verdict."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from quarter_car_plant.sampled_plant import SampledPlant, clip_command
from quarter_car_plant.servovalve import COMMAND_LIMIT
from quarter_car_plant.validity import POSITION_LIMIT, PRESSURE_LIMIT_FACTOR, ValidityMonitor
from quarter_car_plant.verdict import RunCounters, VerdictCriteria, judge

P = PlantParameters()


def test_an_absurd_command_is_clipped_before_integration_and_counted() -> None:
    clipped = SampledPlant(QuarterCarPlant(P, substeps=2), 1000.0)
    limited = SampledPlant(QuarterCarPlant(P, substeps=2), 1000.0)
    for u in (4.3e30, -4.3e30, 0.2):
        clipped.advance(u, 0.0, 0.0)
    for u in (COMMAND_LIMIT, -COMMAND_LIMIT, 0.2):
        limited.advance(u, 0.0, 0.0)
    assert np.array_equal(clipped.plant.state, limited.plant.state)
    assert clipped.clipped_steps == 2 and limited.clipped_steps == 0
    assert np.all(np.isfinite(clipped.plant.state))


def test_a_command_within_the_limit_is_untouched_bit_for_bit() -> None:
    for u in (0.4412345678901234, -0.0, 1e-300, -COMMAND_LIMIT):
        value, was = clip_command(u, COMMAND_LIMIT)
        assert value == u and not was and type(value) is float


def test_clip_works_on_batch_arrays_per_member() -> None:
    value, was = clip_command(np.array([0.5, 3.0, -7.0]), 1.0)
    assert value.tolist() == [0.5, 1.0, -1.0] and was.tolist() == [False, True, True]


@pytest.mark.parametrize("limit", [0.0, -1.0, math.nan, math.inf])
def test_command_limit_must_be_a_finite_positive_voltage(limit: float) -> None:
    with pytest.raises(ValueError, match="command_limit"):
        SampledPlant(QuarterCarPlant(P), 1000.0, command_limit=limit)


def test_validity_flags_travel_beyond_the_limit_but_goes_on() -> None:
    monitor = ValidityMonitor(P)
    assert monitor.check(0, (0.0, 0.0, 0.05, 0.0, 0.0, 0.0)) == ""
    assert not monitor.limit_exceeded
    assert monitor.check(1, (0.09, 0.0, 0.0, 0.0, 0.0, 0.0)) == ""
    assert monitor.limit_exceeded and not monitor.diverged
    assert "step 1" in monitor.limit_reason and monitor.max_abs_travel == 0.09


@pytest.mark.parametrize(
    "state, word",
    [
        ((math.nan, 0, 0, 0, 0, 0), "non-finite"),
        ((0, math.inf, 0, 0, 0, 0), "non-finite"),
        ((2.7e54, 0, 2.7e54, 0, 0, 0), "position"),
        ((0, 0, POSITION_LIMIT * 1.01, 0, 0, 0), "position"),
        ((0, 0, 0, 0, -4.4e63, 0), "pressure"),
        ((0, 0, 0, 0, PRESSURE_LIMIT_FACTOR * 1.01 * P.p_s, 0), "pressure"),
        ((0, 0, 0, 0, 0, 0.02), "spool"),
    ],
)
def test_validity_calls_a_non_physical_state_divergence(state: tuple[float, ...], word: str) -> None:
    monitor = ValidityMonitor(P)
    reason = monitor.check(7, state)
    assert monitor.diverged and word in reason and "step 7" in reason


def test_the_paper_passive_pressure_is_physical() -> None:
    # the passive run reaches 5.7 P_s on the paper's bump: a stiff hydraulic spring, not a failure
    monitor = ValidityMonitor(P)
    assert monitor.check(0, (0.1, 0.0, 0.1, 0.0, 6.0 * P.p_s, 0.0)) == ""


def counters(**kw: object) -> RunCounters:
    base: dict[str, object] = {"steps": 1000, "expected_steps": 1000}
    base.update(kw)
    return RunCounters(**base)  # type: ignore[arg-type]


def test_a_clean_run_is_valid() -> None:
    verdict = judge(counters(clipped_commands=3, road_missing_steps=2), VerdictCriteria())
    assert verdict.valid and verdict.status == "done" and verdict.reasons == ()


@pytest.mark.parametrize(
    "kw, word, status",
    [
        ({"road_lost": True}, "road", "done"),
        ({"tripped": True}, "cut off", "done"),
        ({"limit_exceeded": True}, "travel", "done"),
        ({"late_commands": 968, "fallback_steps": 968}, "late", "done"),
        ({"fallback_steps": 4}, "fallback", "done"),
        ({"diverged": True}, "diverged", "diverged"),
        ({"steps": 400}, "400 of 1000", "interrupted"),
        ({"foreign_traffic": True}, "foreign", "foreign_traffic"),
        ({"unacknowledged": ("/plant/state", "/clock")}, "/plant/state, /clock", "done"),
    ],
)
def test_every_failed_criterion_makes_the_run_invalid(kw: dict[str, object], word: str, status: str) -> None:
    verdict = judge(counters(**kw), VerdictCriteria())
    assert not verdict.valid and verdict.status == status
    assert any(word in r for r in verdict.reasons), verdict.reasons


def test_criteria_allow_what_a_scenario_declares() -> None:
    lenient = VerdictCriteria(max_late_share=0.01, max_fallback_steps=1, allow_limit_exceeded=True)
    ok = counters(late_commands=10, fallback_steps=11, limit_exceeded=True)
    assert judge(ok, lenient).valid
    assert not judge(counters(late_commands=11, fallback_steps=11), lenient).valid
    assert not judge(counters(fallback_steps=2), lenient).valid
    # no criterion excuses a controller the deadline trip cut off
    assert not judge(counters(late_commands=10, fallback_steps=10, tripped=True), lenient).valid


@pytest.mark.parametrize(
    "kw", [{"max_late_share": 1.5}, {"max_late_share": -0.1}, {"max_fallback_steps": -1}]
)
def test_criteria_are_validated(kw: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        VerdictCriteria(**kw)  # type: ignore[arg-type]
