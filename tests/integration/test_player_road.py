"""Road replay: the player answers every plant state with the recorded road of that step."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from bag_fixtures import with_pythonpath, write_simulation_bag
from quarter_car_plant.parameters import PlantParameters
from ros_env import python_module, ros_args
from suspension_controllers.registry import make_controller
from suspension_sim.simulator import simulate

pytestmark = pytest.mark.ros


def test_player_answers_plant_states_with_the_recorded_road(
    ros_processes, rclpy_context, tmp_path: Path
) -> None:
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from suspension_interfaces.msg import PlantState, RoadSample

    result = simulate(make_controller("passive", PlantParameters()), duration=0.8, rate_hz=500.0)
    bag = write_simulation_bag(tmp_path / "recorded", result)
    ros_processes.env = with_pythonpath(ros_processes.env)
    ros_processes.start(
        "player",
        python_module("suspension_bags.player_node", *ros_args({"bag": str(bag), "road_from_bag": True})),
    )
    ros_processes.wait_for_output("player", "player ready: road replay", timeout=30)

    node = Node("fake_plant", context=rclpy_context)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    answers: dict[int, RoadSample] = {}
    node.create_subscription(RoadSample, "/road", lambda m: answers.setdefault(int(m.step), m), qos)
    states = node.create_publisher(PlantState, "/plant/state", qos)
    executor = EventsExecutor(context=rclpy_context)
    executor.add_node(node)
    deadline = time.monotonic() + 30
    while (
        states.get_subscription_count() < 1 or node.count_publishers("/road") < 1
    ) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    # lockstep like the plant: state k, wait for its road sample, next step (a few extra steps
    # between samples and past the end of the record)
    times = [k / 500.0 for k in range(0, 401, 3)] + [0.8 + 0.5]
    for k, t in enumerate(times):
        msg = PlantState(step=k)
        ns = round(t * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        states.publish(msg)
        step_deadline = time.monotonic() + 10
        while k not in answers and time.monotonic() < step_deadline:
            executor.spin_once(timeout_sec=0.05)
        assert k in answers, f"no road sample for step {k}"
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()
    for k, t in enumerate(times[:-1]):
        index = round(t * 500.0)
        assert answers[k].height == result.road[index] and answers[k].height_rate == result.road_rate[index]
        assert answers[k].header.stamp.nanosec == round(t * 1e9) % 1_000_000_000
    assert answers[len(times) - 1].height_rate == 0.0  # after the record: flat
