"""Nodes started by hand (separate processes, no launcher) agree on the run with the plant.

The run's timeline is set on the plant only: road_node asks the plant for rate_hz and duration at
start-up, so a road with its defaults covers the plant's whole run (a road of its own 3 s used to
end under a longer run). A value set on the road or the controller that differs from the plant's
is refused at start-up with one line naming both values.
"""

from __future__ import annotations

import json

import pytest

from ros_env import RosProcesses, python_module, ros_args

PLANT = "quarter_car_plant.plant_node"
ROAD = "road_profile.road_node"
CONTROLLER = "suspension_controllers.controller_node"
# longer than the road's old 3 s default, past its whole-run table and lookahead, yet a few
# seconds of wall time in lockstep at 200 Hz
DURATION = 3.5
RATE = 200.0


def summary(output: str) -> dict:
    line = next(x for x in output.splitlines() if x.startswith("RIG summary "))
    return json.loads(line[len("RIG summary "):])


def test_three_nodes_by_hand_follow_the_plants_duration(ros_processes: RosProcesses) -> None:
    ros_processes.start("road", python_module(ROAD, *ros_args({"bump.start": 3.2})))
    controller = {"rate_hz": RATE, "controller": "passive"}
    ros_processes.start("controller", python_module(CONTROLLER, *ros_args(controller)))
    ros_processes.start("plant", python_module(PLANT, *ros_args({"duration": DURATION, "rate_hz": RATE})))
    code = ros_processes.wait("plant", timeout=120)
    plant_out = ros_processes.output("plant")
    assert code == 0, plant_out[-3000:]
    s = summary(plant_out)
    assert s["verdict"]["valid"], s
    assert s["step"] == round(DURATION * RATE)
    assert s["road_missing_steps"] == 0
    assert f"{RATE:g} Hz for {DURATION:g} s" in ros_processes.output("road")  # it built the plant's table


@pytest.mark.parametrize(("node", "module", "settings", "line"), [
    ("road", ROAD, {"duration": 1.0}, "road_node: duration is 1 s but /plant_node has 0.5 s"),
    ("road", ROAD, {"rate_hz": 500.0}, "road_node: rate_hz is 500 Hz but /plant_node has 200 Hz"),
    ("controller", CONTROLLER, {"rate_hz": 1000.0},
     "controller_node: rate_hz is 1000 Hz but /plant_node has 200 Hz"),
    ("controller", CONTROLLER, {"rate_hz": 200.0, "pipeline_steps": 2},
     "controller_node: pipeline_steps is 2 samples but /plant_node has 0 samples"),
])
def test_a_node_disagreeing_with_the_plant_refuses_at_startup(
    ros_processes: RosProcesses, node: str, module: str, settings: dict, line: str
) -> None:
    others = {"road": (ROAD, {}), "controller": (CONTROLLER, {"rate_hz": RATE})}
    others[node] = (module, settings)
    for name, (mod, values) in others.items():
        ros_processes.start(name, python_module(mod, *ros_args(values)))
    ros_processes.start("plant", python_module(PLANT, *ros_args({"duration": 0.5, "rate_hz": RATE,
                                                                 "startup_timeout": 8.0})))
    assert ros_processes.wait(node, timeout=60) == 2
    errors = [x for x in ros_processes.output(node).splitlines() if x.startswith("error:")]
    assert len(errors) == 1 and line in errors[0], ros_processes.output(node)[-2000:]
