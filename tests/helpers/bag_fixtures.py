"""Helpers for the bag tests: rig-layout bags written from offline simulations, process control.

A simulation result is written as the lockstep rig would record it: per sample k a /road,
/plant/state, /controller/command and /controller/status message stamped t_k, encoded from the
.msg files of src/suspension_interfaces (installed or not) with mcap-ros2-support's encoder.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any, Sequence

from mcap_ros2._dynamic import serialize_dynamic
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, Header

from suspension_bags.definitions import _load_installed_msg, split_type_name, type_description_hash
from suspension_bags.metadata import TopicInfo
from suspension_bags.qos import QosProfile
from suspension_bags.writer import BagWriter

REPO = Path(__file__).resolve().parents[2]
INTERFACE_MSG_DIR = REPO / "src" / "suspension_interfaces" / "msg"
PUBLISHER_SCRIPT = Path(__file__).with_name("bag_test_publisher.py")
PYTHONPATH = os.pathsep.join(str(setup.parent) for setup in sorted((REPO / "src").glob("*/setup.py")))

HEADER = "std_msgs/msg/Header"
ARRAY = "std_msgs/msg/Float64MultiArray"
CLOCK = "rosgraph_msgs/msg/Clock"

RIG_QOS = [QosProfile(history="unknown", depth=0, reliability="reliable", durability="volatile")]


def load_definition(type_name: str) -> str:
    """.msg text: the repo's interface package first, then the installed share dirs."""
    package, _namespace, name = split_type_name(type_name)
    if package == "suspension_interfaces":
        return (INTERFACE_MSG_DIR / f"{name}.msg").read_text(encoding="utf-8")
    return _load_installed_msg(type_name)


def header_message(k: int) -> bytes:
    msg = Header(frame_id=f"frame {k}")
    msg.stamp.sec, msg.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    return bytes(serialize_message(msg))


def write_test_bag(bag_dir: Path, n: int = 300, chunk_size: int = 4096) -> dict[str, list[bytes]]:
    """n messages on each of three topics, log time k ms; returns topic -> data in order."""
    sent: dict[str, list[bytes]] = {"/header": [], "/array": [], "/clock": []}
    qos = [QosProfile(history="keep_last", depth=10)]
    with BagWriter(bag_dir, chunk_size=chunk_size, custom_data={"case": "test"}) as writer:
        writer.add_topic(TopicInfo("/header", HEADER, qos, type_description_hash(HEADER)))
        writer.add_topic(TopicInfo("/array", ARRAY, [QosProfile()]))
        writer.add_topic(TopicInfo("/clock", CLOCK, []))
        for k in range(n):
            t = k * 1_000_000
            messages = {
                "/header": header_message(k),
                # rclpy's buffer can have trailing bytes for sequences; the rig records raw bytes.
                "/array": bytes(serialize_message(Float64MultiArray(data=[float(k), 0.5 * k]))),
                "/clock": bytes(serialize_message(Clock(clock=Header().stamp))),
            }
            for topic, data in messages.items():
                writer.write(topic, t, data)
                sent[topic].append(data)
    return sent


def _stamp(t: float) -> dict[str, int]:
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def write_simulation_bag(
    bag_dir: Path,
    result: Any,
    *,
    gain_set: str = "paper",
    custom_data: dict[str, str] | None = None,
    drop: Sequence[str] = (),
    missing_status_steps: Sequence[int] = (),
    missing_state_steps: Sequence[int] = (),
) -> Path:
    """Write ``result`` (a SimulationResult) as a rig bag; ``drop`` leaves topics out,
    ``missing_status_steps`` the /controller/status of those steps."""
    writer = BagWriter(
        bag_dir, chunk_size=64 * 1024, definition_loader=load_definition, custom_data=custom_data
    )
    topics = {
        "/road": "suspension_interfaces/msg/RoadSample",
        "/plant/state": "suspension_interfaces/msg/PlantState",
        "/controller/command": "suspension_interfaces/msg/ValveCommand",
        "/controller/status": "suspension_interfaces/msg/ControllerStatus",
    }
    encoders = {}
    for topic, type_name in topics.items():
        if topic in drop:
            continue
        writer.add_topic(TopicInfo(topic, type_name, RIG_QOS))
        encoders[topic] = serialize_dynamic(type_name, writer.definition(type_name))[type_name]
    name = result.controller_name
    x = result.states
    for k, t in enumerate(result.t.tolist()):
        header = {"stamp": _stamp(t), "frame_id": ""}
        time_ns = round(t * 1e9)
        messages = {
            "/road": {
                "header": header,
                "step": k,
                "height": result.road[k],
                "height_rate": result.road_rate[k],
            },
            "/plant/state": {
                "header": header,
                "step": k,
                "body_position": x[k, 0],
                "body_velocity": x[k, 1],
                "wheel_position": x[k, 2],
                "wheel_velocity": x[k, 3],
                "load_pressure": x[k, 4],
                "spool_position": x[k, 5],
                "body_acceleration": result.body_acceleration[k],
                "suspension_travel": result.suspension_travel[k],
                "road_height": result.road[k],
                "applied_command": result.u_applied[k],
                "spool_on_stop": bool(result.spool_on_stop[k]),
                "travel_limit_exceeded": bool(result.travel_exceeded[k]),
                "command_fallback": False,
            },
            "/controller/command": {
                "header": header,
                "state_step": k,
                "voltage": result.u[k],
                "controller": name,
            },
            "/controller/status": {
                "header": header,
                "state_step": k,
                "controller": name,
                "gain_set": gain_set,
                "filter_state": result.xb[k],
                "theta_hat": result.theta_hat[k],
                "error_names": [],
                "error_coordinates": [],
                "command": result.u[k],
                "compute_time": 0.0,
            },
        }
        for topic, message in messages.items():
            if topic == "/controller/status" and k in missing_status_steps:
                continue
            if topic == "/plant/state" and k in missing_state_steps:
                continue
            if topic in encoders:
                writer.write(topic, time_ns, encoders[topic](message))
    writer.close()
    return bag_dir


# ---------------------------------------------------------------------------------------------
# Processes (started with tests/helpers/ros_env.py's RosProcesses)


def with_pythonpath(env: dict[str, str]) -> dict[str, str]:
    """The test's ROS environment plus the repo's packages (needed until they are installed)."""
    env = dict(env)
    env["PYTHONPATH"] = PYTHONPATH + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def run_publisher(env: dict[str, str], *args: str, timeout: float = 60.0) -> str:
    """Run tests/helpers/bag_test_publisher.py to the end; its stdout (``published N``)."""
    done = subprocess.run(
        [sys.executable, str(PUBLISHER_SCRIPT), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def published_count(output: str) -> int:
    return int(output.split("published", 1)[1].split()[0])
