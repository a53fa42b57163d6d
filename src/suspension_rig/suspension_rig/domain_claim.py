"""One rig per domain: the launcher's domain lock, the discovery probe and the start gate.

Before starting anything the launcher takes the domain's lock (another launcher on this machine
holds it while it runs) and probes the domain for other participants (``domain_probe``, in a
process of its own); a busy domain is refused with the names it found (or, with
``domain_id="auto"``, the first free domain is used and named). The probe of a given domain runs
while the run's nodes import, held at a ``StartGate`` off the domain, so its wait costs no run
time (docs/reliability.md).
"""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping

from rig_runtime.controller_contract import CONTROLLER_TOPICS
from rig_runtime.node_parameters import PROCESS_TUNING_VARIABLE
from rig_runtime.ros_environment import ros_process_environment
from suspension_bags.player_node_parameters import PLAYER_NODE
from suspension_rig.errors import RigError
from suspension_rig.graph_nodes import NODE_MODULES, RECORDER_NODE
from suspension_rig.run_plan import check_domain_id
from suspension_rig.scenario import CONTROLLER_NODE

Progress = Callable[[str], None]

# machine-wide on purpose (not TMPDIR, which differs per user session or test worker)
_MACHINE_TMP = Path("/tmp" if os.path.isdir("/tmp") else tempfile.gettempdir())
DOMAIN_LOCK_DIR = _MACHINE_TMP / "suspension_rig_launcher_domains"
# [s] least discovery time of the domain probe, then on until its graph is stable: other participants
# do not always answer a newcomer at once, but every one re-announces itself every 3 s (Fast DDS's
# lease announcement period; docs/reliability.md, "Constants"). The nodes import meanwhile at their
# start gate.
PROBE_WAIT = 3.3
AUTO_DOMAIN_RANGE = range(100, 233)  # domain_id="auto" picks the first free one here
# the ROS names (not the executables): a hand-started player is "player"
RIG_NODE_NAMES = (*NODE_MODULES, RECORDER_NODE, PLAYER_NODE)


class DomainLock:
    """This machine's launchers take turns on a domain: an flock the kernel drops when we die."""

    def __init__(self, domain_id: int) -> None:
        self.domain_id = domain_id
        self._handle: Any = None

    def acquire(self) -> bool:
        DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
        handle = open(DOMAIN_LOCK_DIR / f"domain_{self.domain_id}.lock", "a+")  # noqa: SIM115 (held)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            return False
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        self._handle = handle
        return True

    def holder(self) -> str:
        try:
            return (DOMAIN_LOCK_DIR / f"domain_{self.domain_id}.lock").read_text().strip() or "?"
        except OSError:
            return "?"

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()  # closing drops the flock
            self._handle = None


class DomainProbe:
    """``domain_probe`` running in the background: the launcher starts its nodes meanwhile, held at
    their start gate (they import, but join no domain), so the probe's wait costs no run time."""

    def __init__(self, domain_id: int, wait: float = PROBE_WAIT) -> None:
        self.domain_id = domain_id
        self._log_dir = tempfile.TemporaryDirectory(prefix="rig-probe-")
        env = ros_process_environment(domain_id, self._log_dir.name)
        env.pop(PROCESS_TUNING_VARIABLE, None)
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "suspension_rig.domain_probe", "--wait", str(wait)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True, env=env,
        )

    def result(self, timeout: float = 60.0) -> dict[str, Any]:
        what = f"the probe of ROS_DOMAIN_ID {self.domain_id}"
        try:
            out, err = self._proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.cancel()
            raise RigError(f"{what} did not finish within {timeout:g} s") from None
        self._log_dir.cleanup()
        lines = out.strip().splitlines()
        if self._proc.returncode != 0 or not lines:
            last = (err.strip().splitlines() or ["no output"])[-1]
            raise RigError(f"{what} failed (exit {self._proc.returncode}): {last}")
        return json.loads(lines[-1])

    def cancel(self) -> None:
        """End the probe if it still runs (the run is over or was refused)."""
        if self._proc.returncode is None:
            self._proc.kill()
            self._proc.communicate()
        self._log_dir.cleanup()


