"""Pipelined timing on the real graph: lockstep with d periods of declared delay equals the offline
simulator with delay_steps = d, bit for bit; the timing and d are what the plant reports.

Real processes over DDS (launcher: road, plant, controller, recorder); the states are read back
from the bag with mcap-ros2-support.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from quarter_car_plant.parameters import PlantParameters
from road_profile.registry import make_profile
from suspension_controllers.registry import make_controller
from suspension_rig.launcher import run_scenario
from suspension_sim.simulator import simulate

RATE_HZ = 1000.0
STEPS = 300
BUMP = {"amplitude": 0.04, "start": 0.05, "duration": 0.25}
FIELDS = ("body_position", "body_velocity", "wheel_position", "wheel_velocity", "load_pressure",
          "spool_position")


def recorded_states(bag: Path) -> np.ndarray:
    (mcap_file,) = bag.glob("*.mcap")
    by_step: dict[int, list[float]] = {}
    with open(mcap_file, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _schema, _channel, _message, state in reader.iter_decoded_messages(topics=["/plant/state"]):
            by_step[int(state.step)] = [getattr(state, f) for f in FIELDS]
    assert sorted(by_step) == list(range(STEPS + 1))
    return np.array([by_step[k] for k in range(STEPS + 1)])


@pytest.mark.parametrize("d", [1, 2])
def test_pipelined_lockstep_equals_the_offline_simulator_with_the_same_delay(
    d: int, ros_domain_id: int, tmp_path: Path
) -> None:
    overrides = {
        "rate_hz": RATE_HZ, "duration": STEPS / RATE_HZ,
        "plant_node.timing": "pipelined", "plant_node.pipeline_steps": d, "plant_node.substeps": 10,
        "plant_node.verdict.allow_limit_exceeded": True,
        "controller_node.controller": "ii", "controller_node.gain_set": "rig_1khz",
        **{f"road_node.bump.{k}": v for k, v in BUMP.items()},
    }
    result = run_scenario("paper_case1_nominal", domain_id=ros_domain_id, record_dir=tmp_path / "bag",
                          overrides=overrides, log_dir=tmp_path / "logs")
    assert result.verdict["valid"], result.verdict
    assert "pipelined" in (tmp_path / "logs" / "plant_node.log").read_text()
    states = recorded_states(tmp_path / "bag")
    reference = simulate(make_controller("ii", PlantParameters(), "rig_1khz"), make_profile("bump", **BUMP),
                         rate_hz=RATE_HZ, duration=STEPS / RATE_HZ, substeps=10, delay_steps=d)
    assert np.max(np.abs(states[:, 0])) > 1e-3  # the body moved: equality means something
    assert np.array_equal(states, reference.states), np.max(np.abs(states - reference.states))
    # and it is not the undelayed run
    undelayed = simulate(make_controller("ii", PlantParameters(), "rig_1khz"), make_profile("bump", **BUMP),
                         rate_hz=RATE_HZ, duration=STEPS / RATE_HZ, substeps=10)
    assert not np.array_equal(states, undelayed.states)


@pytest.mark.parametrize("compensation", ["predictor", "profile"])
def test_a_compensated_law_on_the_graph_equals_the_offline_one(
    compensation: str, ros_domain_id: int, tmp_path: Path
) -> None:
    # the paper's gains at 1 kHz with one period of delay: what compensation is for
    overrides = {
        "rate_hz": RATE_HZ, "duration": STEPS / RATE_HZ,
        "plant_node.timing": "pipelined", "plant_node.pipeline_steps": 1, "plant_node.substeps": 10,
        "plant_node.verdict.allow_limit_exceeded": True,
        "controller_node.controller": "ii", "controller_node.gain_set": "paper",
        "controller_node.compensation": compensation,
        **{f"road_node.bump.{k}": v for k, v in BUMP.items()},
    }
    result = run_scenario("paper_case1_nominal", domain_id=ros_domain_id, record_dir=tmp_path / "bag",
                          overrides=overrides, log_dir=tmp_path / "logs")
    assert result.verdict["valid"], result.verdict
    states = recorded_states(tmp_path / "bag")
    reference = simulate(make_controller("ii", PlantParameters(), "paper"), make_profile("bump", **BUMP),
                         rate_hz=RATE_HZ, duration=STEPS / RATE_HZ, substeps=10, delay_steps=1,
                         compensation=compensation)
    assert np.max(np.abs(states[:, 0])) > 1e-3
    assert np.array_equal(states, reference.states), np.max(np.abs(states - reference.states))
