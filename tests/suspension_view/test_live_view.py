"""The live view's pure parts: the committed layout, its paths, the decimation grid, the endpoint
parser, the view node's parameters and startup counts in the launcher and the launch file."""

from __future__ import annotations

import json
import re
import socket
import threading
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from launch_stubs import _launch
from rig_runtime.rig_topics import RIG_TOPIC_TYPES
from suspension_rig import graph_nodes, launch_plan, run_plan
from suspension_rig.cli import RigError
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, resolve
from suspension_view import live_view
from suspension_view.live_view import (
    REFERENCE_SCHEMA,
    REFERENCE_TOPIC,
    VIEW_TOPICS,
    Reference,
    SimTimeGrid,
    ViewError,
    layout_json,
    parse_endpoint,
    port_problem,
)

REPO = Path(__file__).resolve().parents[2]
LAYOUT = REPO / "docs" / "foxglove" / "rig_layout.json"
MSG_DIR = REPO / "src" / "suspension_interfaces" / "msg"


def _msg_fields(type_name: str) -> set[str]:
    text = (MSG_DIR / f"{type_name.rsplit('/', 1)[1]}.msg").read_text()
    return {line.split("#")[0].split()[1] for line in text.splitlines() if line.split("#")[0].strip()}


def _paths(node: Any) -> list[str]:
    if isinstance(node, dict):
        found = [node["value"]] if isinstance(node.get("value"), str) else []
        return found + [p for v in node.values() for p in _paths(v)]
    if isinstance(node, list):
        return [p for v in node for p in _paths(v)]
    return []


def test_committed_layout_is_the_generated_one() -> None:
    assert LAYOUT.read_text() == layout_json(), \
        "regenerate: rig view --write-layout docs/foxglove/rig_layout.json"


def test_every_plotted_path_names_a_served_topic_and_a_field_of_its_message() -> None:
    layout = json.loads(LAYOUT.read_text())
    paths = _paths(layout)
    titles = [m for m in re.findall(r'"title": "([^"]+)"', LAYOUT.read_text())]
    # the panels the layout promises (docs/live_view.md)
    for words in ("Body acceleration", "Suspension travel", "Wheel travel", "theta_hat", "Valve command",
                  "timing"):
        assert any(words in t for t in titles), (words, titles)
    assert len(paths) >= 12
    for path in paths:
        topic, _, field = path.partition(".")
        if topic == REFERENCE_TOPIC:
            assert field in REFERENCE_SCHEMA["properties"], path
            continue
        assert topic in VIEW_TOPICS, f"{path}: the view node does not serve {topic} by default"
        assert field in _msg_fields(RIG_TOPIC_TYPES[topic]), path
    assert any('"/rig/verdict"' in json.dumps(v) for v in [layout])


def test_grid_admits_the_first_message_of_each_cell_per_topic_and_restarts_on_a_rewind() -> None:
    grid = SimTimeGrid(100.0)  # 10 ms cells
    ms = 1_000_000
    admitted = [t for t in range(0, 35 * ms, ms) if grid.admit("/plant/state", t)]
    assert admitted == [0, 10 * ms, 20 * ms, 30 * ms]
    assert grid.admit("/controller/command", 0) and not grid.admit("/controller/command", 5 * ms)
    assert grid.admit("/plant/state", 0), "a replay from the start is admitted again"
    assert all(grid.admit("/rig/verdict", 0) for _ in range(3)), "the verdict is never decimated"
    every = SimTimeGrid(0.0)
    assert all(every.admit("/plant/state", 7) for _ in range(5))
    with pytest.raises(ViewError):
        SimTimeGrid(-1.0)


