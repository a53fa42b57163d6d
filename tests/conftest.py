"""Test-wide setup: DDS stays on localhost, each ROS test gets its own domain, logs go to temp dirs.

Fixtures for tests that start ROS processes (see tests/helpers/ros_env.py):
- ``ros_domain_id``: a ROS_DOMAIN_ID (1-232) no other test on this machine holds right now.
- ``ros_env``: an environment dict for subprocesses with that domain, LOCALHOST discovery,
  ROS_LOG_DIR in the test's tmp dir and AMENT_PREFIX_PATH including the venv.
- ``ros_processes``: a ``RosProcesses`` using ``ros_env``; whatever it started is stopped after
  the test (SIGINT, SIGTERM, SIGKILL, then ``fastdds shm clean``).
- ``rclpy_context``: an initialised rclpy context on the test's domain, for in-process nodes.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from ros_env import (
    DomainIdAllocator,
    RosProcesses,
    ament_prefix_path,
    ros_environment,
    xdist_start_domain_id,
)

# The rig_launch fixture (rig.launch.py on stubs of launch/launch_ros) for every test that asks.
pytest_plugins = ("launch_stubs",)

_allocator: DomainIdAllocator | None = None
_session_log_dir: str | None = None
_test_tmp: Path | None = None

# Every process a test starts inherits this marker, so the leak check below finds what this
# pytest process (not another xdist worker) left behind, even once it was re-parented to init.
OWNER_VARIABLE = "RIG_TEST_OWNER"
LEFTOVER_GRACE = 5.0  # [s] for a process the test stopped to finish exiting


def pytest_configure(config: pytest.Config) -> None:
    global _allocator
    # Set before any test imports rclpy, so even a stray in-process node stays on this machine.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    os.environ["AMENT_PREFIX_PATH"] = ament_prefix_path(os.environ.get("AMENT_PREFIX_PATH"))
    global _session_log_dir, _test_tmp
    if not os.environ.get("ROS_LOG_DIR"):
        _session_log_dir = tempfile.mkdtemp(prefix="rig-test-ros-log-")
        os.environ["ROS_LOG_DIR"] = _session_log_dir
    os.environ[OWNER_VARIABLE] = str(os.getpid())
    # Temporary files of the tests and of everything they start go to a directory of this pytest
    # process, checked after every test: a stray directory is a leak of the code under test.
    _test_tmp = Path(tempfile.mkdtemp(prefix=f"rig-test-tmp-{os.getpid()}-"))
    os.environ["TMPDIR"] = str(_test_tmp)
    tempfile.tempdir = str(_test_tmp)
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    worker_count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    _allocator = DomainIdAllocator(start=xdist_start_domain_id(worker, worker_count))
    # The pytest process itself gets a domain of its own too (never the default 0).
    os.environ["ROS_DOMAIN_ID"] = str(_allocator.acquire())


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # The workspace build is the longest test: started first, it overlaps the rest under xdist.
    items.sort(key=lambda item: item.get_closest_marker("colcon") is None)


def pytest_unconfigure(config: pytest.Config) -> None:
    if _allocator is not None:
        _allocator.release_all()
    for path in (_session_log_dir, _test_tmp):
        if path:
            shutil.rmtree(path, ignore_errors=True)


def _owned_processes() -> dict[int, str]:
    """pid -> command line of every live process carrying this pytest process's marker."""
    marker = f"{OWNER_VARIABLE}={os.getpid()}".encode()
    found: dict[int, str] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            environ = Path(f"/proc/{entry}/environ").read_bytes()
            if marker not in environ.split(b"\0"):
                continue
            raw = Path(f"/proc/{entry}/cmdline").read_bytes()
            cmdline = raw.replace(b"\0", b" ").decode(errors="replace")
            state = Path(f"/proc/{entry}/stat").read_text().split(")")[-1].split()[0]
        except OSError:
            continue
        if state != "Z":  # a zombie is gone already, only not reaped yet
            found[int(entry)] = cmdline.strip()
    return found


def _stray_temp_entries() -> set[str]:
    if _test_tmp is None or not _test_tmp.exists():
        return set()
    # pytest's own tmp_path tree and the shared lock directories are expected
    return {p.name for p in _test_tmp.iterdir() if not p.name.startswith(("pytest-of-", "suspension_rig_"))}


@pytest.fixture(autouse=True)
def no_leftovers() -> Iterator[None]:
    """After every test: no process it started is still running, no temporary directory is left."""
    before = _stray_temp_entries()
    yield
    deadline = time.monotonic() + LEFTOVER_GRACE
    left = _owned_processes()
    while left and time.monotonic() < deadline:
        time.sleep(0.1)
        left = _owned_processes()
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    new_entries = sorted(_stray_temp_entries() - before)
    for name in new_entries:
        shutil.rmtree(_test_tmp / name, ignore_errors=True)  # type: ignore[operator]
    problems = []
    if left:
        listed = "; ".join(f"{pid} {cmd[:120]}" for pid, cmd in left.items())
        problems.append(f"processes left running (killed now): {listed}")
    if new_entries:
        problems.append(f"temporary entries left in {_test_tmp} (removed now): {', '.join(new_entries)}")
    assert not problems, "\n".join(problems)


@pytest.fixture
def ros_domain_id() -> Iterator[int]:
    assert _allocator is not None, "pytest_configure did not run"
    domain_id = _allocator.acquire()
    try:
        yield domain_id
    finally:
        _allocator.release(domain_id)


@pytest.fixture
def ros_env(ros_domain_id: int, tmp_path: Path) -> dict[str, str]:
    return ros_environment(ros_domain_id, tmp_path / "ros_log")


@pytest.fixture
def ros_processes(ros_env: dict[str, str], tmp_path: Path) -> Iterator[RosProcesses]:
    processes = RosProcesses(ros_env, tmp_path / "process_logs")
    try:
        yield processes
    finally:
        processes.stop_all()


@pytest.fixture
def rclpy_context(ros_domain_id: int) -> Iterator[Any]:
    """An rclpy Context initialised on the test's domain; shut down after the test."""
    import rclpy  # only tests that ask for ROS pay for importing it
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


@pytest.fixture(scope="module")
def module_ros_env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """``ros_env`` for module-scoped fixtures: one graph run shared by several tests."""
    assert _allocator is not None, "pytest_configure did not run"
    domain_id = _allocator.acquire()
    try:
        yield ros_environment(domain_id, tmp_path_factory.mktemp("ros_log"))
    finally:
        _allocator.release(domain_id)