def probe_domain(domain_id: int, wait: float = PROBE_WAIT) -> dict[str, Any]:
    """The nodes and topics another participant shows on ``domain_id`` (``domain_probe``)."""
    return DomainProbe(domain_id, wait).result()


class StartGate:
    """Holds the launched nodes before they join the domain, until the probe has said it is free.

    Each node gets the read end of one pipe (``RIG_START_FD``, see ``ros_runtime.start_rclpy``) and
    blocks on one byte before rclpy.init; ``open`` writes one byte per node. Nodes held at the gate
    have only imported Python: killing them leaves nothing on the domain or in shared memory.
    """

    def __init__(self) -> None:
        self.read_fd, self._write_fd = os.pipe()
        self.count = 0

    def open(self) -> None:
        os.write(self._write_fd, b"g" * self.count)
        self.close()

    def close(self) -> None:
        for fd in (self.read_fd, self._write_fd):
            try:
                os.close(fd)
            except OSError:
                pass


def domain_busy(found: Mapping[str, Any], external_controller: bool = False) -> str:
    """What makes a probed domain busy: a rig node, or a publisher on a rig topic ("" if free).

    Passive observers (a test's subscriber, a viewer, a CLI) may be there: they send nothing a
    rig would consume. With ``external_controller`` the controller (its node, whatever its name,
    and its command and status publishers) is expected: the rig runs against it.
    """
    from rig_runtime.rig_topics import RIG_TOPIC_TYPES

    names = [n for n in RIG_NODE_NAMES if not (external_controller and n == CONTROLLER_NODE)]
    expected = CONTROLLER_TOPICS if external_controller else ()
    nodes = [n for n in found.get("nodes") or [] if n.rsplit("/", 1)[-1] in names]
    topics = [t for t in found.get("published") or [] if t in RIG_TOPIC_TYPES and t not in expected]
    parts = []
    if nodes:
        parts.append("nodes " + ", ".join(nodes[:8]) + (" ..." if len(nodes) > 8 else ""))
    if topics:
        parts.append("publishers on " + ", ".join(topics[:8]))
    return "; ".join(parts)


class DomainBusyError(RigError):
    """Another rig is on the domain: refused before any node joined it."""


def check_probe(domain_id: int, found: Mapping[str, Any], external_controller: bool = False) -> None:
    """``DomainBusyError`` naming what makes the probed domain busy."""
    busy = domain_busy(found, external_controller)
    if busy:
        raise DomainBusyError(
            f"ROS_DOMAIN_ID {domain_id} is in use ({busy}): a second rig there would consume "
            "the other's messages; stop it, or pass another --domain-id (or --domain-id auto)"
        )


def claim_domain(domain_id: int | str, say: Progress, probe: bool = True) -> tuple[int, DomainLock]:
    """Lock and (``probe``) probe the domain, or for "auto" the first free one; ``RigError`` if busy.
    Without ``probe`` the caller probes (``DomainProbe``) while its nodes wait at a ``StartGate``."""
    if domain_id == "auto":
        for candidate in AUTO_DOMAIN_RANGE:
            lock = DomainLock(candidate)
            if not lock.acquire():
                continue
            found = probe_domain(candidate)
            if found.get("nodes") or found.get("topics"):  # auto wants an empty domain
                lock.release()
                continue
            say(f"ROS_DOMAIN_ID auto: using {candidate} (free)")
            return candidate, lock
        raise RigError(f"no free ROS_DOMAIN_ID in {AUTO_DOMAIN_RANGE.start}..{AUTO_DOMAIN_RANGE.stop - 1}")
    check_domain_id(domain_id)
    if not isinstance(domain_id, int):
        raise RigError(f"domain_id must be an integer in 0..232 or 'auto', got {domain_id!r}")
    lock = DomainLock(domain_id)
    if not lock.acquire():
        raise RigError(
            f"ROS_DOMAIN_ID {domain_id} is in use by another rig launcher on this machine "
            f"(pid {lock.holder()}); "
            "wait for it, or pass another --domain-id (or --domain-id auto)"
        )
    if probe:
        try:
            check_probe(domain_id, probe_domain(domain_id))
        except BaseException:
            lock.release()
            raise
    return domain_id, lock