def test_the_status_topics_go_on_a_grid_of_their_own() -> None:
    grid = SimTimeGrid(100.0, 20.0)  # 10 ms cells, 50 ms for /plant/timing and /controller/status
    ms = 1_000_000
    steps = range(0, 120 * ms, ms)
    assert [t for t in steps if grid.admit("/plant/state", t)] == list(range(0, 120 * ms, 10 * ms))
    for topic in ("/plant/timing", "/controller/status"):
        assert [t for t in steps if grid.admit(topic, t)] == [0, 50 * ms, 100 * ms], topic
    assert grid.on_sampled_grid and grid.status_on_sampled_grid
    assert not SimTimeGrid(100.0, 30.0).status_on_sampled_grid, "33.3 ms cells are off the 50 ms grid"
    assert SimTimeGrid(100.0, 30.0).on_sampled_grid
    assert SimTimeGrid(0.0, 0.0).admit("/plant/timing", 7) and SimTimeGrid(0.0, 0.0).admit("/plant/timing", 7)
    assert SimTimeGrid(100.0).status_period_ns == SimTimeGrid(100.0).period_ns, "one grid unless asked"
    with pytest.raises(ViewError, match="status_rate_hz"):
        SimTimeGrid(100.0, -1.0)
    assert live_view.DEFAULT_STATUS_RATE_HZ == 20.0


def test_the_server_sends_the_reference_and_its_clock_less_often_than_the_data() -> None:
    """A real server and client (no ROS): every state logged arrives; the reference comes every
    100 ms of sim time, the clock when ``sync_time`` is called (at most every ``min_step_ns``); a
    replay from the start sends the reference at once again."""
    from foxglove_client import FoxgloveClient
    from suspension_bags.definitions import message_definition

    type_name = RIG_TOPIC_TYPES["/plant/state"]
    server = live_view.ViewServer("127.0.0.1", 0, topics={"/plant/state": (type_name,
                                                                         message_definition(type_name))},
                                  reference=Reference.nominal())
    ms = 1_000_000
    try:
        with FoxgloveClient(server.port, ["/plant/state", REFERENCE_TOPIC]) as client:
            assert client.wait_subscribed(20.0), client.received.error
            deadline = time.monotonic() + 20.0
            while not server.subscribed("/plant/state") and time.monotonic() < deadline:
                time.sleep(0.02)
            time.sleep(0.2)  # the reference's subscription came in the same request
            for t in range(0, 1000 * ms, 10 * ms):  # 1 s of sim time at the default 100 Hz
                server.log("/plant/state", b"\x00\x01\x00\x00", t)
                server.sync_time(live_view.TIME_PERIOD_NS)
            server.sync_time()
            server.log("/plant/state", b"\x00\x01\x00\x00", 0)  # from the start again
            assert client.wait_for("/plant/state", 101, 20.0)
            assert client.wait_for(REFERENCE_TOPIC, 11, 20.0)
            deadline = time.monotonic() + 20.0
            while len(client.received.times) < 20 and time.monotonic() < deadline:
                time.sleep(0.02)
            time.sleep(0.2)  # anything more on its way
    finally:
        server.close()
    received = client.received
    assert [t for t, _ in received.messages["/plant/state"]] == [*range(0, 1000 * ms, 10 * ms), 0]
    assert [t for t, _ in received.messages[REFERENCE_TOPIC]] == [*range(0, 1000 * ms, 100 * ms), 0]
    assert json.loads(received.messages[REFERENCE_TOPIC][0][1]) == Reference.nominal().message()
    assert received.times == [*range(0, 1000 * ms, 50 * ms), 990 * ms], "every 50 ms, then the newest"


def test_the_view_asks_for_the_publishers_sample_only_on_a_grid_it_can_take_from_it() -> None:
    """The view reads the sampled copies (10 ms cells) when every cell of its grid for the loop's
    topics starts on one of those cells, and its taps' node is a sampler (the publishers then send
    /plant/timing and /controller/status for the first step of each 50 ms cell only) when every
    cell of its status grid starts on one of those: its first sampled message is then the first
    message of the cell."""
    assert SimTimeGrid(100.0).on_sampled_grid and SimTimeGrid(50.0).on_sampled_grid
    assert SimTimeGrid(10.0).on_sampled_grid and SimTimeGrid(1.0).on_sampled_grid
    for rate in (0.0, 1000.0, 200.0, 30.0, 70.0):  # every message, finer, or cells off the 10 ms grid
        assert not SimTimeGrid(rate).on_sampled_grid, rate
    for rate in (20.0, 10.0, 1.0):
        assert SimTimeGrid(100.0, rate).status_on_sampled_grid, rate
    for rate in (0.0, 100.0, 50.0, 30.0):  # every message, finer, or off the 50 ms grid
        assert not SimTimeGrid(100.0, rate).status_on_sampled_grid, rate
    assert SimTimeGrid(live_view.DEFAULT_MAX_RATE_HZ).on_sampled_grid, "the default must be sampled"
    assert SimTimeGrid(live_view.DEFAULT_MAX_RATE_HZ, live_view.DEFAULT_STATUS_RATE_HZ).status_on_sampled_grid


