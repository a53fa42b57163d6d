"""Helpers for tests that start ROS 2 processes: an isolated environment each, and reliable cleanup.

Isolation: every test that talks DDS gets its own ``ROS_DOMAIN_ID`` (1-232), held through a lock
file so that no other test of this run, no other xdist worker and no other pytest run on the same
machine uses it at the same time; discovery stays on localhost; ROS logs go to a temp dir.

Cleanup: processes start in their own process group and are stopped with SIGINT (what a ROS node
shuts down cleanly on), then SIGTERM, then SIGKILL; after a SIGKILL the Fast DDS shared-memory
segments the process left behind are removed with ``fastdds shm clean``.

Use the fixtures of ``tests/conftest.py`` (``ros_env``, ``ros_processes``, ``ros_domain_id``,
``rclpy_context``); the functions here are for tests that need finer control.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO

from rig_runtime.node_parameters import ros_arguments

DOMAIN_ID_MIN = 1  # 0 is everyone's default domain: tests stay off it
DOMAIN_ID_MAX = 232  # the largest ID the default Fast DDS port mapping allows
LOCK_DIR = Path(tempfile.gettempdir()) / "suspension_rig_ros_domain_locks"

# Variables that would take a test's processes off localhost or out of its domain.
_NON_ISOLATING_VARIABLES = ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER")


class DomainIdAllocator:
    """Hands out ROS domain IDs that no other holder on this machine has, each ID once per cycle.

    IDs are tried in order from ``start``, wrapping at 232, so consecutive tests get distinct IDs;
    an ID is taken only if its lock file can be locked (``flock``), which the kernel releases
    when the holder dies, so a crashed run never blocks an ID.
    """

    def __init__(self, start: int = DOMAIN_ID_MIN, lock_dir: Path = LOCK_DIR) -> None:
        if not DOMAIN_ID_MIN <= start <= DOMAIN_ID_MAX:
            raise ValueError(f"start domain ID {start} is outside {DOMAIN_ID_MIN}-{DOMAIN_ID_MAX}")
        self._next = start
        self._lock_dir = lock_dir
        self._held: dict[int, IO[bytes]] = {}

    @property
    def held(self) -> tuple[int, ...]:
        return tuple(self._held)

    def acquire(self) -> int:
        """Return a domain ID locked for the caller until ``release``; RuntimeError if none is free."""
        self._lock_dir.mkdir(parents=True, exist_ok=True)
        span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
        for _ in range(span):
            candidate = self._next
            self._next = DOMAIN_ID_MIN + (candidate - DOMAIN_ID_MIN + 1) % span
            if candidate in self._held:
                continue
            handle = open(self._lock_dir / f"domain_{candidate}.lock", "wb")  # noqa: SIM115 (held open)
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            self._held[candidate] = handle
            return candidate
        raise RuntimeError(
            f"all ROS domain IDs {DOMAIN_ID_MIN}-{DOMAIN_ID_MAX} are held by other tests on this machine "
            f"(lock files in {self._lock_dir})"
        )

    def release(self, domain_id: int) -> None:
        handle = self._held.pop(domain_id, None)
        if handle is None:
            raise ValueError(f"domain ID {domain_id} is not held by this allocator")
        handle.close()  # closing drops the flock

    def release_all(self) -> None:
        for domain_id in list(self._held):
            self.release(domain_id)


def xdist_start_domain_id(worker: str | None, worker_count: int) -> int:
    """First ID a worker tries: workers start evenly spread so they rarely contend for a lock."""
    index = int(worker[2:]) if worker and worker.startswith("gw") and worker[2:].isdigit() else 0
    count = max(worker_count, 1)
    span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
    return DOMAIN_ID_MIN + (index % count) * span // count


def ament_prefix_path(existing: str | None = None) -> str:
    """``AMENT_PREFIX_PATH`` with this Python's prefix (the venv holding the ROS wheels) first."""
    parts = [p for p in (existing or "").split(os.pathsep) if p]
    prefix = sys.prefix
    return os.pathsep.join([prefix, *[p for p in parts if p != prefix]])


