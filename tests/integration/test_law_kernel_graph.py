"""law_kernel on the real graph: lockstep with the controller node's law compiled equals the offline
simulator with the law compiled, bit for bit (and so the Python law: test_law_kernel.py).

Real processes over DDS (launcher: road, plant, controller, recorder); states and the controller's
status are read back from the bag with mcap-ros2-support.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from quarter_car_plant import compiled_integrator
from quarter_car_plant.parameters import PlantParameters
from road_profile.registry import make_profile
from suspension_controllers.registry import make_controller
from suspension_rig.launcher import run_scenario
from suspension_sim.simulator import simulate

pytestmark = pytest.mark.skipif(not compiled_integrator.available(), reason="needs numba")

RATE_HZ = 1000.0
STEPS = 300  # 0.3 s of sim time
BUMP = {"amplitude": 0.04, "start": 0.05, "duration": 0.25}
FIELDS = ("body_position", "body_velocity", "wheel_position", "wheel_velocity", "load_pressure",
          "spool_position")


def read_bag(bag: Path) -> tuple[np.ndarray, dict[int, tuple[float, float, float]]]:
    """The plant's states by step; the controller's status by the step it answered: (filter state
    xb [m], theta_hat [N/m^3], compute time [s])."""
    (mcap_file,) = bag.glob("*.mcap")
    states: dict[int, list[float]] = {}
    status: dict[int, tuple[float, float, float]] = {}
    with open(mcap_file, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, msg in reader.iter_decoded_messages(
                topics=["/plant/state", "/controller/status"]):
            if channel.topic == "/plant/state":
                states[int(msg.step)] = [getattr(msg, f) for f in FIELDS]
            else:
                status[int(msg.state_step)] = (msg.filter_state, msg.theta_hat, msg.compute_time)
    assert sorted(states) == list(range(STEPS + 1))
    return np.array([states[k] for k in range(STEPS + 1)]), status


@pytest.mark.parametrize("law, compensation", [("ii", "profile"), ("adaptive_backstepping", "predictor")])
def test_lockstep_with_the_compiled_law_equals_the_offline_compiled_law(
    law: str, compensation: str, ros_domain_id: int, tmp_path: Path
) -> None:
    overrides = {
        "rate_hz": RATE_HZ, "duration": STEPS / RATE_HZ,
        "plant_node.timing": "pipelined", "plant_node.pipeline_steps": 1, "plant_node.substeps": 10,
        "plant_node.verdict.allow_limit_exceeded": True,
        "controller_node.controller": law, "controller_node.gain_set": "paper",
        "controller_node.compensation": compensation, "controller_node.law_kernel": "compiled",
        **{f"road_node.bump.{k}": v for k, v in BUMP.items()},
    }
    result = run_scenario("paper_case1_nominal", domain_id=ros_domain_id, record_dir=tmp_path / "bag",
                          overrides=overrides, log_dir=tmp_path / "logs")
    assert result.verdict["valid"], result.verdict
    assert "(law_kernel compiled: compiled)" in (tmp_path / "logs" / "controller_node.log").read_text()
    states, status = read_bag(tmp_path / "bag")
    reference = simulate(make_controller(law, PlantParameters(), "paper"), make_profile("bump", **BUMP),
                         rate_hz=RATE_HZ, duration=STEPS / RATE_HZ, substeps=10, delay_steps=1,
                         compensation=compensation, law_kernel="compiled")
    assert np.max(np.abs(states[:, 0])) > 1e-3  # the body moved: equality means something
    assert np.array_equal(states, reference.states), np.max(np.abs(states - reference.states))
    # the law's internal state as the node reports it is the offline run's too
    assert len(status) >= STEPS
    for k, (xb, theta_hat, compute_time) in status.items():
        assert (xb, theta_hat) == (reference.xb[k], reference.theta_hat[k]), k
        assert compute_time > 0.0  # published (how long it took is the benchmark's business)
