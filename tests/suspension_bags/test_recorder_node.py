"""The recorder node with real processes and DDS: counts, timestamps, content, SIGINT, SIGKILL.

A test publisher process (tests/helpers/bag_test_publisher.py) publishes numbered messages; the recorder
writes them; independent readers (rosbags, mcap-ros2-support) check the bag.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore

from bag_fixtures import published_count, run_publisher, with_pythonpath, write_test_bag
from ros_env import clean_shared_memory, python_module, ros_args
from suspension_bags.errors import BagFormatError
from suspension_bags.reader import BagReader
from suspension_bags.repair import repair_bag, scan_records

pytestmark = pytest.mark.ros

COUNT = 1500  # per topic, at 1 kHz
PERIOD_NS = 1_000_000


def start_recorder(ros_processes, name: str, bag: Path, **params) -> None:
    ros_processes.env = with_pythonpath(ros_processes.env)
    ros_processes.start(
        name, python_module("suspension_bags.recorder_node", *ros_args({"output": str(bag), **params}))
    )
    ros_processes.wait_for_output(name, "recorder ready", timeout=30)


def test_sim_time_recording_is_complete_monotonic_and_readable(ros_processes, tmp_path: Path) -> None:
    bag = tmp_path / "sim_bag"
    start_recorder(ros_processes, "recorder", bag, use_sim_time=True)
    out = run_publisher(ros_processes.env, "--count", str(COUNT), "--rate", "1000", "--sim")
    assert published_count(out) == 3 * COUNT
    assert ros_processes.stop("recorder") == 0
    assert f"wrote {3 * COUNT} messages on 3 topics" in ros_processes.output("recorder")
    # the rig's topics were subscribed at start, before any of their publishers existed
    first_line = ros_processes.output("recorder").splitlines()[0]
    assert "/controller/status" in first_line and "/plant/state" in first_line

    typestore = get_typestore(Stores.ROS2_JAZZY)
    by_topic: dict[str, list[tuple[int, object]]] = {}
    with RosbagsReader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {
            "/clock": COUNT,
            "/test/header": COUNT,
            "/test/array": COUNT,
        }
        for connection, timestamp, raw in reader.messages():
            by_topic.setdefault(connection.topic, []).append(
                (timestamp, typestore.deserialize_cdr(raw, connection.msgtype))
            )
    # one message per published one, in order, each on the sim timeline
    headers = by_topic["/test/header"]
    assert [int(m.frame_id) for _t, m in headers] == list(range(COUNT))
    assert [t for t, _m in headers] == [k * PERIOD_NS for k in range(COUNT)]  # header stamps
    clocks = by_topic["/clock"]
    assert [t for t, _m in clocks] == [k * PERIOD_NS for k in range(COUNT)]
    arrays = by_topic["/test/array"]
    assert [list(m.data) for _t, m in arrays] == [[float(k), k / 2.0] for k in range(COUNT)]
    array_times = [t for t, _m in arrays]  # /clock time at receipt: sim time, never decreasing
    assert array_times == sorted(array_times)
    assert 0 <= array_times[0] and array_times[-1] <= (COUNT - 1) * PERIOD_NS

    # the second independent reader sees the same
    with open(bag / "sim_bag_0.mcap", "rb") as stream:
        decoded = list(
            make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/test/header"]
            )
        )
    assert [int(m.decoded_message.frame_id) for m in decoded] == list(range(COUNT))
    assert [m.message.log_time for m in decoded] == [k * PERIOD_NS for k in range(COUNT)]


def complete_chunk_messages(path: Path) -> int:
    return len(scan_records(path)[2])


def test_sigkill_leaves_complete_chunks_that_repair_recovers(ros_processes, tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    # chunks close on time only (chunk size far above what 1 s produces)
    start_recorder(ros_processes, "recorder", bag, flush_period=0.2, chunk_size=64 * 1024 * 1024)
    out = run_publisher(ros_processes.env, "--count", "1000", "--rate", "1000")
    sent = published_count(out)
    mcap_file = bag / "killed_0.mcap"
    deadline = time.monotonic() + 30
    while complete_chunk_messages(mcap_file) < sent and time.monotonic() < deadline:
        time.sleep(0.2)
    assert complete_chunk_messages(mcap_file) == sent
    process = ros_processes._processes["recorder"]
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=10)
    clean_shared_memory()

    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagFormatError, match="rig repair"):
        BagReader(bag)
    report = repair_bag(bag)
    assert report.messages_recovered == sent and not report.was_complete
    with RosbagsReader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {"/test/header": sent // 2, "/test/array": sent // 2}
        stamps = [timestamp for _c, timestamp, _raw in reader.messages()]
    assert stamps == sorted(stamps)  # wall-clock receipt times


@pytest.mark.parametrize(
    ("params", "reason"),
    [
        ({"stamp_source": "later"}, "stamp_source must be one of auto, header, receipt, got 'later'"),
        ({"chunk_size": 100}, "chunk_size out of range"),  # the descriptor's range, checked by rclpy
        ({"flush_period": 1}, "expecting type 'DOUBLE'"),  # `1` is an integer to rcl
        ({"custom_data": ["novalue"]}, "custom data 'novalue' is not of the form key=value"),
        ({"output": "EXISTING"}, "already exists and is not empty"),
    ],
)
def test_an_invalid_parameter_is_refused_with_its_reason(
    ros_processes, tmp_path: Path, params: dict, reason: str
) -> None:
    if params.get("output") == "EXISTING":
        write_test_bag(tmp_path / "existing", n=1)
        params = {"output": str(tmp_path / "existing")}
    ros_processes.env = with_pythonpath(ros_processes.env)
    ros_processes.start("recorder", python_module("suspension_bags.recorder_node", *ros_args(params)))
    assert ros_processes.wait("recorder", timeout=60) == 2
    output = ros_processes.output("recorder")
    assert reason in output and "Traceback" not in output, output
    assert "recorder ready" not in output


def _wait_for(condition, executor, timeout: float) -> bool:
    give_up = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > give_up:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


def test_the_plant_sees_the_recorder_only_once_it_hears_the_road_and_a_controller(
    ros_processes, rclpy_context, tmp_path: Path
) -> None:
    """A plant counts the recorder by its /plant/timing reader: none while a controller it would
    record has no publisher it hears, then one; nothing else is held back meanwhile."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from rig_runtime.ros_runtime import rig_qos
    from suspension_interfaces.msg import RoadSample, ValveCommand

    start_recorder(ros_processes, "recorder", tmp_path / "gated", use_sim_time=True,
                   input_match_timeout=600.0)
    node = Node("a_plant_and_its_inputs", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    try:
        # the recorder's other rig readers are there at once (a lockstep start loses nothing)
        assert _wait_for(lambda: node.count_subscribers("/controller/command") >= 1, executor, 30)
        assert node.count_subscribers("/clock") >= 1 and node.count_subscribers("/plant/state") >= 1
        road = node.create_publisher(RoadSample, "/road", rig_qos())
        assert not _wait_for(lambda: node.count_subscribers("/plant/timing") >= 1, executor, 2.0)
        command = node.create_publisher(ValveCommand, "/controller/command", rig_qos())
        assert _wait_for(lambda: node.count_subscribers("/plant/timing") >= 1, executor, 30)
        assert road.get_subscription_count() >= 1 and command.get_subscription_count() >= 1
    finally:
        executor.shutdown()
        node.destroy_node()
    assert ros_processes.stop("recorder") == 0


def test_with_no_controller_the_recorder_lets_a_waiting_plant_start_and_says_why(
    ros_processes, rclpy_context, tmp_path: Path
) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from rig_runtime.ros_runtime import rig_qos
    from suspension_interfaces.msg import RigTiming

    node = Node("a_lone_plant", context=rclpy_context)
    node.create_publisher(RigTiming, "/plant/timing", rig_qos())  # a plant waiting for its observers
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    try:
        start_recorder(ros_processes, "recorder", tmp_path / "timed_out", input_match_timeout=1.0)
        assert _wait_for(lambda: node.count_subscribers("/plant/timing") >= 1, executor, 30)
    finally:
        executor.shutdown()
        node.destroy_node()
    assert ros_processes.stop("recorder") == 0
    said = [line for line in ros_processes.output("recorder").splitlines() if "input_match_timeout" in line]
    assert len(said) == 1 and ("no publisher of /road, /controller/command heard within input_match_timeout: "
                               "subscribing to /plant/timing anyway") in said[0], said