def ros_environment(domain_id: int, log_dir: Path, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for ROS processes of one test: own domain, localhost discovery, logs in ``log_dir``."""
    if not DOMAIN_ID_MIN <= domain_id <= DOMAIN_ID_MAX:
        raise ValueError(f"ROS_DOMAIN_ID {domain_id} is outside {DOMAIN_ID_MIN}-{DOMAIN_ID_MAX}")
    env = dict(os.environ if base is None else base)
    for name in _NON_ISOLATING_VARIABLES:
        env.pop(name, None)
    log_dir.mkdir(parents=True, exist_ok=True)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(log_dir),
        AMENT_PREFIX_PATH=ament_prefix_path(env.get("AMENT_PREFIX_PATH")),
        PYTHONUNBUFFERED="1",  # a node's output reaches its log file before it is killed
        RCUTILS_COLORIZED_OUTPUT="0",
    )
    return env


def ros_args(parameters: Mapping[str, object] | None = None, params_file: Path | None = None) -> list[str]:
    """``--ros-args`` arguments setting ``parameters`` (and loading ``params_file``)."""
    args = ["--ros-args"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    # the nodes' own rule (rig_runtime.node_parameters, tested against rcl there)
    return args + ros_arguments(parameters or {})


def python_module(module: str, *args: str) -> list[str]:
    """Command running ``module`` with this interpreter (the venv's: it finds the ROS libraries)."""
    return [sys.executable, "-m", module, *args]


def clean_shared_memory() -> None:
    """Remove Fast DDS shared-memory segments whose owners died and the orphaned port files the
    tool cannot see: the launcher's own cleanup (``rig_runtime.shm_cleanup``)."""
    from rig_runtime.shm_cleanup import clean_fastdds_shm

    clean_fastdds_shm()


def _signal_group(process: subprocess.Popen, signum: int) -> None:
    try:
        os.killpg(process.pid, signum)
    except ProcessLookupError:
        pass


def stop_process(
    process: subprocess.Popen, interrupt_timeout: float = 5.0, terminate_timeout: float = 3.0
) -> bool:
    """Stop ``process`` and its group: SIGINT, then SIGTERM, then SIGKILL. Return True if it was killed.

    The process must have been started with ``start_new_session=True`` (as ``RosProcesses`` does).
    """
    if process.poll() is None:
        for signum, timeout in ((signal.SIGINT, interrupt_timeout), (signal.SIGTERM, terminate_timeout)):
            _signal_group(process, signum)
            try:
                process.wait(timeout=timeout)
                break
            except subprocess.TimeoutExpired:
                continue
        else:
            _signal_group(process, signal.SIGKILL)
            process.wait(timeout=10)
            return True
    # Children of a node that exited on its own may still run in its group.
    try:
        os.killpg(process.pid, 0)
    except ProcessLookupError:
        return False
    _signal_group(process, signal.SIGKILL)
    return True


class RosProcesses:
    """The processes one test started; ``stop_all`` (run by the fixture) leaves none behind."""

    def __init__(
        self,
        env: Mapping[str, str],
        log_dir: Path,
        interrupt_timeout: float = 5.0,
        terminate_timeout: float = 3.0,
    ) -> None:
        self.env = dict(env)
        self.log_dir = log_dir
        self.interrupt_timeout = interrupt_timeout
        self.terminate_timeout = terminate_timeout
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._processes: dict[str, subprocess.Popen] = {}

    def start(
        self,
        name: str,
        argv: Sequence[str],
        *,
        env: Mapping[str, str] | None = None,
        cwd: Path | None = None,
    ) -> subprocess.Popen:
        """Start ``argv`` with the test's ROS environment; stdout and stderr go to ``log_path(name)``."""
        if name in self._processes:
            raise ValueError(f"a process named {name!r} was already started in this test")
        process_env = dict(self.env)
        process_env.update(env or {})
        with open(self.log_path(name), "wb") as log:
            process = subprocess.Popen(
                list(argv),
                env=process_env,
                cwd=cwd,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        self._processes[name] = process
        return process

    def log_path(self, name: str) -> Path:
        return self.log_dir / f"{name}.log"

    def output(self, name: str) -> str:
        """Everything process ``name`` printed so far."""
        return self.log_path(name).read_text(errors="replace")

    def wait(self, name: str, timeout: float) -> int:
        """Wait for process ``name`` to exit; on timeout raise with the tail of its output."""
        try:
            return self._processes[name].wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(
                f"process {name!r} still running after {timeout} s; last output:\n{self.output(name)[-3000:]}"
            ) from None

    def wait_for_output(self, name: str, text: str, timeout: float) -> None:
        """Wait until process ``name`` printed ``text``; raise if it exits or the time runs out first."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output(name):
                return
            if self._processes[name].poll() is not None:
                raise AssertionError(
                    f"process {name!r} exited ({self._processes[name].returncode}) before printing {text!r}; "
                    f"output:\n{self.output(name)[-3000:]}"
                )
            time.sleep(0.05)
        raise AssertionError(f"process {name!r} did not print {text!r} within {timeout} s")

    def stop(self, name: str) -> int:
        """Stop process ``name`` (SIGINT first) and return its exit code."""
        process = self._processes[name]
        if stop_process(process, self.interrupt_timeout, self.terminate_timeout):
            clean_shared_memory()
        return process.returncode

    def stop_all(self) -> None:
        killed = False
        for process in reversed(list(self._processes.values())):
            killed |= stop_process(process, self.interrupt_timeout, self.terminate_timeout)
        if killed:
            clean_shared_memory()

    def __enter__(self) -> RosProcesses:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()
