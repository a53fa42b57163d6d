"""A controller from outside the project as the device under test (docs/controller_contract.md).

Real processes over DDS: the example package's skyhook_controller (or a deliberately broken
controller, tests/helpers/broken_controller.py) is started on the test's domain, then
`rig graph run --controller external` or `rig check-controller` runs against it. The bag is read
back with rosbags, an independent reader.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from bag_fixtures import with_pythonpath
from ros_env import RosProcesses, python_module

pytestmark = pytest.mark.ros

HELPERS = Path(__file__).resolve().parents[1] / "helpers"
EXAMPLE = "example_external_controller.skyhook_controller"
# loose on purpose: the deadline rule must tell a controller 20 periods late (it answers at most
# one state in 20) from one that answers in time on a machine shared with other work (seen here:
# 67 % of a quick controller's answers past 1 ms at a load average of 12 on 2 cores), not
# measure this machine
MAX_LATE_SHARE = "0.9"


def rig(*args: str) -> list[str]:
    return [sys.executable, "-m", "suspension_rig.cli", *args]


def rule_lines(output: str) -> dict[str, str]:
    return {m.group(2): m.group(0) for m in re.finditer(r"^(PASS|FAIL|SKIP) (\w+).*$", output, re.MULTILINE)}


def failed(output: str) -> set[str]:
    return {rule for rule, line in rule_lines(output).items() if line.startswith("FAIL")}


def test_external_controller_run_records_a_valid_bag_naming_it(
    ros_processes: RosProcesses, ros_env: dict[str, str], tmp_path: Path
) -> None:
    ros_processes.start("example", python_module(EXAMPLE))
    done = subprocess.run(
        rig("graph", "run", "paper_case1_nominal", "--controller", "external", "--domain-id",
            ros_env["ROS_DOMAIN_ID"], "--record", str(tmp_path / "bags"), "--set", "rate_hz=1000.0",
            "--set", "duration=0.8", "--set", "plant_node.substeps=10"),
        env=with_pythonpath(ros_env), capture_output=True, text=True, timeout=180,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "waiting up to 30 s for an external controller" in done.stderr
    assert "controller skyhook (node /skyhook_controller)" in done.stdout
    bag = tmp_path / "bags" / "paper_case1_nominal" / "external"
    custom = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert custom["rig.verdict"] == "valid"
    assert custom["rig.controller"] == "skyhook" and custom["rig.controller_node"] == "/skyhook_controller"

    typestore = get_typestore(Stores.ROS2_JAZZY)
    messages: dict[str, list] = {}
    with RosbagsReader(bag) as reader:
        for connection in reader.connections:
            if connection.msgtype.startswith("suspension_interfaces/"):
                typestore.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
        for connection, _t, raw in reader.messages():
            message = typestore.deserialize_cdr(raw, connection.msgtype)
            messages.setdefault(connection.topic, []).append(message)
    states, commands = messages["/plant/state"], messages["/controller/command"]
    # every step's state once at least (a lockstep plant re-sends a state whose answer is slow)
    assert sorted({s.step for s in states}) == list(range(801))
    answered = {c.state_step for c in commands}
    assert answered >= {s.step for s in states[:-1]}  # every state the plant integrated with
    assert {c.controller for c in commands} == {"skyhook"}
    assert {c.run_id for c in commands} == {custom["rig.run_id"]}
    assert any(abs(c.voltage) > 1e-6 for c in commands)  # the law did something over the bump


def test_example_package_passes_the_check_in_lockstep_and_realtime(
    ros_processes: RosProcesses, ros_env: dict[str, str]
) -> None:
    ros_processes.start("example", python_module(EXAMPLE))
    done = subprocess.run(
        rig("check-controller", "--domain-id", ros_env["ROS_DOMAIN_ID"], "--reference", "passive",
            "--max-late-share", MAX_LATE_SHARE),
        env=with_pythonpath(ros_env), capture_output=True, text=True, timeout=300,
    )
    out = done.stdout
    assert done.returncode == 0, out[-3000:] + done.stderr[-3000:]
    lines = rule_lines(out)
    assert set(lines) == {"echo_run_id", "echo_state_step", "declared_delay", "finite_within_limit",
                          "answers_every_state", "skipped_state", "parameter_free_start", "deadline"}
    assert all(line.startswith("PASS") for line in lines.values()), out
    assert "node /skyhook_controller (declares contract version '1')" in out
    assert "lockstep: run " in out and "realtime: run " in out
    assert "rig controller_node (passive)" in out  # the rig's own controller in the same conditions
    fidelity = dict(re.findall(r"fidelity \((\w+)\).* = ([0-9.e+-]+|nan)", out))
    assert set(fidelity) == {"lockstep", "realtime"}
    # lockstep is deterministic: a skyhook is far from the passive law (the valve held shut);
    # realtime depends on the machine (a run cut off by the deadline trip is 0 V: passive)
    assert float(fidelity["lockstep"]) > 0.5


@pytest.mark.parametrize(("mode", "rule", "expected"), [
    ("wrong_step", "echo_state_step", "expected state_step"),
    ("nan", "finite_within_limit", "expected a finite command, got nan V"),
    ("foreign_run_id", "echo_run_id", "got 'run-foreign0000'"),
    ("missing_echo", "echo_run_id", "got ''"),
    ("too_slow", "deadline", "later than 1 ms after their state"),
])
def test_a_broken_controller_fails_exactly_the_rule_it_breaks(
    ros_processes: RosProcesses, ros_env: dict[str, str], mode: str, rule: str, expected: str
) -> None:
    ros_processes.start("broken", [sys.executable, str(HELPERS / "broken_controller.py"), mode])
    done = subprocess.run(
        rig("check-controller", "--domain-id", ros_env["ROS_DOMAIN_ID"], "--no-baseline", "--duration", "0.5",
            "--max-late-share", MAX_LATE_SHARE),
        env=with_pythonpath(ros_env), capture_output=True, text=True, timeout=300,
    )
    out = done.stdout
    assert done.returncode == 1, out[-3000:] + done.stderr[-3000:]
    assert failed(out) == {rule}, out
    line = rule_lines(out)[rule]
    assert expected in line and "expected" in line, line
