"""The ROS scenario files of the paper's cases describe the same cases as the offline
``suspension_sim.cases.PAPER_CASES`` (one definition for the figures of both)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from suspension_sim.cases import PAPER_CASES

SCENARIOS = Path(__file__).resolve().parents[2] / "ros2_ws" / "scenarios"


@pytest.mark.parametrize(
    "index,case", list(enumerate(PAPER_CASES, start=1)), ids=[c.key for c in PAPER_CASES]
)
def test_scenario_file_matches_case(index, case):
    files = sorted(SCENARIOS.glob(f"paper_case{index}_*.yaml"))
    assert len(files) == 1, f"expected one scenario file for paper case {index}, found {files}"
    doc = yaml.safe_load(files[0].read_text())
    assert doc["rig"]["paper_case"] == index
    assert tuple(doc["rig"]["controllers"]) == case.controllers
    plant = doc["plant_node"]["ros__parameters"]
    assert plant["alpha_scale"] == pytest.approx(case.plant_alpha_scale)
    assert plant["mode"] == "lockstep"
    ctrl = doc["controller_node"]["ros__parameters"]
    assert ctrl["gain_set"] == "paper"
    expected_theta = case.theta_hat0_scale if case.theta_hat0_scale is not None else 1.0
    assert ctrl.get("theta_hat_scale", 1.0) == pytest.approx(expected_theta)
    road = doc["road_node"]["ros__parameters"]
    assert road["profile"] == "bump"
