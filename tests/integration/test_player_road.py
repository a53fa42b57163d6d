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


def _start_road_player(ros_processes, tmp_path: Path, duration: float):
    """A passive run of ``duration`` at 500 Hz written as a bag, and a player replaying its road
    (ready when this returns); the simulation result."""
    result = simulate(make_controller("passive", PlantParameters()), duration=duration, rate_hz=500.0)
    bag = write_simulation_bag(tmp_path / "recorded", result)
    ros_processes.env = with_pythonpath(ros_processes.env)
    ros_processes.start(
        "player",
        python_module("suspension_bags.player_node", *ros_args({"bag": str(bag), "road_from_bag": True})),
    )
    ros_processes.wait_for_output("player", "player ready: road replay", timeout=30)
    return result


def test_player_answers_plant_states_with_the_recorded_road(
    ros_processes, rclpy_context, tmp_path: Path
) -> None:
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from suspension_interfaces.msg import PlantState, RoadSample

    result = _start_road_player(ros_processes, tmp_path, duration=0.8)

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


def test_road_replay_follows_one_run_and_stops_on_another(
    ros_processes, rclpy_context, tmp_path: Path
) -> None:
    """As road_node: the answers carry the run of the states, a state of another run is foreign (exit 5)."""
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from rig_runtime.ros_runtime import rig_qos
    from suspension_interfaces.msg import PlantState, RoadSample

    _start_road_player(ros_processes, tmp_path, duration=0.1)

    node = Node("fake_plant", context=rclpy_context)
    answers: list[RoadSample] = []
    node.create_subscription(RoadSample, "/road", answers.append, rig_qos())
    states = node.create_publisher(PlantState, "/plant/state", rig_qos())
    executor = EventsExecutor(context=rclpy_context)
    executor.add_node(node)
    deadline = time.monotonic() + 30
    # the player subscribes to the states only once its /road has this reader
    while states.get_subscription_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    states.publish(PlantState(step=0, run_id="run-a"))
    while not answers and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert [(a.step, a.run_id) for a in answers] == [(0, "run-a")]
    states.publish(PlantState(step=1, run_id="run-b"))
    player = ros_processes._processes["player"]
    while player.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)  # an answer to the foreign state would arrive here
    code = ros_processes.wait("player", timeout=30)
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()
    assert code == 5
    assert "foreign traffic: plant state of run run-b while this node belongs to run run-a" in (
        ros_processes.output("player"))
    assert [a.step for a in answers] == [0]
