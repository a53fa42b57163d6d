"""The late share a realtime scenario tolerates decides a realtime run's validity (no ROS)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import yaml

from quarter_car_plant.verdict import RunCounters, VerdictCriteria, judge
from suspension_rig import realtime_report
from suspension_rig.realtime_report import (
    RealtimeRecord,
    realtime_markdown,
    realtime_scenario,
    tolerated_late_share,
)
from suspension_rig.scenario import PLANT_NODE, available, resolve

STEPS = 3000  # a paper case at 1 kHz


def declared_tolerance() -> float:
    """Read from the scenario file itself, not through the code under test."""
    doc = yaml.safe_load(Path(available()["realtime_1khz_demo"]).read_text())
    return float(doc["plant_node"]["ros__parameters"]["verdict"]["max_late_share"])


def test_the_realtime_scenario_declares_a_tolerance_and_every_realtime_run_gets_it() -> None:
    tolerance = declared_tolerance()
    assert 0.0 < tolerance < 0.01  # a tolerance, not a switch that turns the criterion off
    assert tolerated_late_share() == tolerance
    case = resolve("paper_case1_nominal")
    assert case.effective(PLANT_NODE).get("verdict.max_late_share", 0.0) == 0.0  # lockstep: none
    run = realtime_scenario(case, "ii")
    assert run.effective(PLANT_NODE)["verdict.max_late_share"] == tolerance
    assert run.effective(PLANT_NODE)["mode"] == "realtime"
    assert realtime_scenario(case, "ii", tolerance=0.0).effective(PLANT_NODE)["verdict.max_late_share"] == 0.0


@pytest.mark.parametrize("late, valid", [("none", True), ("allowed", True), ("one more", False),
                                         ("all", False)])
def test_the_plant_judges_the_late_share_against_the_tolerance_at_most(late: str, valid: bool) -> None:
    tolerance = declared_tolerance()
    allowed = math.floor(tolerance * STEPS + 1e-9)  # "at most max_late_share" of the steps
    count = {"none": 0, "allowed": allowed, "one more": allowed + 1, "all": STEPS}[late]
    verdict = judge(RunCounters(steps=STEPS, expected_steps=STEPS, late_commands=count, fallback_steps=0),
                    VerdictCriteria(max_late_share=tolerance))
    assert verdict.valid is valid
    assert any("max_late_share" in r for r in verdict.reasons) is not valid


def record(verdict: str, rms: float, late: int, tolerance: float) -> RealtimeRecord:
    r = RealtimeRecord("paper_case1_nominal", "ii", Path("nowhere"), recorded=True, has_states=True,
                       verdict=verdict,
                       summary={"step": STEPS, "late_commands": late, "command_latency_p50": 4e-4,
                                "command_latency_p99": 7e-4},
                       tolerance=tolerance)
    r.metrics = {"rms_body_acceleration": rms, "peak_body_acceleration": 1.0, "peak_suspension_travel": 0.02}
    r.reference = {"rms_body_acceleration": 1.0, "peak_body_acceleration": 1.0}
    return r


def test_a_run_is_valid_when_its_verdict_is_valid_and_it_is_within_the_fidelity_bounds() -> None:
    tolerance = declared_tolerance()
    good = record("valid", 1.01, 2, tolerance)
    off = record("valid", 1.5, 0, tolerance)  # RMS 50 % off the reference: not within fidelity
    late = record("invalid", 1.01, 40, tolerance)
    assert good.valid and not off.valid and not late.valid
    assert good.fidelity and not off.fidelity and late.fidelity
    unrecorded = RealtimeRecord("paper_case1_nominal", "ii", Path("nowhere"), verdict="valid")
    assert not unrecorded.valid
    # a bag whose plant never started (no /plant/state) is never valid, whatever else it says
    empty = dataclasses.replace(good, has_states=False, error="peers not found")
    assert not empty.valid
    assert "no states recorded: peers not found" in realtime_markdown([empty], {})
    text = realtime_markdown([good, off, late], {})
    assert "3 runs, 1 valid" in text
    shown = f"{100 * tolerance:g} %"
    assert text.count(f"/ {shown} |") == 3  # beside each run
    assert f"{realtime_report.REALTIME_SCENARIO}" in text


# --- the tolerance stated against the machine's floor (suspension_rig.realtime_tolerance) ---------


def declared_floor_factor() -> float:
    """The scenario file's rig.late_share_floor_factor, read without the code under test."""
    doc = yaml.safe_load(Path(available()["realtime_1khz_demo"]).read_text())
    return float(doc["rig"]["late_share_floor_factor"])


def test_the_realtime_scenario_declares_its_floor_factor() -> None:
    factor = declared_floor_factor()
    assert factor >= 1.0  # below 1 would ask a run to be less late than the machine wakes it
    assert resolve("realtime_1khz_demo").rig.late_share_floor_factor == factor
    assert resolve("paper_case1_nominal").rig.late_share_floor_factor is None


