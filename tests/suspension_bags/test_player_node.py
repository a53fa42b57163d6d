"""The player node with real processes: record -> replay -> record again gives the same bag."""

from __future__ import annotations

from pathlib import Path

import pytest

from bag_fixtures import published_count, run_publisher, with_pythonpath
from ros_env import python_module, ros_args
from suspension_bags.reader import BagReader

pytestmark = pytest.mark.ros

COUNT = 1000


def start(ros_processes, name: str, module: str, ready: str, **params) -> None:
    ros_processes.env = with_pythonpath(ros_processes.env)
    ros_processes.start(name, python_module(module, *ros_args(params)))
    ros_processes.wait_for_output(name, ready, timeout=30)


def messages_by_topic(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    with BagReader(bag) as reader:
        for m in reader.messages():
            out.setdefault(m.topic, []).append((m.log_time, m.data))
    return out


def test_round_trip_through_the_player_reproduces_the_bag(ros_processes, tmp_path: Path) -> None:
    first, second = tmp_path / "first", tmp_path / "second"
    start(
        ros_processes,
        "recorder1",
        "suspension_bags.recorder_node",
        "recorder ready",
        output=str(first),
        use_sim_time=True,
    )
    sent = published_count(run_publisher(ros_processes.env, "--count", str(COUNT), "--rate", "1000", "--sim"))
    assert ros_processes.stop("recorder1") == 0

    start(
        ros_processes,
        "recorder2",
        "suspension_bags.recorder_node",
        "recorder ready",
        output=str(second),
        use_sim_time=True,
        topics=["/clock", "/test/header", "/test/array"],
    )
    start(
        ros_processes,
        "player",
        "suspension_bags.player_node",
        "player ready",
        bag=str(first),
        clock=True,
        wait_for_subscribers=1,
    )
    assert ros_processes.wait("player", timeout=60) == 0
    assert f"published {sent - COUNT} messages" in ros_processes.output("player")  # /clock is regenerated
    assert ros_processes.stop("recorder2") == 0

    a, b = messages_by_topic(first), messages_by_topic(second)
    assert set(a) == set(b) == {"/clock", "/test/header", "/test/array"}
    for topic in a:
        assert [data for _t, data in b[topic]] == [data for _t, data in a[topic]], topic
    # stamped topics are logged at their sim stamps: identical timing, same merged order
    for topic in ("/clock", "/test/header"):
        assert [t for t, _d in b[topic]] == [t for t, _d in a[topic]], topic
    with BagReader(first) as ra, BagReader(second) as rb:
        order_a = [(m.log_time, m.data) for m in ra.messages(["/clock", "/test/header"])]
        order_b = [(m.log_time, m.data) for m in rb.messages(["/clock", "/test/header"])]
    assert sorted(order_a) == sorted(order_b) and len(order_a) == 2 * COUNT


def test_topic_selection_remap_and_rate(ros_processes, tmp_path: Path) -> None:
    source, replayed = tmp_path / "source", tmp_path / "replayed"
    start(ros_processes, "recorder1", "suspension_bags.recorder_node", "recorder ready", output=str(source))
    run_publisher(ros_processes.env, "--count", "300", "--rate", "1000")
    assert ros_processes.stop("recorder1") == 0

    start(
        ros_processes,
        "recorder2",
        "suspension_bags.recorder_node",
        "recorder ready",
        output=str(replayed),
        topics=["/again/header"],
    )
    start(
        ros_processes,
        "player",
        "suspension_bags.player_node",
        "player ready",
        bag=str(source),
        topics=["/test/header"],
        remap=["/test/header:=/again/header"],
        rate=3.0,
        wait_for_subscribers=1,
    )
    assert ros_processes.wait("player", timeout=60) == 0
    assert ros_processes.stop("recorder2") == 0
    got = messages_by_topic(replayed)
    assert list(got) == ["/again/header"]
    assert [d for _t, d in got["/again/header"]] == [d for _t, d in messages_by_topic(source)["/test/header"]]


def test_player_rejects_unknown_topic(ros_processes, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    start(ros_processes, "recorder", "suspension_bags.recorder_node", "recorder ready", output=str(bag))
    run_publisher(ros_processes.env, "--count", "10", "--rate", "1000")
    assert ros_processes.stop("recorder") == 0
    ros_processes.start(
        "player",
        python_module("suspension_bags.player_node", *ros_args({"bag": str(bag), "topics": ["/nope"]})),
    )
    assert ros_processes.wait("player", timeout=30) == 2
    assert "has no topic /nope" in ros_processes.output("player")


@pytest.mark.parametrize(
    ("params", "reason"),
    [
        ({}, "parameter bag (a bag directory or .mcap file) is required"),
        ({"bag": "BAG", "rate": 0.0}, "rate must be > 0, got 0.0"),
        ({"bag": "BAG", "remap": ["/header=/x"]}, "is not of the form /from:=/to"),
        ({"bag": "MISSING"}, "MISSING"),
    ],
)
def test_an_invalid_parameter_is_refused_with_its_reason(
    ros_processes, tmp_path: Path, params: dict, reason: str
) -> None:
    from bag_fixtures import write_test_bag

    write_test_bag(tmp_path / "bag", n=5)
    where = {"BAG": str(tmp_path / "bag"), "MISSING": str(tmp_path / "MISSING")}
    params = {name: where.get(value, value) if isinstance(value, str) else value
              for name, value in params.items()}
    ros_processes.env = with_pythonpath(ros_processes.env)
    ros_processes.start("player", python_module("suspension_bags.player_node", *ros_args(params)))
    assert ros_processes.wait("player", timeout=60) == 2
    output = ros_processes.output("player")
    assert reason in output and "Traceback" not in output, output
