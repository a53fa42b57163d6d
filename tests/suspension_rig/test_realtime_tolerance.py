"""The late share a realtime scenario tolerates decides a realtime run's validity (no ROS)."""

from __future__ import annotations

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
    r = RealtimeRecord("paper_case1_nominal", "ii", Path("nowhere"), recorded=True, verdict=verdict,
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
    text = realtime_markdown([good, off, late], {})
    assert "3 runs, 1 valid" in text
    shown = f"{100 * tolerance:g} %"
    assert text.count(f"/ {shown} |") == 3  # beside each run
    assert f"{realtime_report.REALTIME_SCENARIO}" in text