@pytest.mark.parametrize("floor, expected, from_floor", [
    (None, "declared", False),  # not measured: the declared share alone, never wider
    (float("nan"), "declared", False),
    (0.0, "declared", False),  # a silent machine: the declared share
    (1e-5, "declared", False),  # 3 x 0.001 % is below the declared 0.1 %
    (0.00415, "factor", True),  # this VM's floor: 3 x 0.415 % = 1.245 %
    (0.05, "ceiling", True),  # a floor that makes every realtime run meaningless: capped
])
def test_the_tolerance_is_the_larger_of_the_declared_share_and_the_factor_times_the_floor(
        floor: float | None, expected: str, from_floor: bool) -> None:
    from suspension_rig.realtime_tolerance import CEILING, tolerance

    declared, factor = declared_tolerance(), declared_floor_factor()
    t = tolerance(declared, factor, floor)
    wanted = {"declared": declared, "factor": factor * (floor or 0.0), "ceiling": CEILING}[expected]
    assert t.late_share == pytest.approx(wanted)
    assert t.late_share >= declared  # never below what the scenario declares
    assert t.from_floor is from_floor
    assert t.capped is (expected == "ceiling")
    assert (f"{100 * declared:g} % declared" in t.describe()) is (expected != "ceiling")
    if expected == "ceiling":
        assert "floor alone puts valid realtime runs out of reach" in t.describe()


def test_without_a_factor_the_floor_changes_nothing() -> None:
    from suspension_rig.realtime_tolerance import tolerance

    assert tolerance(0.001, None, 0.5).late_share == 0.001


@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_a_declared_share_outside_zero_one_is_refused(bad: float) -> None:
    from suspension_rig.realtime_tolerance import tolerance

    with pytest.raises(ValueError, match="declared late share"):
        tolerance(bad, 3.0, 0.001)


@pytest.mark.parametrize("late, valid", [("allowed", True), ("one more", False)])
def test_the_plant_judges_a_run_against_the_floor_derived_tolerance_at_most(late: str, valid: bool) -> None:
    from suspension_rig.realtime_tolerance import tolerance

    t = tolerance(declared_tolerance(), declared_floor_factor(), 0.00415)
    allowed = math.floor(t.late_share * STEPS + 1e-9)
    count = allowed if late == "allowed" else allowed + 1
    verdict = judge(RunCounters(steps=STEPS, expected_steps=STEPS, late_commands=count, fallback_steps=0),
                    VerdictCriteria(max_late_share=t.late_share))
    assert verdict.valid is valid


@pytest.mark.parametrize("factor", [0.5, 0, True, "3", 101])
def test_a_bad_floor_factor_is_refused_with_its_name(factor: object) -> None:
    from suspension_rig.scenario import ScenarioError

    doc = yaml.safe_load(Path(available()["realtime_1khz_demo"]).read_text())
    doc["rig"]["late_share_floor_factor"] = factor
    with pytest.raises(ScenarioError, match="late_share_floor_factor"):
        resolve(doc)


def test_the_report_states_how_the_tolerance_was_derived_beside_the_runs() -> None:
    from suspension_rig.realtime_tolerance import tolerance

    t = tolerance(declared_tolerance(), declared_floor_factor(), 0.00415)
    good = record("valid", 1.01, 30, t.late_share)
    good.tolerance_source = t.describe()
    text = realtime_markdown([good], {})
    assert f"Tolerance: {t.describe()}." in text
    assert f"/ {100 * t.late_share:.3g} % |" in text
    assert "1 runs, 1 valid" in text


@pytest.mark.parametrize("floor, expected", [({"late_share_over_ms": {"0.5": 0.00415, "1": 0.002}}, "factor"),
                                             (None, "declared")])
def test_the_section_measures_the_floor_once_and_derives_its_tolerance_from_the_scenario(
        monkeypatch: pytest.MonkeyPatch, floor: dict | None, expected: str) -> None:
    from suspension_rig import realtime_tolerance

    asked: list[float] = []

    def fake_floor(seconds: float) -> dict | None:
        asked.append(seconds)
        return None if floor is None else {**floor, "line": "fake floor"}

    monkeypatch.setattr(realtime_tolerance, "measure_os_floor", fake_floor)
    said: list[str] = []
    t = realtime_report.section_tolerance(said.append, 7.0)
    assert asked == [7.0]
    wanted = declared_floor_factor() * 0.00415 if expected == "factor" else declared_tolerance()
    assert t.late_share == pytest.approx(wanted)
    assert any(t.describe() in line for line in said)  # the progress says it before the runs
    # the runs of the section get it as their plant's tolerance
    run = realtime_scenario(resolve("paper_case1_nominal"), "ii", t.late_share)
    assert run.effective(PLANT_NODE)["verdict.max_late_share"] == pytest.approx(wanted)


def test_a_bag_whose_plant_never_started_is_read_back_as_holding_no_states(tmp_path: Path) -> None:
    # what the recorder leaves when the plant gave up waiting for its peers: a readable bag, the
    # launcher's verdict in its metadata, no topic at all; the section must report it and go on
    from suspension_bags.writer import BagWriter

    bag = tmp_path / "realtime_1khz" / "paper_case1_nominal" / "ii"
    with BagWriter(bag, custom_data={"rig.verdict": "invalid", "rig.verdict_reasons": '["peers not found"]'}):
        pass
    empty = RealtimeRecord("paper_case1_nominal", "ii", bag)
    realtime_report._read_back(empty)
    assert empty.recorded and not empty.has_states and not empty.valid
    assert empty.reasons == ("peers not found",)
    # the figures leave it out (reading it would fail: no /plant/state); the table keeps it
    scenario = resolve("paper_case1_nominal")
    assert realtime_report.add_fidelity([empty], [scenario], tmp_path / "out") == {}
    assert "| no states recorded: peers not found |" in realtime_markdown([empty], {})
