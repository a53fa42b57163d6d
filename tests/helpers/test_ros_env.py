"""The test harness itself: domain IDs never shared, environments isolated, processes really stopped."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ros_env import (
    DOMAIN_ID_MAX,
    DOMAIN_ID_MIN,
    DomainIdAllocator,
    RosProcesses,
    ros_args,
    ros_environment,
    xdist_start_domain_id,
)


def test_allocator_hands_out_distinct_ids_in_range(tmp_path: Path) -> None:
    allocator = DomainIdAllocator(start=DOMAIN_ID_MAX - 1, lock_dir=tmp_path)
    ids = [allocator.acquire() for _ in range(5)]
    assert len(set(ids)) == 5
    assert all(DOMAIN_ID_MIN <= i <= DOMAIN_ID_MAX for i in ids)
    assert ids[:3] == [DOMAIN_ID_MAX - 1, DOMAIN_ID_MAX, DOMAIN_ID_MIN]  # wraps, skipping 0


def test_allocator_skips_an_id_another_process_holds(tmp_path: Path) -> None:
    holder_code = textwrap.dedent(
        f"""
        import fcntl, sys, time
        handle = open({str(tmp_path / "domain_7.lock")!r}, "wb")
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        print("held", flush=True)
        time.sleep(60)
        """
    )
    holder = subprocess.Popen([sys.executable, "-c", holder_code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        allocator = DomainIdAllocator(start=7, lock_dir=tmp_path)
        assert allocator.acquire() == 8
    finally:
        holder.kill()
        holder.wait()
    # The kernel dropped the dead holder's lock: the ID is free again.
    assert DomainIdAllocator(start=7, lock_dir=tmp_path).acquire() == 7


def test_allocator_reports_exhaustion_and_frees_on_release(tmp_path: Path) -> None:
    first = DomainIdAllocator(lock_dir=tmp_path)
    taken = [first.acquire() for _ in range(DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1)]
    second = DomainIdAllocator(lock_dir=tmp_path)
    with pytest.raises(RuntimeError, match="all ROS domain IDs"):
        second.acquire()
    first.release(taken[10])
    assert second.acquire() == taken[10]
    with pytest.raises(ValueError, match="not held"):
        first.release(taken[10])
    first.release_all()
    second.release_all()


def test_xdist_workers_start_spread_over_the_range() -> None:
    starts = [xdist_start_domain_id(f"gw{i}", 4) for i in range(4)]
    assert starts[0] == DOMAIN_ID_MIN
    assert len(set(starts)) == 4 and all(DOMAIN_ID_MIN <= s <= DOMAIN_ID_MAX for s in starts)
    assert xdist_start_domain_id(None, 1) == DOMAIN_ID_MIN


def test_ros_environment_isolates_the_test(tmp_path: Path) -> None:
    base = {
        "ROS_LOCALHOST_ONLY": "1",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
        "AMENT_PREFIX_PATH": "/opt/x",
    }
    env = ros_environment(42, tmp_path / "logs", base=base)
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_LOCALHOST_ONLY" not in env
    assert env["ROS_LOG_DIR"] == str(tmp_path / "logs") and (tmp_path / "logs").is_dir()
    assert env["AMENT_PREFIX_PATH"].split(os.pathsep) == [sys.prefix, "/opt/x"]
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID 233"):
        ros_environment(233, tmp_path, base=base)


def test_pytest_process_itself_is_on_localhost_and_its_own_domain() -> None:
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert DOMAIN_ID_MIN <= int(os.environ["ROS_DOMAIN_ID"]) <= DOMAIN_ID_MAX


def test_fixture_domains_differ_from_the_session_domain(ros_domain_id: int, ros_env: dict[str, str]) -> None:
    assert ros_env["ROS_DOMAIN_ID"] == str(ros_domain_id)
    assert ros_domain_id != int(os.environ["ROS_DOMAIN_ID"])


def test_ros_args_and_bad_parameter() -> None:
    assert ros_args({"rate_hz": 1000.0}) == ["--ros-args", "-p", "rate_hz:=1000.0"]
    with pytest.raises(TypeError, match="dict"):
        ros_args({"a": {"b": 1}})


def _start(processes: RosProcesses, name: str, code: str) -> None:
    processes.start(name, [sys.executable, "-c", textwrap.dedent(code)])
    processes.wait_for_output(name, "ready", timeout=20)


def test_a_process_that_handles_sigint_stops_cleanly(tmp_path: Path) -> None:
    processes = RosProcesses(ros_environment(5, tmp_path / "log"), tmp_path / "out")
    _start(
        processes,
        "polite",
        """
        import signal, time
        # a shell's background job inherits SIGINT ignored, and Python then installs no handler
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print("ready", flush=True)
        try:
            time.sleep(60)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
        """,
    )
    assert processes.stop("polite") == 0
    assert "interrupted" in processes.output("polite")


def test_a_process_ignoring_signals_is_killed_with_its_children(tmp_path: Path) -> None:
    processes = RosProcesses(
        ros_environment(5, tmp_path / "log"), tmp_path / "out", interrupt_timeout=0.3, terminate_timeout=0.3
    )
    _start(
        processes,
        "stubborn",
        """
        import signal, subprocess, sys, time
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
        print("child", child.pid, flush=True)
        print("ready", flush=True)
        time.sleep(60)
        """,
    )
    child_pid = int(processes.output("stubborn").split("child", 1)[1].split()[0])
    processes.stop_all()
    assert processes.wait("stubborn", timeout=5) == -9
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and _alive(child_pid):
        time.sleep(0.05)
    assert not _alive(child_pid), "the child in the process group survived"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A killed child not yet reaped by init is a zombie: dead for our purpose.
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False
