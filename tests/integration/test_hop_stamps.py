"""Hop stamps of the critical path, recorded by real nodes in separate processes over real DDS.

The plant, controller and road run as processes; the plant writes the stamps it kept
(``hop_trace_file``) and its summary carries their breakdown. Checked: the stamps are there, on one
clock and in the order of the path (the plant publishes state k, the controller takes it, its law
is done, it publishes, the plant takes the command), every decided step is counted, and the late
steps are the plant's late commands. No timing assertions: where the time goes is the benchmark's.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from quarter_car_plant.plant_node_parameters import PLANT_NODE_PARAMETERS
from rig_runtime.hop_trace import HOPS, breakdown, records_from_json

pytestmark = pytest.mark.ros

STEPS = 300
PLANT_NODE_DEFAULTS = {spec.name: spec.default for spec in PLANT_NODE_PARAMETERS}


def run(ros_domain_id: int, tmp_path: Path, overrides: dict[str, Any],
        tuning: dict[str, str] | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    from suspension_rig.launcher import run_scenario

    trace = tmp_path / "hops.json"
    base = {"rate_hz": 1000.0, "duration": STEPS / 1000.0, "road_node.profile": "flat",
            "controller_node.gain_set": "rig_1khz", "controller_node.compensation": "none",
            "plant_node.verdict.max_late_share": 1.0, "plant_node.trip.late_share": 1.0,
            "plant_node.road_timeout": 1.0, "plant_node.hop_trace_file": str(trace)}
    result = run_scenario("realtime_1khz_demo", domain_id=ros_domain_id, log_dir=tmp_path / "logs",
                          overrides={**base, **overrides}, process_tuning=tuning)
    assert result.summary["status"] == "done" and result.summary["step"] == STEPS
    return result.summary, json.loads(trace.read_text())


def assert_ordered(records: list[Any]) -> None:
    for r in records:
        stamps = r.stamps()
        assert all(s > 0 for s in stamps), r
        assert list(stamps) == sorted(stamps), r  # scheduled <= sent <= taken <= done <= sent <= taken


# the loop waiting in the executor (the default) and in a reused wait set (wait=set)
@pytest.mark.parametrize("wait", ["executor", "wait=set"])
def test_realtime_pipelined_stamps_every_hop_in_order(ros_domain_id: int, tmp_path: Path, wait: str) -> None:
    tuning = None if wait == "executor" else {"plant_node": wait, "controller_node": wait}
    summary, trace = run(ros_domain_id, tmp_path, {"plant_node.mode": "realtime",
                                                    "plant_node.timing": "pipelined",
                                                    "plant_node.pipeline_steps": 1}, tuning)
    assert summary["process_tuning"] == ("default" if tuning is None else "wait=set")
    assert trace["clock"] == "CLOCK_MONOTONIC" and trace["pipeline_steps"] == 1
    records = records_from_json(trace["records"])
    closed = trace["closed"]
    # steps 1..STEPS-1 each decide about the command of the state before: STEPS - 1 decisions
    assert closed["late"] + closed["on_time"] == STEPS - 1
    assert closed["late"] == summary["late_commands"]
    late = [r for r in records if r.late]
    assert len(late) == closed["late"]  # every late step is kept
    assert len(records) - len(late) >= 1  # and a sample of the on-time ones
    assert_ordered([r for r in records if r.command_taken])
    # steps 0..clock_lead_in are handshakes (unpaced): their states' commands are on time, with no
    # deadline; the clock starts after them
    lead_in = PLANT_NODE_DEFAULTS["clock_lead_in"]
    assert 0 < lead_in < STEPS - 10
    handshakes = [r for r in records if r.step < lead_in]
    assert handshakes and not any(r.late for r in handshakes)
    assert all(r.scheduled == r.state_sent and r.deadline == 0 for r in handshakes)
    if summary["overruns"] == 0:  # (a restarted schedule moves the deadlines after it)
        for r in records:  # the deadline of state j's command is step j + 1's start: one period later
            if r.step > lead_in:  # (state lead_in went out unpaced, its answer is due on the clock)
                assert abs(r.deadline - r.scheduled - 1_000_000) <= 2, r
    for r in late:  # late: not in when the plant looked, at or after the deadline
        assert not r.command_taken or r.command_taken > r.deadline, r
    b = summary["hop_breakdown"]
    assert b["closed"] == closed and b["hops"] == list(HOPS)
    assert b["late"]["records"] == len(late)
    assert sum(b["late_cause"].values()) == len(late)


def test_late_commands_keep_their_own_stamps(ros_domain_id: int, tmp_path: Path) -> None:
    # same_period with a deadline of 10 us: no round trip through DDS is that fast, so every
    # command is late, and each late command's stamps still reach its record after the decision
    summary, trace = run(ros_domain_id, tmp_path, {"plant_node.mode": "realtime",
                                                    "plant_node.timing": "same_period",
                                                    "plant_node.deadline_fraction": 0.01})
    records = records_from_json(trace["records"])
    late = [r for r in records if r.late]
    assert summary["late_commands"] >= STEPS // 2
    assert trace["closed"]["late"] == summary["late_commands"]
    answered = [r for r in late if r.command_taken]
    assert answered, "late commands arrived after their deadline and were stamped"
    assert_ordered(answered)
    assert all(r.command_taken > r.deadline for r in answered)
    b = breakdown(records)
    assert b["late"]["hops"]["round_trip"]["n"] == len(answered)


def test_lockstep_records_are_on_time_and_ordered(ros_domain_id: int, tmp_path: Path) -> None:
    summary, trace = run(ros_domain_id, tmp_path, {"plant_node.mode": "lockstep",
                                                    "plant_node.timing": "same_period"})
    records = records_from_json(trace["records"])
    assert trace["closed"] == {"late": 0, "on_time": STEPS}
    assert records and not any(r.late for r in records)
    assert_ordered(records)
    assert all(r.scheduled == r.state_sent and r.deadline == 0 for r in records)


def test_a_tripped_run_counts_its_late_share_before_the_cut_off_and_stamps_nothing_after(
        ros_domain_id: int, tmp_path: Path) -> None:
    # every command late (a 10 us deadline) and the trip on: it cuts the controller off once its
    # window of 20 steps is full; from then on nothing is answered and nothing is stamped
    from suspension_rig.launcher import GraphRunError, run_scenario

    trace = tmp_path / "hops.json"
    overrides = {"rate_hz": 1000.0, "duration": STEPS / 1000.0, "road_node.profile": "flat",
                 "controller_node.gain_set": "rig_1khz", "controller_node.compensation": "none",
                 "plant_node.mode": "realtime", "plant_node.timing": "same_period",
                 "plant_node.deadline_fraction": 0.01, "plant_node.trip.window": 0.02,
                 "plant_node.road_timeout": 1.0, "plant_node.hop_trace_file": str(trace)}
    with pytest.raises(GraphRunError) as failed:
        run_scenario("realtime_1khz_demo", domain_id=ros_domain_id, log_dir=tmp_path / "logs",
                     overrides=overrides)
    summary = failed.value.result.summary
    tripped_at = summary["tripped_at"]
    assert tripped_at is not None and 19 <= tripped_at < STEPS  # steps 0..19 fill the window
    assert summary["steps_before_cut_off"] == tripped_at  # steps 0 .. tripped_at - 1
    assert 0 < summary["late_before_cut_off"] <= tripped_at
    # over the run the steps after the trip count late too
    assert summary["late_commands"] >= summary["late_before_cut_off"] + (STEPS - tripped_at) - 2
    records = records_from_json(json.loads(trace.read_text())["records"])
    assert records and max(r.step for r in records) <= tripped_at
