"""The Foxglove live view end to end: a short real rig with ``--view`` (lockstep 0.5 s at 1 kHz,
recorded) and ``rig view BAG``, each watched by a WebSocket client speaking the Foxglove protocol
(tests/helpers/foxglove_client.py). What the client receives is decoded from the *advertised* schema with
mcap-ros2-support and compared with the bag of the same run read by rosbags: neither side uses
the rig's own decoder. The publishers' sampling for the view: without a recorder the plant and the
controller publish /plant/timing and /controller/status only on the view's grid; with one, every
step (the bag is complete); /plant/state and /controller/command reach the view only as their
100 Hz sampled copies, with a recorder too, and the bag holds no copy. Also: one line and exit 2
for a busy port, from every entry point."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from bag_fixtures import with_pythonpath
from foxglove_client import FoxgloveClient, Received

pytestmark = pytest.mark.ros

RATE_HZ, DURATION = 1000.0, 0.5
STEPS = int(RATE_HZ * DURATION)
GRID_STEPS = 10  # the default decimation, 100 Hz of sim time, at 1 kHz: every 10th step
STATUS_GRID_STEPS = 50  # the status topics' default, 20 Hz: every 50th step
WATCHED = ["/plant/state", "/controller/command"]
SAMPLED = ["/plant/timing", "/controller/status"]  # the publishers' sample when a view is their only reader
STATE_FIELDS = ("step", "body_position", "body_velocity", "wheel_position", "wheel_velocity", "load_pressure",
                "spool_position", "body_acceleration", "suspension_travel", "road_height", "applied_command",
                "spool_on_stop", "command_fallback", "run_id")
COMMAND_FIELDS = ("state_step", "voltage", "controller", "pipeline_steps", "run_id")


def view_read_counts(log_dir: Path) -> dict[str, int]:
    """topic -> messages the view node took from DDS (its last line, ``view_node: read ...``)."""
    text = (log_dir / "view_node.log").read_text()
    found = re.findall(r"view_node: read ([^;]*);", text)
    assert found, text[-2000:]
    return {topic: int(n) for topic, n in re.findall(r"(\S+)=(\d+)", found[-1])}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rig(*args: str) -> list[str]:
    return [sys.executable, "-m", "suspension_rig.cli", *args]


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def read_bag(bag: Path) -> tuple[dict[str, list[tuple[int, Any]]], dict[str, str]]:
    """topic -> [(log time, message)] and topic -> stored schema text, with rosbags."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    out: dict[str, list[tuple[int, Any]]] = {}
    with RosbagsReader(bag) as reader:
        types: dict[str, Any] = {}
        schemas = {c.topic: c.msgdef.data for c in reader.connections}
        for connection in reader.connections:
            if connection.msgtype.startswith("suspension_interfaces/"):
                types.update(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        typestore.register(types)
        for connection, timestamp, raw in reader.messages():
            message = typestore.deserialize_cdr(raw, connection.msgtype)
            out.setdefault(connection.topic, []).append((timestamp, message))
    return out, schemas


def assert_same_as_bag(received: Received, bag: dict[str, list[tuple[int, Any]]]) -> None:
    """Every message the viewer got is the bag's message of that step, field for field, at its time."""
    states = {int(m.step): (t, m) for t, m in bag["/plant/state"]}
    commands = {int(m.state_step): (t, m) for t, m in bag["/controller/command"]}
    got_states = received.decoded("/plant/state")
    got_commands = received.decoded("/controller/command")
    assert got_states and got_commands, {k: len(v) for k, v in received.messages.items()}
    for (log_ns, msg), key, table, fields in [
        *[(item, "step", states, STATE_FIELDS) for item in got_states],
        *[(item, "state_step", commands, COMMAND_FIELDS) for item in got_commands],
    ]:
        k = int(getattr(msg, key))
        assert k % GRID_STEPS == 0, f"{key} {k} is not on the 100 Hz grid of the default decimation"
        bag_time, expected = table[k]
        assert log_ns == bag_time == stamp_ns(msg), "sent at the sample's sim time, as the bag logs it"
        for name in fields:
            assert getattr(msg, name) == getattr(expected, name), f"{key} {k}: {name}"
    for got in (got_states, got_commands):
        steps = [int(getattr(m, "step", getattr(m, "state_step", -1))) for _t, m in got]
        assert steps == sorted(set(steps)), "each step once, in order"


def viewed_run(tmp: Path, env: dict[str, str], watched: list[str], *extra: str) -> tuple[Received, Path]:
    """A short lockstep rig with --view (logs in --log-dir), watched by a client from before its
    first step: what the client received and the run's log directory."""
    port = free_port()
    command = rig("graph", "run", "paper_case1_nominal", "--controller", "ii", *extra,
                  "--log-dir", str(tmp / "logs"), "--domain-id", env["ROS_DOMAIN_ID"], "--view", str(port),
                  "--set", f"rate_hz={RATE_HZ}", "--set", f"duration={DURATION}",
                  "--set", "plant_node.substeps=10", "--set", "controller_node.gain_set=rig_1khz",
                  "--set", "road_node.bump.start=0.05",
                  # time for the client to subscribe once the view node listens, before step 0
                  "--set", "plant_node.startup_settle=2.0")
    with FoxgloveClient(port, watched) as client:
        done = subprocess.run(command, env=with_pythonpath(env), capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert client.received.connected, client.received.error
    return client.received, tmp / "logs" / "paper_case1_nominal" / "ii"


@pytest.fixture(scope="module")
def live_run(tmp_path_factory: pytest.TempPathFactory, module_ros_env: dict[str, str]) -> Iterator[
        tuple[Path, Received, dict[str, int]]]:
    """One recorded rig run with --view, watched by a client from before its first step: the bag,
    what the client received and what the view node read."""
    tmp = tmp_path_factory.mktemp("view_live")
    received, logs = viewed_run(tmp, module_ros_env, WATCHED + SAMPLED, "--record", str(tmp / "bags"))
    yield tmp / "bags" / "paper_case1_nominal" / "ii", received, view_read_counts(logs)


def test_live_view_advertises_the_recorders_schemas_and_sends_the_bags_messages(
        live_run: tuple[Path, Received, dict[str, int]]) -> None:
    bag_dir, received, _read = live_run
    bag, schemas = read_bag(bag_dir)
    assert received.server_info["capabilities"] == ["time"]
    for topic in ("/plant/state", "/plant/timing", "/controller/command", "/controller/status",
                  "/rig/verdict"):
        channel = received.channels[topic]
        assert (channel["schemaEncoding"], channel["encoding"]) == ("ros2msg", "cdr")
        assert channel["schema"] == schemas[topic], f"{topic}: the schema text the recorder wrote"
    assert "/view/reference" in received.channels
    assert_same_as_bag(received, bag)
    # decimated, not thinned at random: the client subscribed before step 0, so it has the grid
    # steps of the run (best effort drops none on one machine here; a few allowed)
    states = [int(m.step) for _t, m in received.decoded("/plant/state")]
    assert len(states) >= 0.8 * (STEPS // GRID_STEPS + 1) and states[-1] <= STEPS
    assert received.times and max(received.times) >= states[-1] * 1_000_000  # the server clock is sim time


def steps_of(messages: list[tuple[int, Any]]) -> list[int]:
    return [int(getattr(m, "step", getattr(m, "state_step", -1))) for _t, m in messages]


def test_with_a_recorder_the_publishers_send_every_step_to_both(
        live_run: tuple[Path, Received, dict[str, int]]) -> None:
    """The view asks for a sample of /plant/timing and /controller/status, the recorder for every
    step: the recorder wins, the bag is complete, and the view read (and thinned) every step. The
    loop's own topics reach the view as their sampled copies only, which the bag leaves out."""
    bag_dir, _received, read = live_run
    bag, _schemas = read_bag(bag_dir)
    for topic in SAMPLED:
        steps = sorted(steps_of(bag[topic]))
        assert steps == list(range(steps[0], steps[-1] + 1)) and len(steps) >= STEPS, topic
        assert read[topic] >= 0.8 * STEPS, (topic, read)
    grid = STEPS // GRID_STEPS + 1
    for topic in WATCHED:
        assert len(bag[topic]) >= STEPS, topic
        assert 0.8 * grid <= read[topic] <= grid + 1, (topic, read)
    assert not [topic for topic in bag if topic.endswith("/sampled")], sorted(bag)


def test_without_a_recorder_timing_and_status_are_published_on_the_views_grid_only(
        tmp_path: Path, module_ros_env: dict[str, str]) -> None:
    """A view alone: the plant and the controller publish /plant/timing and /controller/status for
    the first step of each 50 ms of sim time (the view reads ~STEPS / 50 of them, not STEPS), and
    the viewer gets them all; /plant/state and /controller/command, read from their sampled
    copies, each 10 ms step."""
    received, logs = viewed_run(tmp_path, module_ros_env, WATCHED + SAMPLED)
    read = view_read_counts(logs)
    grid = STEPS // GRID_STEPS + 1
    status_grid = STEPS // STATUS_GRID_STEPS + 1
    for topic in SAMPLED:  # published and forwarded on the status topics' 50 ms grid
        assert 0.8 * status_grid <= read[topic] <= status_grid + 1, (topic, read)
        steps = steps_of(received.decoded(topic))
        assert 0.8 * status_grid <= len(steps) <= status_grid, (topic, steps)
        assert all(k % STATUS_GRID_STEPS == 0 for k in steps), (topic, steps)
    for topic in WATCHED:
        assert 0.8 * grid <= read[topic] <= grid + 1, (topic, read)
        steps = steps_of(received.decoded(topic))
        assert len(steps) >= 0.8 * grid and all(k % GRID_STEPS == 0 for k in steps), (topic, steps)


def test_rig_view_serves_the_bag_with_its_own_schemas_and_messages(
        live_run: tuple[Path, Received, dict[str, int]], module_ros_env: dict[str, str]) -> None:
    bag_dir, _live, _read = live_run
    bag, schemas = read_bag(bag_dir)
    port = free_port()
    with FoxgloveClient(port, WATCHED) as client:
        done = subprocess.run(rig("view", str(bag_dir), "--port", str(port), "--rate", "1"),
                              env=with_pythonpath(module_ros_env), capture_output=True, text=True,
                              timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    received = client.received
    for topic in WATCHED:
        assert received.channels[topic]["schema"] == schemas[topic]
    assert_same_as_bag(received, bag)
    # playback waits for the subscription, so every grid step of the bag arrives (the server's
    # backlog holds far more than these 51 + 51 messages)
    steps = [int(m.step) for _t, m in received.decoded("/plant/state")]
    assert steps == list(range(0, STEPS + 1, GRID_STEPS))
    assert "sent " in done.stderr


def _busy_port() -> tuple[socket.socket, int]:
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    return holder, int(holder.getsockname()[1])


def test_a_busy_port_is_one_line_and_exit_2_everywhere(live_run: tuple[Path, Received, dict[str, int]],
                                                       module_ros_env: dict[str, str]) -> None:
    bag_dir, _live, _read = live_run
    holder, port = _busy_port()
    env = with_pythonpath(module_ros_env)
    with holder:
        for command in (rig("view", str(bag_dir), "--port", str(port)),
                        rig("graph", "run", "paper_case1_nominal", "--controller", "ii", "--view", str(port),
                            "--domain-id", module_ros_env["ROS_DOMAIN_ID"])):
            done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=60)
            assert done.returncode == 2, done.stderr
            lines = done.stderr.strip().splitlines()
            assert len(lines) == 1 and "in use" in lines[0] and str(port) in lines[0], done.stderr
        node = subprocess.run([sys.executable, "-m", "suspension_view.view_node", "--ros-args", "-p",
                               f"port:={port}"], env=env, capture_output=True, text=True, timeout=60)
        assert node.returncode == 2
        errors = [line for line in node.stderr.splitlines() if "error" in line]
        assert len(errors) == 1 and "in use" in errors[0] and "Traceback" not in node.stderr, node.stderr


def test_a_topic_no_viewer_wants_is_no_longer_read_until_one_subscribes(tmp_path: Path,
                                                                         ros_domain_id: int) -> None:
    """A realtime rig with the view and no viewer: once the run has started, the view drops its
    taps (the plant and the controller then publish nothing for it); a viewer that connects later
    makes it read them again and receives the grid steps from then on."""
    from suspension_rig.launcher import run_scenario

    port = free_port()
    overrides = {"rate_hz": 1000.0, "duration": 8.0, "plant_node.mode": "realtime",
                 "road_node.profile": "flat", "controller_node.gain_set": "rig_1khz",
                 "controller_node.compensation": "none",
                 "plant_node.verdict.max_late_share": 1.0, "plant_node.trip.late_share": 1.0,
                 "plant_node.road_timeout": 10.0}  # the taps are the subject: a starved road is not
    results: list[Any] = []
    errors: list[BaseException] = []

    def go() -> None:
        try:
            results.append(run_scenario("realtime_1khz_demo", domain_id=ros_domain_id, log_dir=tmp_path,
                                        overrides=overrides, view={"port": port}))
        except BaseException as exc:  # noqa: BLE001 (re-raised in the test's thread below)
            errors.append(exc)

    runner = threading.Thread(target=go, daemon=True)
    runner.start()

    def view_log() -> str:
        found = sorted(tmp_path.rglob("view_node.log"))
        return found[0].read_text(errors="replace") if found else ""

    drops = ("no viewer on /plant/state: stopped reading /plant/state/sampled",
             "no viewer on /controller/command: stopped reading /controller/command/sampled")
    try:
        deadline = time.monotonic() + 60.0
        while not all(line in view_log() for line in drops) and time.monotonic() < deadline:
            assert runner.is_alive(), (errors, view_log()[-2000:])
            time.sleep(0.1)
        dropped = view_log()
        assert all(line in dropped for line in drops), dropped[-2000:]
        assert "stopped reading /rig/verdict" not in dropped, "the verdict (once, at the end) is always read"
        with FoxgloveClient(port, WATCHED) as client:
            assert client.wait_for("/plant/state", 20, 30.0), client.received.error or view_log()[-2000:]
    finally:
        runner.join(timeout=60.0)  # the run ends by itself: no node outlives the test
    assert not errors, errors
    assert results and results[0].summary["status"] == "done", results
    assert "a viewer on /plant/state: reading /plant/state/sampled again" in view_log()
    steps = [int(m.step) for _t, m in client.received.decoded("/plant/state")]
    assert steps == sorted(set(steps)) and all(k % GRID_STEPS == 0 for k in steps), steps
    assert steps[0] > 0, "only what was published after the viewer came: the start was never read for it"
