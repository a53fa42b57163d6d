"""A bag recorded from the real node graph, read back with two independent readers (rosbags and
mcap-ros2-support, not our own bag code): every message decodes, every topic has one message per
step on the sim timeline, and the recorded plant states are the offline simulator's."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from bag_fixtures import with_pythonpath
from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump
from suspension_controllers.registry import make_controller
from suspension_sim.simulator import simulate

pytestmark = pytest.mark.ros

RATE_HZ, DURATION, SUBSTEPS = 1000.0, 0.3, 10
BUMP_START = 0.05  # [s] the bump is on the road from 0.05 to 0.3 s, so the states are not all zero
STEPS = int(RATE_HZ * DURATION)
PERIOD_NS = int(1e9 / RATE_HZ)
STEPPED_TOPICS = ("/plant/state", "/road", "/controller/command", "/controller/status", "/plant/timing")
STATE_FIELDS = (
    "body_position",
    "wheel_position",
    "body_velocity",
    "wheel_velocity",
    "load_pressure",
    "spool_position",
)


@pytest.fixture(scope="module")
def graph_bag(tmp_path_factory: pytest.TempPathFactory, module_ros_env: dict[str, str]) -> Path:
    """One recorded graph run (road, plant, controller, recorder as processes) for every check."""
    tmp = tmp_path_factory.mktemp("graph_bag")
    command = [
        sys.executable,
        "-m",
        "suspension_rig.cli",
        "graph",
        "run",
        "paper_case1_nominal",
        "--controller",
        "ii",
        "--record",
        str(tmp / "bags"),
        "--domain-id",
        module_ros_env["ROS_DOMAIN_ID"],
        "--set",
        f"rate_hz={RATE_HZ}",
        "--set",
        f"duration={DURATION}",
        "--set",
        f"plant_node.substeps={SUBSTEPS}",
        "--set",
        "controller_node.gain_set=rig_1khz",
        "--set",
        f"road_node.bump.start={BUMP_START}",
    ]
    done = subprocess.run(
        command, env=with_pythonpath(module_ros_env), capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return tmp / "bags" / "paper_case1_nominal" / "ii"


def _read_with_rosbags(bag: Path) -> dict[str, list[tuple[int, object]]]:
    typestore = get_typestore(Stores.ROS2_JAZZY)
    out: dict[str, list[tuple[int, object]]] = {}
    with RosbagsReader(bag) as reader:
        types = {}
        for connection in reader.connections:
            if connection.msgtype.startswith("suspension_interfaces/"):
                # the rig's own types, from the ros2msg schema stored in the bag
                types.update(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        typestore.register(types)
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (timestamp, typestore.deserialize_cdr(raw, connection.msgtype))
            )
    return out


def test_rosbags_decodes_every_message_one_per_step_on_the_sim_timeline(graph_bag: Path) -> None:
    topics = _read_with_rosbags(graph_bag)
    assert set(STEPPED_TOPICS) <= set(topics)
    for topic in STEPPED_TOPICS:
        times = [t for t, _m in topics[topic]]
        assert times == sorted(times), f"{topic}: log times not monotonic"
        assert 0 <= times[0] and times[-1] <= STEPS * PERIOD_NS, topic
    # the plant may re-send an unanswered state; every step is there, in order, stamped t_k
    states = [m for _t, m in topics["/plant/state"]]
    steps = sorted({int(m.step) for m in states})
    assert steps == list(range(STEPS + 1))
    for m in states:
        assert m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec == int(m.step) * PERIOD_NS
    answered = sorted({int(m.state_step) for _t, m in topics["/controller/command"]})
    assert answered == list(range(STEPS + 1))  # one command per step, none dropped
    road_steps = sorted({int(m.step) for _t, m in topics["/road"]})
    assert road_steps[: STEPS + 1] == list(range(STEPS + 1))  # the road is sent ahead, never behind
    assert sorted({int(m.state_step) for _t, m in topics["/controller/status"]}) == list(range(STEPS + 1))


def test_recorded_states_equal_the_offline_simulator(graph_bag: Path) -> None:
    topics = _read_with_rosbags(graph_bag)
    by_step = {int(m.step): m for _t, m in topics["/plant/state"]}
    recorded = np.array([[getattr(by_step[k], f) for f in STATE_FIELDS] for k in range(STEPS + 1)])
    nominal = PlantParameters()
    offline = simulate(
        make_controller("ii", nominal, "rig_1khz"),
        CosineBump(start=BUMP_START),
        nominal,
        duration=DURATION,
        rate_hz=RATE_HZ,
        substeps=SUBSTEPS,
    )
    expected = offline.states[:, [0, 2, 1, 3, 4, 5]]
    assert np.max(np.abs(expected[:, 0])) > 1e-3  # the body moved: the comparison means something
    assert np.array_equal(recorded, expected), np.max(np.abs(recorded - expected))
    commands = {int(m.state_step): m.voltage for _t, m in topics["/controller/command"]}
    assert np.array_equal([commands[k] for k in range(STEPS + 1)], offline.u)


def test_mcap_ros2_support_decodes_every_message_too(graph_bag: Path) -> None:
    mcap_file = next(graph_bag.glob("*.mcap"))
    counts: dict[str, int] = {}
    with open(mcap_file, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert decoded is not None
            if channel.topic == "/plant/state":
                assert message.log_time == decoded.step * PERIOD_NS
    rosbags_counts = {t: len(v) for t, v in _read_with_rosbags(graph_bag).items()}
    assert counts == rosbags_counts
    assert counts["/plant/state"] >= STEPS + 1
