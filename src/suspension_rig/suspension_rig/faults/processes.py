"""The processes a fault starts: their pids (a reused pid told apart), ROS environment, logs,
how they are stopped, and the command lines of ``rig`` and of the probes.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

from rig_runtime.node_parameters import PROCESS_TUNING_VARIABLE
from rig_runtime.ros_environment import ros_process_environment

STARTED_LINE = re.compile(r"started (\S+) \(pid (\d+)")
PREPARED_LINE = re.compile(r"prepared \w+ \(pid (\d+)\)")
PROGRESS_LINE = re.compile(r"plant_node: t = ([0-9.eE+-]+) /")
DOMAIN_LINE = re.compile(r"ROS_DOMAIN_ID (\d+)")
LOG_LINE = re.compile(r"^\[(\w+)\] \[(\d+(?:\.\d+)?)\] \[[^\]]*\]: (.*)$")


def start_time(pid: int) -> str | None:
    """The kernel's start time of ``pid`` (tells a reused pid apart); None if there is none."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[-1].split()
    if fields and fields[0] in ("Z", "X"):
        return None  # a zombie is gone: it only waits to be reaped
    return fields[19] if len(fields) > 19 else "?"


def alive(pid: int, started: str | None) -> bool:
    now = start_time(pid)
    if now is None:
        if not Path("/proc").is_dir():  # not Linux: the best there is
            try:
                os.kill(pid, 0)
            except OSError:
                return False
            return True
        return False
    return started is None or now == started


def ros_environment(domain_id: int, log_dir: Path) -> dict[str, str]:
    env = ros_process_environment(domain_id)
    env.update(ROS_LOG_DIR=str(log_dir), RCUTILS_COLORIZED_OUTPUT="0")
    env.pop(PROCESS_TUNING_VARIABLE, None)
    return env


def log_lines(path: Path) -> list[tuple[float, str, str]]:
    """(wall time [s since the epoch], severity, message) of every ROS log line in a node's log."""
    out: list[tuple[float, str, str]] = []
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return out
    for line in text.splitlines():
        m = LOG_LINE.match(line)
        if m:
            out.append((float(m.group(2)), m.group(1), m.group(3)))
    return out


def first_log(path: Path, needle: str) -> tuple[float, str] | None:
    for when, _severity, message in log_lines(path):
        if needle in message:
            return when, message
    return None


def stop_process(proc: subprocess.Popen, timeout: float = 8.0) -> int:
    """SIGINT, then SIGTERM, then SIGKILL (a process this module started)."""
    for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 10.0)):
        if proc.poll() is not None:
            break
        try:
            proc.send_signal(sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
    return proc.wait()


def rig_cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "suspension_rig.cli", *args]


def probe_report(output: str) -> dict[str, Any]:
    """The ``PROBE {json}`` line of a fault_probes process ({} if it printed none)."""
    for line in reversed(output.splitlines()):
        if line.startswith("PROBE "):
            try:
                return dict(json.loads(line[len("PROBE "):]))
            except json.JSONDecodeError:
                return {}
    return {}


def probe_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "suspension_rig.fault_probes", *args]


