"""The recorder's end of a run: it catches up before its SIGINT, then its closed bag is checked.

Every node says at its exit what it sent per topic (``RIG sent``), and the plant what it took of
a topic whose publisher may say nothing (``RIG heard``: an external controller's commands); before
the recorder's SIGINT
the launcher waits while the recorder's counts (``RIG received``) still grow until it has them
all (``wait_for_recorder``), then checks the closed bag against them: a bag short of messages
makes the run invalid, naming the topics and step ranges (``check_bag_complete``). The verdict
goes into the bag's metadata.yaml (``record_verdict``). A recorder that could not write its bag
says so in one line (``recorder_write_error``).
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path
from typing import Callable

from rig_runtime.node_parameters import HEARD_MARK, declared_sent
from suspension_bags.completeness import SentTopic, incomplete_topics, merge_sent, recorded_stamps
from suspension_bags.recorder_node_parameters import RECEIVED_MARK, WRITE_ERROR_MARK
from suspension_rig.graph_nodes import RECORDER_NODE
from suspension_rig.run_plan import BagPlan, recorded_topics_left_out
from suspension_rig.run_result import GraphRunResult

Progress = Callable[[str], None]
POLL_PERIOD = 0.05  # [s]
# [s] after the other nodes stopped, for the recorder to take every message they said they sent
# before it is stopped: given up when its counts have not grown for RECORDER_STALL, or after
# RECORDER_CATCH_UP_LIMIT in all (a bag still short of messages is then invalid, naming them)
RECORDER_STALL = 3.0
RECORDER_CATCH_UP_LIMIT = 60.0


def recorder_write_error(log: Path) -> str:
    """The recorder's one line for a write that failed (``WRITE_ERROR_MARK``), "" if none."""
    try:
        text = log.read_text(errors="replace")
    except OSError:
        return ""
    for line in text.splitlines():
        if line.startswith(WRITE_ERROR_MARK + " "):
            try:
                return str(json.loads(line[len(WRITE_ERROR_MARK) + 1:]).get("error", ""))
            except (ValueError, AttributeError):
                return line[len(WRITE_ERROR_MARK) + 1:].strip()
    return ""


def _recorder_received(log: Path) -> dict[str, int]:
    """The recorder's latest ``RIG received`` counts per topic (empty before its first)."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return {}
    for line in reversed(lines):
        if line.startswith(RECEIVED_MARK + " "):
            try:
                record = json.loads(line[len(RECEIVED_MARK) + 1:])
            except ValueError:
                continue
            return {str(k): int(v) for k, v in record.items()} if isinstance(record, dict) else {}
    return {}


def sent_by_nodes(result: GraphRunResult, left_out: frozenset[str] | None = None) -> dict[str, SentTopic]:
    """topic -> what the run's nodes (not the recorder) said at their exit they sent on it, for
    the topics the recorder records (all but ``left_out``, default the recorder's ``exclude``).
    A node that did not say (killed) adds nothing. A topic no node sent on (an external
    controller's commands) counts what a node heard on it during the run (``HEARD_MARK``, the
    most any one node heard): the bag must hold at least that."""
    records: list[dict[str, SentTopic]] = []
    heard_records: list[dict[str, SentTopic]] = []
    for name, outcome in result.nodes.items():
        if name == RECORDER_NODE:
            continue
        try:
            text = outcome.log.read_text(errors="replace")
        except OSError:
            continue
        for mark, into in ((None, records), (HEARD_MARK, heard_records)):
            said = declared_sent(text) if mark is None else declared_sent(text, mark)
            if said:
                into.append({topic: SentTopic.from_record(entry) for topic, entry in said.items()})
    sent = merge_sent(records)
    declared = set(sent)
    for heard in heard_records:
        for topic, taken in heard.items():
            if topic not in declared and taken.count > sent.get(topic, SentTopic(0)).count:
                sent[topic] = taken
    skipped = recorded_topics_left_out() if left_out is None else left_out
    return {topic: s for topic, s in sent.items() if topic not in skipped}


def wait_for_recorder(recorder: subprocess.Popen, result: GraphRunResult, say: Progress,
                      left_out: frozenset[str] | None = None) -> None:
    """Before the recorder's SIGINT: wait until it has received every message the other nodes
    said they sent, while its counts still grow (``RECORDER_STALL``), ``RECORDER_CATCH_UP_LIMIT``
    in all. A recorder that fell behind under load catches up here instead of being cut off."""
    expected = {topic: sent.count for topic, sent in sent_by_nodes(result, left_out).items()}
    if not expected:
        return
    log = result.nodes[RECORDER_NODE].log
    started = last_gain = time.monotonic()
    best = -1
    said = False
    while recorder.poll() is None:
        received = _recorder_received(log)
        behind = sum(max(0, count - received.get(topic, 0)) for topic, count in expected.items())
        if behind == 0:
            return
        total = sum(received.values())
        now = time.monotonic()
        if total > best:
            best, last_gain = total, now
        if not said:
            say(f"waiting for the recorder: {behind} messages sent and not yet received")
            said = True
        if now - last_gain > RECORDER_STALL or now - started > RECORDER_CATCH_UP_LIMIT:
            say(f"recorder still {behind} messages short after {now - started:.1f} s: stopping it")
            return
        time.sleep(POLL_PERIOD)


def check_bag_complete(result: GraphRunResult, bag_plan: BagPlan | None) -> None:
    """A closed bag that holds fewer messages than the nodes sent is a failure naming the topics
    and the step ranges missing (the verdict, metadata.yaml and the exit code then say invalid)."""
    bag = result.record_dir
    if bag_plan is None or bag is None or not (bag / "metadata.yaml").exists():
        return  # not closed: the recorder's failure says why
    sent = sent_by_nodes(result, bag_plan.left_out)
    if not sent:
        return
    from suspension_bags.errors import BagFormatError

    try:
        stamps = recorded_stamps(bag)
    except BagFormatError as exc:
        result.failures.append(f"the bag could not be checked for completeness: {exc}")
        return
    missing = incomplete_topics(sent, stamps, bag_plan.rate_hz)
    if missing:
        result.failures.append("bag incomplete: " + "; ".join(missing))


def record_verdict(result: GraphRunResult) -> None:
    """The run's verdict into its bag, once the recorder has closed it (a readable bag only)."""
    bag = result.record_dir
    if bag is None or not (bag / "metadata.yaml").exists():
        return
    from suspension_bags.errors import BagFormatError
    from suspension_bags.metadata import annotate_bag

    verdict = result.verdict
    try:
        annotate_bag(bag, {
            "rig.verdict": "valid" if verdict["valid"] else "invalid",
            "rig.verdict_reasons": json.dumps(verdict["reasons"]),
            "rig.run_id": result.run_id,
            **({"rig.controller": result.controller, "rig.controller_node": result.controller_node}
               if result.controller_node else {}),
        })
    except (OSError, BagFormatError) as exc:
        result.failures.append(f"could not write the verdict into {bag}/metadata.yaml: {exc}")