def test_the_publishers_sample_by_the_views_rule() -> None:
    """The plant, the controller and the view take the rule from one place."""
    from rig_runtime import reader_sampling

    plant_node = pytest.importorskip("quarter_car_plant.plant_node")
    controller_node = pytest.importorskip("suspension_controllers.controller_node")
    for module in (plant_node, controller_node):
        assert module.ReaderSampling is reader_sampling.ReaderSampling, module.__name__
    assert live_view.SAMPLED_PERIOD_NS == reader_sampling.SAMPLED_PERIOD_NS
    assert live_view.SAMPLED_TOPICS == {"/plant/timing", "/controller/status"}


def test_endpoints_always_name_a_port() -> None:
    assert parse_endpoint("8766") == ("127.0.0.1", 8766)
    assert parse_endpoint("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_endpoint("[::1]:9000") == ("::1", 9000)
    for bad in ("paper_case1_nominal", "host:", "70000", "h:-1"):
        with pytest.raises(ViewError):
            parse_endpoint(bad)


def test_port_problem_names_a_busy_port_and_an_unknown_host() -> None:
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        assert "in use" in port_problem("127.0.0.1", port)
    assert port_problem("127.0.0.1", port) == ""
    assert "does not resolve" in port_problem("no-such-host.invalid", 8765)


def test_reference_comes_from_the_scenarios_true_plant() -> None:
    sc = resolve("paper_case2_alpha_plus5")
    values = run_plan.view_parameters(sc, {"port": 0})
    nominal = Reference.nominal()
    assert values["theta_true"] == pytest.approx(1.05 * nominal.theta_true)
    assert (values["travel_limit"], values["spool_limit"]) == (0.08, 0.01)
    with pytest.raises(RigError, match="no parameter"):
        run_plan.view_parameters(sc, {"prot": 1})
    args = graph_nodes.ros_arguments(run_plan.view_parameters(sc, {"port": 0, "host": "::1"}))
    assert ["-p", 'host:="::1"'] == args[args.index('host:="::1"') - 1:args.index('host:="::1"') + 1]


def test_the_view_node_is_counted_where_it_subscribes() -> None:
    """On its default grid the view reads the sampled copies of /plant/state and
    /controller/command: counted as their readers, not as readers of the loop's topics."""
    sc = resolve("paper_case1_nominal")
    for recorder in (False, True):
        base = run_plan.with_startup_counts(sc, recorder)
        viewed = run_plan.with_startup_counts(sc, recorder, True)
        for node in (PLANT_NODE, CONTROLLER_NODE):
            for name in ("startup_subscribers", "startup_observers"):
                assert viewed.effective(node)[name] == base.effective(node)[name], (node, name)
            assert viewed.effective(node)["startup_sample_readers"] == 1, node
            assert base.effective(node)["startup_sample_readers"] == 0, node


COUNTS = ("plant subscribers", "plant sample readers", "controller observers", "controller subscribers",
          "controller sample readers")


@pytest.mark.parametrize(("topics", "max_rate_hz", "extra"), [
    ("/plant/state /plant/timing", 100.0, (0, 1, 0, 0, 0)),  # the state's copy; the controller unread
    ("/plant/state /plant/timing", 0.0, (1, 0, 0, 0, 0)),  # every message: the state itself
    ("/plant/state /controller/command", 100.0, (0, 1, 0, 0, 1)),
    ("/plant/state /controller/command", 0.0, (1, 0, 0, 1, 0)),  # one more command reader, no status
    ("/plant/state /controller/command", 30.0, (1, 0, 0, 1, 0)),  # off the publishers' grid: the topics
    ("/controller/status", 0.0, (0, 0, 0, 0, 0)),  # a status reader alone cannot be counted
    ("/controller/command /controller/status", 0.0, (0, 0, 1, 0, 0)),
    ("/controller/command /controller/status", 50.0, (0, 0, 0, 0, 1)),
])
def test_a_view_of_some_topics_is_counted_only_where_it_reads(topics: str, max_rate_hz: float,
                                                              extra: tuple[int, ...]) -> None:
    sc = resolve("paper_case1_nominal")
    base = run_plan.with_startup_counts(sc, True)
    viewed = run_plan.with_startup_counts(sc, True, run_plan.view_topics({"topics": topics,
                                                                          "max_rate_hz": max_rate_hz}))

    def counts(s: Any) -> tuple[int, ...]:
        plant, controller = s.effective(PLANT_NODE), s.effective(CONTROLLER_NODE)
        return (plant["startup_subscribers"], plant["startup_sample_readers"],
                controller["startup_observers"], controller["startup_subscribers"],
                controller["startup_sample_readers"])

    got = tuple(v - b for v, b in zip(counts(viewed), counts(base)))
    assert got == extra, dict(zip(COUNTS, got))
    assert run_plan.view_topics({}) == run_plan.view_topics({"topics": " ".join(VIEW_TOPICS)})


def test_the_view_reads_the_sampled_copies_on_the_publishers_grid_only() -> None:
    from rig_runtime.rig_topics import SAMPLED_COPIES

    assert live_view.view_subscriptions(VIEW_TOPICS, 100.0) == {
        topic: SAMPLED_COPIES.get(topic, topic) for topic in VIEW_TOPICS}
    assert set(SAMPLED_COPIES) == {"/plant/state", "/controller/command"}
    for every_message_or_off_grid in (0.0, 30.0, 1000.0):
        own = live_view.view_subscriptions(VIEW_TOPICS, every_message_or_off_grid)
        assert own == {t: t for t in VIEW_TOPICS}
    # a bad rate never breaks the counting; view_parameters refuses it with the reason
    assert run_plan.view_topics({"max_rate_hz": -1}) == run_plan.view_topics({})


def test_a_recorder_of_everything_leaves_the_sampled_copies_out() -> None:
    from rig_runtime.rig_topics import SAMPLED_COPIES
    from suspension_bags.recorder_node_parameters import RECORDER_NODE_PARAMETERS

    exclude = next(spec.default for spec in RECORDER_NODE_PARAMETERS if spec.name == "exclude")
    assert set(SAMPLED_COPIES.values()) <= set(exclude) and "/rosout" in exclude


def test_launch_file_view_true_starts_the_view_node_before_the_plant_and_stops_it_with_the_others(
        rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:  # noqa: F811
    plain = _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag"))
    assert graph_nodes.VIEW_NODE not in plain.nodes
    launched = _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag2"), view="true",
                       view_port="0", tuning="realtime")
    names = list(launched.nodes)
    assert names[-1] == PLANT_NODE and graph_nodes.VIEW_NODE in names
    node = launched.nodes[graph_nodes.VIEW_NODE]
    assert (node.package, node.executable) == ("suspension_view", "view_node")
    assert node.parameters[1]["port"] == 0 and node.parameters[1]["theta_true"] > 0
    assert node.kwargs["additional_env"] == {"RIG_PROCESS_TUNING": run_plan.REALTIME_TUNING["recorder"]}
    assert launch_plan.stop_stages(names)[0] == tuple(n for n in names if n not in (PLANT_NODE, "recorder"))
    with pytest.raises(ValueError, match="view_port"):
        _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag3"), view="true", view_port="x")


class _FakeHandle:
    def __init__(self, queue: list[Any]) -> None:
        self.queue = queue

    def __enter__(self) -> _FakeHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def take_message(self, _msg_type: Any, _raw: bool) -> Any:
        return self.queue.pop(0) if self.queue else None


class _FakeTapNode:
    """create_subscription / destroy_subscription as the view node uses them; one queue per topic."""

    def __init__(self) -> None:
        self.queues: dict[str, list[Any]] = {}
        self.open: dict[str, Any] = {}

    def create_subscription(self, msg_type: Any, topic: str, _callback: Any, _qos: Any, raw: bool) -> Any:
        assert raw
        sub = type("Sub", (), {})()
        sub.handle, sub.msg_type, sub.topic = _FakeHandle(self.queues.setdefault(topic, [])), msg_type, topic
        self.open[topic] = sub
        return sub

    def destroy_subscription(self, sub: Any) -> None:
        del self.open[sub.topic]


def test_a_tap_is_dropped_only_after_a_message_came_through_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """A viewer that comes and goes before step 0 must not make the view drop a tap the plant or
    the controller still waits for at its start: a tap goes only once a message came through it
    and no viewer has wanted it for TAP_LINGER; it comes back with a viewer; keep_taps and the
    verdict keep theirs."""
    view_node = pytest.importorskip("suspension_view.view_node")
    clock = [100.0]
    monkeypatch.setattr(view_node.time, "monotonic", lambda: clock[0])
    logged: list[str] = []
    watched: set[str] = set()
    node = object.__new__(view_node.ViewNode)
    node.tap_node = _FakeTapNode()
    node.server = type("Server", (), {"subscribed": lambda _s, topic: topic in watched,
                                      "log": lambda _s, *a: None, "sync_time": lambda _s: None})()
    node.get_logger = lambda: type("Log", (), {"info": lambda _s, m: logged.append(m)})()
    node.grid, node.keep_taps = SimTimeGrid(100.0, 20.0), False
    node.read = {"/plant/state": 0, "/rig/verdict": 0}
    node.taps = {"/plant/state": view_node._Tap("/plant/state/sampled", None, None, False),
                 "/rig/verdict": view_node._Tap("/rig/verdict", None, None, False)}
    for tap in node.taps.values():
        node._open(tap)
    queue = node.tap_node.queues["/plant/state/sampled"]

    watched.add("/plant/state")
    node.poll()  # a viewer before step 0: nothing flows yet
    watched.clear()
    node.poll()  # the viewer left
    clock[0] += 10.0
    node.poll()
    assert "/plant/state/sampled" in node.tap_node.open, "no message came through it: the run has not started"
    queue.append((b"\x00\x01\x00\x00", {"source_timestamp": 0}))  # step 0
    clock[0] += 0.02
    node.poll()  # the run has started, and no viewer for 10 s
    assert "/plant/state/sampled" not in node.tap_node.open
    assert logged[-1].startswith("no viewer on /plant/state")
    assert "/rig/verdict" in node.tap_node.open, "the verdict is always read"
    watched.add("/plant/state")
    node.poll()
    assert "/plant/state/sampled" in node.tap_node.open and "again" in logged[-1]
    node.tap_node.queues["/plant/state/sampled"].append((b"\x00\x01\x00\x00", {"source_timestamp": 0}))
    node.poll()
    watched.clear()
    node.poll()  # the viewer left
    clock[0] += 0.5 * view_node.TAP_LINGER
    node.poll()
    assert "/plant/state/sampled" in node.tap_node.open, "within TAP_LINGER of the viewer leaving"
    clock[0] += view_node.TAP_LINGER
    node.poll()
    assert "/plant/state/sampled" not in node.tap_node.open
    watched.add("/plant/state")
    node.poll()
    node.keep_taps = True
    watched.clear()
    clock[0] += 60.0
    node.poll()
    node.poll()
    assert "/plant/state/sampled" in node.tap_node.open, "keep_taps keeps it"


def test_the_view_node_s_server_stop_is_bounded_when_a_client_never_closes(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    view_node = pytest.importorskip("suspension_view.view_node")
    monkeypatch.setattr(view_node, "SERVER_STOP_TIMEOUT", 0.2)
    released = threading.Event()

    class StuckServer:
        def close(self) -> None:  # the SDK's stop waiting for a client that never answers
            released.wait(30.0)

    class Stand:
        server = StuckServer()

    started = time.monotonic()
    view_node.ViewNode._stop_server(Stand())  # type: ignore[arg-type]
    waited = time.monotonic() - started
    released.set()
    assert waited < 30.0  # bounded by SERVER_STOP_TIMEOUT, not by the client
    assert "did not stop within 0.2 s" in capsys.readouterr().err
