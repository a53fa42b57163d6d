"""A rig process that hangs says where: SIGUSR1 dumps its stacks, and the launcher asks for them."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from rig_runtime.node_parameters import STACK_DUMP_SIGNAL, declared_exit_code
from ros_env import ros_environment
from suspension_rig import node_supervision
from suspension_rig.run_result import GraphRunResult, NodeOutcome

# A rig process (start_rclpy) that never looks at stop_requested(): it hangs in a named function.
HANGING = """
    import time
    from rig_runtime.ros_runtime import start_rclpy

    start_rclpy("hanging_node", ["hanging_node"])

    def stuck_in_shutdown():
        while True:
            time.sleep(0.05)

    print("ready", flush=True)
    stuck_in_shutdown()
"""


def start_hanging(tmp_path: Path, ros_domain_id: int) -> tuple[subprocess.Popen, Path]:
    log = tmp_path / "hanging_node.log"
    env = ros_environment(ros_domain_id, tmp_path / "ros")
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(HANGING)], env=env,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + 30
    while "ready" not in log.read_text():
        assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.05)
    return proc, log


def wait_for_text(log: Path, text: str, timeout: float = 10.0) -> str:
    deadline = time.monotonic() + timeout
    while text not in log.read_text() and time.monotonic() < deadline:
        time.sleep(0.05)
    return log.read_text()


def test_sigusr1_prints_every_threads_stack_and_goes_on(tmp_path: Path, ros_domain_id: int) -> None:
    proc, log = start_hanging(tmp_path, ros_domain_id)
    try:
        proc.send_signal(STACK_DUMP_SIGNAL)
        text = wait_for_text(log, "stuck_in_shutdown")
        assert "stuck_in_shutdown" in text and "Current thread" in text, text
        time.sleep(0.3)
        assert proc.poll() is None  # a dump, not a kill
    finally:
        proc.kill()
        proc.wait(timeout=10)


def test_the_launcher_gets_the_stacks_of_a_node_that_does_not_stop(
    tmp_path: Path, ros_domain_id: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(node_supervision, "SIGINT_TIMEOUT", 1.0)
    monkeypatch.setattr(node_supervision, "SIGTERM_TIMEOUT", 0.5)
    proc, log = start_hanging(tmp_path, ros_domain_id)
    result = GraphRunResult("s", "c", "lockstep", ros_domain_id, tmp_path / "p.yaml", tmp_path, None)
    result.nodes["road_node"] = NodeOutcome("road_node", "m", proc.pid, log)
    said: list[str] = []
    try:
        node_supervision.stop_all({"road_node": proc}, result, said.append)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert result.nodes["road_node"].killed
    (failure,) = result.failures
    assert failure.startswith("road_node did not stop on SIGINT or SIGTERM and was killed")
    assert "stuck_in_shutdown" in failure  # the stack it hung in, from its log
    assert any("still running 1 s after SIGINT" in line for line in said), said


# A node whose work is done but whose DDS teardown never returns (seen in destroy_node under load).
HUNG_TEARDOWN = """
    import time
    from rig_runtime import ros_runtime

    class NodeWhoseTeardownHangs:
        def destroy_node(self):
            time.sleep(60)

    ros_runtime.TEARDOWN_TIMEOUT = 0.5
    ros_runtime._tear_down(None, NodeWhoseTeardownHangs(), 0)
"""


def run_hung_teardown(tmp_path: Path, ros_domain_id: int) -> tuple[subprocess.Popen, Path, float]:
    log = tmp_path / "controller_node.log"
    env = ros_environment(ros_domain_id, tmp_path / "ros")
    started = time.monotonic()
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(HUNG_TEARDOWN)], env=env,
                                stdout=out, stderr=subprocess.STDOUT)
    proc.wait(timeout=30)
    return proc, log, time.monotonic() - started


def test_a_hung_teardown_ends_with_its_stacks_and_the_declared_code(
    tmp_path: Path, ros_domain_id: int
) -> None:
    proc, log, elapsed = run_hung_teardown(tmp_path, ros_domain_id)
    text = log.read_text()
    assert proc.returncode == 1, text  # faulthandler's guard, not the 60 s sleep
    assert elapsed < 30
    assert "Timeout" in text and "destroy_node" in text, text  # where it hung
    assert declared_exit_code(text) == 0, text


def test_a_node_without_stacks_ends_a_hung_teardown_quietly_with_the_declared_code(
    tmp_path: Path, ros_domain_id: int
) -> None:
    # the live view's teardown (teardown_stacks=False): bounded the same way, no stack dump
    quiet = HUNG_TEARDOWN.replace("NodeWhoseTeardownHangs(), 0)", "NodeWhoseTeardownHangs(), 0, False)")
    assert quiet != HUNG_TEARDOWN
    log = tmp_path / "view_node.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(quiet)],
                                env=ros_environment(ros_domain_id, tmp_path / "ros"),
                                stdout=out, stderr=subprocess.STDOUT)
    proc.wait(timeout=30)
    text = log.read_text()
    assert proc.returncode == 1, text  # ended by the guard, not by the 60 s sleep
    assert "Timeout" not in text and "destroy_node" not in text and "File " not in text, text
    assert declared_exit_code(text) == 0, text


def test_the_launcher_reports_a_hung_teardown_as_a_warning_with_the_declared_code(
    tmp_path: Path, ros_domain_id: int
) -> None:
    proc, log, _ = run_hung_teardown(tmp_path, ros_domain_id)
    result = GraphRunResult("s", "c", "lockstep", ros_domain_id, tmp_path / "p.yaml", tmp_path, None)
    result.nodes["controller_node"] = NodeOutcome("controller_node", "m", proc.pid, log)
    said: list[str] = []
    node_supervision.stop_all({"controller_node": proc}, result, said.append)
    assert result.failures == []
    assert result.nodes["controller_node"].returncode == 0
    (warning,) = result.warnings
    assert "teardown hung or failed (exit 1" in warning and str(log) in warning
    assert any(line.startswith("warning: controller_node finished its work") for line in said), said


def test_a_failing_exit_without_a_declared_code_stays_a_failure(tmp_path: Path, ros_domain_id: int) -> None:
    log = tmp_path / "road_node.log"
    log.write_text("Traceback (most recent call last):\nRuntimeError: boom\n")
    proc = subprocess.Popen([sys.executable, "-c", "raise SystemExit(1)"])
    proc.wait(timeout=30)
    result = GraphRunResult("s", "c", "lockstep", ros_domain_id, tmp_path / "p.yaml", tmp_path, None)
    result.nodes["road_node"] = NodeOutcome("road_node", "m", proc.pid, log)
    node_supervision.stop_all({"road_node": proc}, result, lambda _line: None)
    assert result.warnings == []
    (failure,) = result.failures
    assert failure.startswith("road_node exited with code 1 when stopped")
