"""What a complete bag must hold when a publisher says nothing at its exit (an external controller):
the plant's ``RIG heard`` record stands in, and a bag short of it makes the run invalid."""

from __future__ import annotations

import json
from pathlib import Path

from bag_fixtures import HEADER, header_message
from rig_runtime.node_parameters import HEARD_MARK, SENT_MARK
from rig_runtime.ros_runtime import HeardCount
from suspension_bags.completeness import SentTopic
from suspension_bags.definitions import type_description_hash
from suspension_bags.metadata import TopicInfo
from suspension_bags.qos import QosProfile
from suspension_bags.writer import BagWriter
from suspension_rig.recorder_stop import check_bag_complete, sent_by_nodes
from suspension_rig.run_plan import BagPlan
from suspension_rig.run_result import GraphRunResult, NodeOutcome

COMMAND, STATE = "/controller/command", "/plant/state"
MS = 1_000_000


def _result(tmp_path: Path, logs: dict[str, str]) -> GraphRunResult:
    result = GraphRunResult(scenario="s", controller="external", mode="lockstep", domain_id=1,
                            params_file=tmp_path / "p.yaml", log_dir=tmp_path, record_dir=None)
    for name, text in logs.items():
        log = tmp_path / f"{name}.log"
        log.write_text(text)
        result.nodes[name] = NodeOutcome(name=name, module=name, pid=1, log=log)
    return result


def _line(mark: str, record: dict[str, dict[str, int | None]]) -> str:
    return f"some output\n{mark} {json.dumps(record)}\nmore output\n"


def test_the_commands_the_plant_heard_stand_in_for_an_external_controller(tmp_path: Path) -> None:
    plant = (_line(SENT_MARK, {STATE: {"count": 801, "first_ns": 0, "last_ns": 800 * MS}})
             + _line(HEARD_MARK, {COMMAND: {"count": 800, "first_ns": 0, "last_ns": 799 * MS}}))
    sent = sent_by_nodes(_result(tmp_path, {"plant_node": plant}), frozenset())
    assert sent == {STATE: SentTopic(801, 0, 800 * MS), COMMAND: SentTopic(800, 0, 799 * MS)}


def test_a_controller_that_says_what_it_sent_is_counted_not_what_the_plant_heard(tmp_path: Path) -> None:
    plant = _line(HEARD_MARK, {COMMAND: {"count": 700, "first_ns": 0, "last_ns": 699 * MS}})
    controller = _line(SENT_MARK, {COMMAND: {"count": 801, "first_ns": 0, "last_ns": 800 * MS}})
    sent = sent_by_nodes(_result(tmp_path, {"plant_node": plant, "controller_node": controller}), frozenset())
    assert sent[COMMAND] == SentTopic(801, 0, 800 * MS)


def test_the_recorders_own_lines_and_left_out_topics_count_for_nothing(tmp_path: Path) -> None:
    heard = _line(HEARD_MARK, {COMMAND: {"count": 5, "first_ns": 0, "last_ns": 4 * MS}})
    assert sent_by_nodes(_result(tmp_path, {"recorder": heard}), frozenset()) == {}
    assert sent_by_nodes(_result(tmp_path, {"plant_node": heard}), frozenset({COMMAND})) == {}


def test_a_bag_without_the_first_commands_the_plant_heard_fails_naming_the_steps(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    with BagWriter(bag) as writer:  # the recorder started hearing the controller at step 71
        writer.add_topic(TopicInfo(COMMAND, HEADER, [QosProfile()], type_description_hash(HEADER)))
        for k in range(71, 100):
            writer.write(COMMAND, k * MS, header_message(k))
    plant = _line(HEARD_MARK, {COMMAND: {"count": 100, "first_ns": 0, "last_ns": 99 * MS}})
    result = _result(tmp_path, {"plant_node": plant})
    result.record_dir = bag
    check_bag_complete(result, BagPlan(bag, 1000.0, frozenset()))
    assert result.failures == [f"bag incomplete: {COMMAND}: 71 of 100 messages missing "
                               "(none recorded in steps 0-70)"]


def test_heard_counts_only_while_hearing_with_the_stamps_it_saw() -> None:
    class Stamp:
        def __init__(self, ns: int) -> None:
            self.sec, self.nanosec = divmod(ns, 1_000_000_000)

    class Msg:
        def __init__(self, ns: int) -> None:
            self.header = type("H", (), {"stamp": Stamp(ns)})()

    heard = HeardCount()
    heard.take(Msg(5 * MS))  # before the run: not the bag's business
    heard.hearing = True
    for k in (3, 1, 2):  # a lockstep plant's re-sent state answered twice comes out of order
        heard.take(Msg(k * MS))
    assert heard.record() == {"count": 3, "first_ns": 1 * MS, "last_ns": 3 * MS}
