"""Issue 9's fault list on the real node graph: the same fault functions `rig faults` runs.

Each test injects one fault into a real graph (separate processes over Fast DDS on this machine,
the test's own ROS_DOMAIN_ID), then asserts the rig's promise for it: every check of the row
(safe state, complete or repairable bag read by rosbags, honest verdict and exit code), the
figures behind them, and that no process the fault started is left and no temporary directory of
it remains. Select them with ``-m ros -k fault`` or one by name (``-k road_killed``).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from suspension_rig.faults import FAULTS, ORDERLY_STOP_WITHIN, Check, FaultRow, FaultSettings, markdown
from suspension_rig.faults.bag_reading import contiguous_from_zero
from suspension_rig.faults.processes import alive

ros = pytest.mark.ros  # the fault tests start real graphs; the checks of the helpers below do not

DURATION = 1.0  # [s] at 1 kHz lockstep: the bump starts at 0.5 s, the faults strike at 0.51 s
OWN_TEMP_PREFIXES = ("rig-faults-", "rig-faults_", "rig-probe-")  # the fault's dir, launcher and probe dirs


def _temp_entries() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).iterdir() if p.name.startswith(OWN_TEMP_PREFIXES)}


@pytest.fixture
def settings(ros_domain_id: int) -> Iterator[FaultSettings]:
    before = _temp_entries()
    # orphans: the watchdog's mechanism (gone on their own, not after a minute),
    # not the 2 s figure, which `rig faults` checks and docs/reliability.md reports
    yield FaultSettings(duration=DURATION, domain_id=ros_domain_id, orphans_gone_within=10.0)
    stray = sorted(_temp_entries() - before)
    assert not stray, f"temporary directories left by the fault: {stray}"


def run_fault(name: str, settings: FaultSettings) -> FaultRow:
    row = FAULTS[name].run(settings)
    report = markdown([row])
    assert not row.error, report
    failed = [f"{c.what}: {c.detail}" for c in row.failed_checks()]
    assert not failed, "promise not kept:\n" + "\n".join(failed) + "\n" + report
    assert row.passed and row.checks
    assert row.pids, "the fault started no process"
    left = [f"{name} {pid}" for name, pid in row.pids.items() if alive(pid, None)]
    assert not left, f"rig processes left running: {left}"
    return row


@ros
def test_fault_road_killed_mid_bump_holds_the_road_and_is_invalid(settings: FaultSettings) -> None:
    row = run_fault("road_killed", settings)
    v = row.values
    assert 0.5 <= v["kill_t"] < 0.75  # mid-bump
    assert v["held_spread"] == 0.0 and v["held_states"] > 100  # held, never extrapolated
    assert 0.0 < v["held_road"] <= 0.08  # a height on the bump (2 a = 8 cm), not a ramp to -1.78 m
    assert v["plant_exit"] == 6 and v["launcher_failed"] and v["valid"] is False
    assert v["bag_readable"] and v["bag_states_contiguous"] and v["bag_last_state"] == round(DURATION * 1000)
    assert v["bag_verdict"] == "invalid" and "road" in v["bag_verdict_reasons"]
    assert set(row.pids) >= {"road_node", "plant_node", "controller_node", "recorder"}


@ros
def test_fault_controller_killed_falls_back_to_zero_within_command_timeout(settings: FaultSettings) -> None:
    row = run_fault("controller_killed", settings)
    v = row.values
    # The plant had stepped past t = 0.51 s in lockstep when the kill came, so it had every command
    # up to step 500. The bag may hold fewer: a command still queued for the recorder when its
    # writer died cannot be re-sent by DDS (seen once under load: the last one recorded was 411).
    assert v["first_fallback_step"] >= 500
    assert v["first_fallback_step"] > v["last_command_step"]
    assert 0.0 <= v["latency_s"] <= v["command_timeout"] + 0.5
    assert v["fallback_steps"] == round(DURATION * 1000) - v["first_fallback_step"]
    assert v["plant_exit"] != 0 and "controller_node exited with code -9" in v["message"]
    assert v["bag_states_contiguous"] and v["bag_last_state"] == round(DURATION * 1000)


@ros
def test_fault_plant_killed_the_launcher_fails_and_stops_the_others(settings: FaultSettings) -> None:
    row = run_fault("plant_killed", settings)
    v = row.values
    assert v["left_after_return"] == []
    assert "plant_node exited with code -9" in v["message"]
    assert v["bag_readable"] and v["bag_states_contiguous"] and v["bag_last_state"] >= 500


@ros
def test_fault_recorder_killed_rig_repair_makes_the_bag_readable(settings: FaultSettings) -> None:
    row = run_fault("recorder_killed", settings)
    v = row.values
    assert v["metadata_before_repair"] is False  # the recorder could not finish it
    assert v["repair_exit"] == 0 and v["bag_readable"] and v["bag_states_contiguous"]
    assert v["bag_last_state"] >= 0
    assert "recorder exited with code -9" in v["message"]
    assert v["plant_steps"] == round(DURATION * 1000)  # the plant ran on without its recorder


@ros
def test_fault_launcher_sigkill_its_nodes_stop_and_the_bag_is_finalised(settings: FaultSettings) -> None:
    row = run_fault("launcher_sigkill", settings)
    v = row.values
    assert set(v["gone_after"]) == {"road_node", "controller_node", "recorder", "plant_node"}
    # the watchdog's mechanism, within the settings' bound (10 s): the promised 2 s is a timing on a
    # quiet machine, checked by `rig faults` (2.47 s was seen here with the suite running beside it)
    assert max(v["gone_after"].values()) <= settings.orphans_gone_within
    assert v["launcher_exit"] == -9
    assert v["metadata_present"] and v["bag_readable"] and v["bag_states_contiguous"]


@ros
def test_fault_launcher_sigterm_stops_the_rig_in_order_and_exits_non_zero(settings: FaultSettings) -> None:
    row = run_fault("launcher_sigterm", settings)
    v = row.values
    # the launcher lives on to stop the rig in order (recorder last), each node flushing first
    assert max(v["gone_after"].values()) <= ORDERLY_STOP_WITHIN
    assert v["launcher_exit"] not in (0, None)
    assert v["metadata_present"] and v["bag_readable"] and v["bag_verdict"] == "invalid"


@ros
def test_fault_second_launcher_is_refused_before_starting_anything(settings: FaultSettings) -> None:
    row = run_fault("second_launcher", settings)
    v = row.values
    assert v["second_exit"] != 0 and v["second_started"] == 0
    assert len(v["second_errors"]) == 1 and "in use" in v["second_errors"][0]
    assert v["first_valid"] is True and v["first_plant_exit"] == 0


@ros
def test_fault_busy_domain_a_launcher_is_refused_by_a_hand_started_rig(settings: FaultSettings) -> None:
    row = run_fault("busy_domain", settings)
    v = row.values
    assert v["refused"] and v["started_nodes"] == 0 and "in use" in v["message"]


@ros
def test_fault_two_rigs_by_hand_see_foreign_traffic_and_nothing_succeeds(settings: FaultSettings) -> None:
    row = run_fault("two_rigs_by_hand", settings)
    v = row.values
    assert v["foreign"] and all(v["exit_codes"][n] == 5 for n in v["foreign"])
    # at most one rig may finish, and only one none of whose nodes met the other's traffic
    assert len(v["valid_rigs"]) <= 1
    for rig in v["valid_rigs"]:
        assert v["exit_codes"][f"{rig} plant_node"] == 0
        assert not [n for n in v["said_foreign"] if n.startswith(f"{rig} ")]
    assert not row.failed_checks(), [c.detail for c in row.failed_checks()]


@ros
def test_fault_late_commands_make_a_realtime_run_invalid(settings: FaultSettings) -> None:
    row = run_fault("late_commands", settings)
    v = row.values
    assert v["late_share"] > 0.5 and v["valid"] is False and v["plant_exit"] == 6
    assert not v["diverged"] and v["max_abs_travel"] <= 0.08
    assert v["commands_after_trip"] == 0  # the cut-off controller went silent


@ros
def test_fault_second_commander_never_reaches_the_integrator(settings: FaultSettings) -> None:
    row = run_fault("second_commander", settings)
    v = row.values
    assert v["sent"] > 0 and v["refused"] > 0  # it published mid-run, and the plant counted it
    assert v["plant_exit"] == 5 and v["valid"] is False
    assert v["wrong_states"] == 0 and v["first_cut_state"] is not None
    assert "intruder" in row.pids  # the outsider was a process of its own


@ros
def test_fault_second_road_never_reaches_the_integrator(settings: FaultSettings) -> None:
    row = run_fault("second_road", settings)
    v = row.values
    assert v["sent"] > 0 and v["refused"] > 0 and v["plant_exit"] == 5 and v["valid"] is False
    assert v["road_cut_off_at"] is not None and v["held_heights"] == 1


@ros
def test_fault_absurd_gain_is_refused_at_set_time(settings: FaultSettings) -> None:
    row = run_fault("absurd_gain", settings)
    results = row.values["results"]
    for name in ("ii.p1", "backstepping.c1", "adaptive_backstepping.adaptation_gain"):
        assert results[name]["successful"] is False and "must be <=" in results[name]["reason"]
    assert results["ii.p1"]["after"] == 300.0  # rig_1khz's p1, unchanged
    assert results["ii.c1"]["successful"] is True and results["ii.c1"]["after"] == 60.0


@ros
def test_fault_hold_fallback_holds_at_most_hold_timeout_then_zero(settings: FaultSettings) -> None:
    row = run_fault("hold_fallback", settings)
    v = row.values
    assert 0 < v["held_steps"] <= v["hold_steps"] == 5  # hold_timeout 5 ms at 1 kHz
    assert v["last_valid"] != 0.0 and math.isfinite(v["last_valid"])
    assert v["zero_steps"] == round(DURATION * 1000) - v["first_fallback_step"] - v["held_steps"]


@ros
def test_fault_nan_command_is_replaced_for_its_step_and_judged(settings: FaultSettings) -> None:
    row = run_fault("nan_command", settings)
    v = row.values
    assert v["fallback_steps"] == [v["nan_step"]] and v["rejected"] == 1
    assert v["strict_valid"] is False and v["strict_exit"] == 6
    assert v["allowed_valid"] is True and v["allowed_exit"] == 0


def test_settings_reject_durations_the_faults_cannot_use() -> None:
    from suspension_rig.cli import RigError

    with pytest.raises(RigError, match="duration"):
        FaultSettings(duration=0.3)
    with pytest.raises(RigError, match="domain_id"):
        FaultSettings(domain_id=300)


def test_repeated_steps_are_no_gap_but_a_missing_one_is() -> None:
    assert contiguous_from_zero([0, 1, 1, 2, 3]) == (True, 3)  # a re-sent state
    assert contiguous_from_zero([0, 1, 3]) == (False, 3)
    assert contiguous_from_zero([1, 2]) == (False, 2)  # step 0 lost
    assert contiguous_from_zero([]) == (True, -1)


def test_a_row_passes_only_if_every_check_does_and_the_table_names_the_failures() -> None:
    checks = [Check("kept", True), Check("broken", False, "seen 3")]
    row = FaultRow("x", "a fault", "a promise", checks=checks)
    assert not row.passed
    table = markdown([row])
    assert "FAIL: broken (seen 3)" in table and "kept" not in table.split("FAIL:")[1]
    assert FaultRow("y", "t", "p", checks=[Check("kept", True)]).passed
    assert not FaultRow("z", "t", "p").passed  # nothing checked is no pass


def test_rig_faults_bad_input_is_one_line_and_exit_2() -> None:
    for args in (["--only", "nosuch"], ["--duration", "0.1"], ["--domain-id", "999"]):
        done = subprocess.run([sys.executable, "-m", "suspension_rig.cli", "faults", *args],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, (args, done.stderr)
        assert len(done.stderr.strip().splitlines()) == 1 and "error" in done.stderr, (args, done.stderr)
    listed = subprocess.run([sys.executable, "-m", "suspension_rig.cli", "faults", "--list"],
                            capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0
    assert [line.split()[0] for line in listed.stdout.splitlines()] == list(FAULTS)


needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="mounts a file system of its own: needs root")


@ros
def test_fault_recorder_under_load_a_bag_is_complete_or_the_run_says_what_it_lacks(
        settings: FaultSettings) -> None:
    row = run_fault("recorder_under_load", settings)
    v = row.values
    sent = v["sent_and_recorded"]
    assert sent["/plant/state"][0] >= round(DURATION * 1000)  # the plant said it sent every state
    if v["short_topics"]:
        assert v["valid"] is False  # and run_fault checked the reasons name each short topic
    else:
        assert all(held >= count for count, held in sent.values())


@ros
@needs_root
def test_fault_disk_full_is_one_line_an_orderly_stop_and_repairs_elsewhere(settings: FaultSettings) -> None:
    row = run_fault("disk_full", settings)
    v = row.values
    assert "No space left on device" in v["launcher_message"] and v["verdict_valid"] is False
    assert v["repair_out_exit"] == 0 and v["repaired_contiguous"] and v["repaired_last_state"] >= 0


@ros
@needs_root
def test_fault_read_only_destination_is_one_line_an_orderly_stop_and_repairs_elsewhere(
        settings: FaultSettings) -> None:
    row = run_fault("read_only_destination", settings)
    v = row.values
    assert "Read-only file system" in v["launcher_message"] and v["verdict_valid"] is False
    assert v["repair_out_exit"] == 0 and v["repaired_contiguous"] and v["repaired_last_state"] >= 0
