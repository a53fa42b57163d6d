"""Run the node graph of a scenario: road, plant, controller (and recorder) as separate processes.

``run_scenario`` (docs/architecture.md) writes the scenario's ROS params file, starts every node
with ``sys.executable -m <module> --ros-args --params-file ... -r __node:=<name>`` on the given
ROS_DOMAIN_ID (discovery LOCALHOST unless the caller's environment says otherwise), follows the
plant's progress lines, and when the plant exits stops the others, the recorder last: SIGINT,
then SIGTERM, then SIGKILL (each after a timeout; ``fastdds shm clean`` after a SIGKILL). Any node that exits
before it is asked to, exits non-zero, or has to be killed is a failure: ``GraphRunError`` (a
``RigError``) names it, quotes the end of its log and carries the ``GraphRunResult``.

``process_tuning`` (default: none) sets ``RIG_PROCESS_TUNING`` per node (``ProcessTuning``): the
preset ``"realtime"`` (``REALTIME_TUNING``) runs the plant and controller, the realtime loop's
critical pair, with SCHED_FIFO 50 and their messages taken from a reused wait set (``wait=set``:
late steps 1.3-3.5 % against 3.8-4.9 % with the executor, interleaved, and on the bare loop 0.5-0.9 %
against 3.8-9.9 %; docs/nodes.md), the road at SCHED_FIFO 40 (a starved road loses the run: its
samples come from the lookahead, but a road 100 states behind sends only stale ones) and the
recorder, which is not on the loop's path, at nice 10. A node that may not raise its priority
logs that and runs without it; the plant's summary
says what was in effect (``process_tuning``). The caller's own ``RIG_PROCESS_TUNING`` is not
passed on.

``external_controller`` starts no controller: the device under test is a controller from outside
the project on the same domain (docs/controller_contract.md); the plant waits for it as for its
own, the domain probe expects it, and the result and the bag's metadata name it (its node and
the ``controller`` field it sends).

A node that dies after the run started does not stop the run: the plant keeps stepping on its
fallback command and the failure is reported when the plant is done. A node that dies before the
plant started stepping ends the run at once (nothing can run without it).

Trust (docs/reliability.md):
- One rig per domain: before starting anything the launcher takes the domain's lock (another
  launcher on this machine holds it while it runs) and probes the domain for other participants
  (``domain_probe``); a busy domain is refused with the names it found (or, with
  ``domain_id="auto"``, the first free domain is used and named). Every node of the run gets the
  same ``run_id``; a node that receives another run's messages fails with exit 5.
- The verdict: the run is a success only if every node ended well and the plant's verdict is
  valid (``GraphRunResult.verdict``); with a recorder it is written into the bag's metadata.yaml
  (custom_data ``rig.verdict``, ``rig.verdict_reasons``, ``rig.run_id``).
- A complete bag: every node says at its exit what it sent per topic (``RIG sent``); before the
  recorder's SIGINT the launcher waits while the recorder's counts (``RIG received``) still grow
  until it has them all, then checks the closed bag against them: a bag short of messages makes
  the run invalid, naming the topics and step ranges (``check_bag_complete``).
- A bag that cannot be written (a full disk, a read-only destination): the recorder stops with
  one line naming the file and the cause (exit 7) and the launcher stops the run in order.
- Lifetime: the nodes get ``RIG_PARENT_PID``, so they stop (the recorder closing its bag) when
  the launcher dies by any signal; SIGTERM to the launcher stops the rig in order like SIGINT.
  Logs go to ``log_dir`` when given; otherwise to a temporary directory that is removed after a
  valid run and kept (and named) after a failed one. Fast DDS shared-memory files that no live
  process holds are removed after every run (``fastdds shm clean``, then the port files it cannot
  see: ``rig_runtime.shm_cleanup``).
"""

from __future__ import annotations

import fcntl
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Collection, Mapping

from rig_runtime.controller_contract import CONTRACT_VERSION, CONTROLLER_TOPICS
from rig_runtime.controller_contract import EXTERNAL_CONTROLLER as EXTERNAL
from rig_runtime.node_parameters import (
    PROCESS_TUNING_VARIABLE,
    RECORDER_FLUSH_LIMIT,
    STACK_DUMP_SIGNAL,
    ProcessTuning,
    declared_exit_code,
    declared_sent,
)
from rig_runtime.rig_topics import CONTROLLER_COMMAND as CONTROLLER_COMMAND_TOPIC
from rig_runtime.rig_topics import CONTROLLER_COMMAND_SAMPLED, PLANT_STATE_SAMPLED
from rig_runtime.rig_topics import CONTROLLER_STATUS as CONTROLLER_STATUS_TOPIC
from rig_runtime.rig_topics import PLANT_STATE as PLANT_STATE_TOPIC
from rig_runtime.ros_environment import ros_process_environment
from rig_runtime.ros_runtime import PARENT_PID_VARIABLE, START_GATE_VARIABLE
from rig_runtime.run_identity import new_run_id
from rig_runtime.shm_cleanup import clean_fastdds_shm
from suspension_bags.completeness import SentTopic, incomplete_topics, merge_sent, recorded_stamps
from suspension_bags.player_node_parameters import PLAYER_NODE
from suspension_bags.recorder_node_parameters import (
    EXIT_WRITE_ERROR,
    RECEIVED_MARK,
    RECORDER_NODE_PARAMETERS,
    WRITE_ERROR_MARK,
)
from suspension_rig.errors import RigError
from suspension_rig.graph_nodes import (
    NODE_MODULES,
    RECORDER_MODULE,
    RECORDER_NODE,
    SIGINT_TIMEOUT,
    SIGTERM_TIMEOUT,
    VIEW_NODE,
    graph_nodes,
    ros_arguments,
    stop_stages,
)
from suspension_rig.scenario import (
    CONTROLLER_NODE,
    PLANT_NODE,
    ROAD_NODE,
    Scenario,
    ScenarioError,
    resolve,
)

POLL_PERIOD = 0.05  # [s]
STACK_DUMP_WAIT = 0.5  # [s] for a node that did not stop to write its stacks (STACK_DUMP_SIGNAL)
STACK_TAIL_LINES = 60
LOG_TAIL_LINES = 12
PLANT_EXIT_MEANINGS = {
    2: "invalid parameters", 3: "the other nodes were not found", 4: "the plant diverged",
    5: "foreign traffic: another rig, or a second publisher on an input, on this ROS_DOMAIN_ID",
    6: "the run is invalid",
}
PLANT_EXIT_INVALID = 6
NODE_EXIT_MEANINGS = {2: "invalid parameters", 3: "its readers were not found",
                      5: "foreign traffic: another rig on this ROS_DOMAIN_ID",
                      EXIT_WRITE_ERROR: "the bag could not be written"}
# [s] after the other nodes stopped, for the recorder to take every message they said they sent
# before it is stopped: given up when its counts have not grown for RECORDER_STALL, or after
# RECORDER_CATCH_UP_LIMIT in all (a bag still short of messages is then invalid, naming them)
RECORDER_STALL = 3.0
RECORDER_CATCH_UP_LIMIT = 60.0
# machine-wide on purpose (not TMPDIR, which differs per user session or test worker)
_MACHINE_TMP = Path("/tmp" if os.path.isdir("/tmp") else tempfile.gettempdir())
DOMAIN_LOCK_DIR = _MACHINE_TMP / "suspension_rig_launcher_domains"
# [s] least discovery time of the domain probe, then on until its graph is stable: other participants
# do not always answer a newcomer at once, but every one re-announces itself every 3 s (Fast DDS's
# lease announcement period; docs/reliability.md, "Constants"). The nodes import meanwhile at their
# start gate.
PROBE_WAIT = 3.3
AUTO_DOMAIN_RANGE = range(100, 233)  # domain_id="auto" picks the first free one here
# lockstep rate assumed for the default wall timeout: a hung run is caught late, a slow one is never
# failed for being slow (docs/reliability.md, "Constants"); the plant's own command_timeout catches a
# silent node anyway
MIN_STEPS_PER_SECOND = 100.0
STARTUP_ALLOWANCE = 60.0  # [s] process start, imports and discovery, in the default wall timeout

# The critical pair on SCHED_FIFO at one priority (the middle of the range): the woken plant and
# controller no longer wait behind other processes (docs/nodes.md, "Realtime tuning", has what it
# changes and what did not help: other priorities, pinning to CPUs); nice 10 for road and recorder
# is what an unprivileged user can still do. A recorder at nice -10 or SCHED_FIFO 30 kept no more of
# a loaded run's bag (SCHED_FIFO lost more; docs/reliability.md, "A recorder under load"): what
# keeps a realtime bag honest is the completeness check (check_bag_complete), not its priority.
REALTIME_TUNING = {
    PLANT_NODE: "fifo=50,wait=set",
    CONTROLLER_NODE: "fifo=50,wait=set",
    ROAD_NODE: "fifo=40",  # a starved road loses the run (road_timeout): just below the critical pair
    RECORDER_NODE: "nice=10",
}
TUNING_PRESETS = {"none": {}, "realtime": REALTIME_TUNING}

Progress = Callable[[str], None]


class GraphRunError(RigError):
    """The graph run failed; ``result`` holds what is known (exit codes, logs, plant summary)."""

    def __init__(self, message: str, result: "GraphRunResult") -> None:
        super().__init__(message)
        self.result = result


@dataclass
class NodeOutcome:
    name: str
    module: str
    pid: int
    log: Path
    returncode: int | None = None
    exited_early: bool = False  # before the launcher asked it to stop
    killed: bool = False  # needed SIGKILL


@dataclass
class GraphRunResult:
    scenario: str
    controller: str
    mode: str
    domain_id: int
    params_file: Path
    log_dir: Path
    record_dir: Path | None
    wall_time: float = 0.0
    nodes: dict[str, NodeOutcome] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)  # the plant's last RIG summary line
    failures: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)  # reported, not failures (a hung teardown)
    run_id: str = ""
    # an external controller (docs/controller_contract.md): the node that published the commands
    # and the ``controller`` field they carried, from the plant's summary
    controller_node: str = ""

    @property
    def ok(self) -> bool:
        return not self.failures

    @property
    def verdict(self) -> dict[str, Any]:
        """valid (bool), status, reasons: the plant's verdict plus every node failure."""
        plant = self.summary.get("verdict") or {}
        reasons = [f.splitlines()[0] for f in self.failures]
        for reason in plant.get("reasons", []):
            if not any(reason in r for r in reasons):
                reasons.append(reason)
        return {"valid": bool(plant.get("valid")) and not self.failures,
                "status": plant.get("status", "unknown"), "reasons": reasons}

    @property
    def verdict_with_controller(self) -> dict[str, Any]:
        """The verdict naming who commanded the valve (the node and its ``controller`` field)."""
        return {**self.verdict, "controller": self.controller, "controller_node": self.controller_node}

    @property
    def returncodes(self) -> dict[str, int | None]:
        return {name: n.returncode for name, n in self.nodes.items()}

    @property
    def invalid_only(self) -> bool:
        """Every node did its work and only the verdict's rules were broken (late commands, a
        trip, the road lost): an invalid run, which says so, rather than a failed one."""
        marks = ("run invalid: ", f"plant_node exited with code {PLANT_EXIT_INVALID} ")
        return bool(self.failures) and all(f.startswith(marks) for f in self.failures)


def default_wall_timeout(scenario: Scenario) -> float:
    if scenario.mode == "realtime":
        return STARTUP_ALLOWANCE + 1.5 * scenario.duration
    return STARTUP_ALLOWANCE + scenario.steps / MIN_STEPS_PER_SECOND


def _tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    kept = [line for line in text if not line.startswith("RIG progress")][-lines:]
    return "\n".join("    " + line for line in kept)


def _settled_code(
    outcome: NodeOutcome, code: int | None, result: GraphRunResult, say: Progress
) -> int | None:
    """The exit code a node meant: the one it declared before its DDS teardown, if the teardown
    then hung or crashed (its teardown guard exits 1, the launcher may have killed it); the
    work it had to do was done and flushed, so that is reported as a warning, not a failure."""
    try:
        declared = declared_exit_code(outcome.log.read_text(errors="replace"))
    except OSError:
        declared = None
    if declared is None or code is None or code == declared:
        return code
    warning = (f"{outcome.name} finished its work (exit code {declared}) but its DDS teardown hung or "
               f"failed (exit {code}, stacks in {outcome.log})")
    result.warnings.append(warning)
    say(f"warning: {warning}")
    return declared


class _PlantLog:
    """Reads the plant's log as it grows; keeps its RIG summary and forwards progress."""

    def __init__(self, path: Path, progress: Progress) -> None:
        self.path = path
        self.progress = progress
        self.offset = 0
        self.partial = ""
        self.started = False
        self.summary: dict[str, Any] = {}

    def poll(self) -> None:
        try:
            with self.path.open("r", errors="replace") as f:
                f.seek(self.offset)
                chunk = f.read()
                self.offset = f.tell()
        except OSError:
            return
        lines = (self.partial + chunk).split("\n")
        self.partial = lines.pop()
        for line in lines:
            if not line.startswith("RIG "):
                continue
            kind, _, payload = line[4:].partition(" ")
            try:
                record = json.loads(payload)
            except json.JSONDecodeError:
                continue
            if kind == "started":
                self.started = True
                self.progress(f"plant_node: running {record.get('steps')} steps")
            elif kind == "progress":
                self.started = True
                wall = record.get("wall_time") or 0.0
                speed = record["step"] / wall if wall else 0.0
                self.progress(
                    f"plant_node: t = {record['t']:.3f} / {record['duration']:.3f} s ({speed:.0f} steps/s; "
                    f"late {record['late_commands']}, rejected {record['rejected_commands']}, "
                    f"fallback {record['fallback_steps']})"
                )
            elif kind == "summary":
                self.summary = record


def resolve_tuning(process_tuning: str | Mapping[str, str] | None) -> dict[str, str]:
    """node -> RIG_PROCESS_TUNING text, from a preset name or a mapping; ``RigError`` if invalid."""
    if process_tuning is None:
        return {}
    if isinstance(process_tuning, str):
        if process_tuning not in TUNING_PRESETS:
            raise RigError(f"process_tuning preset must be one of {', '.join(TUNING_PRESETS)}, "
                           f"got {process_tuning!r}")
        return dict(TUNING_PRESETS[process_tuning])
    known = (*NODE_MODULES, RECORDER_NODE, VIEW_NODE)
    tuning = {}
    for node, text in process_tuning.items():
        if node not in known:
            raise RigError(f"process_tuning: unknown node {node!r}; the nodes are {', '.join(known)}")
        try:
            tuning[node] = ProcessTuning.parse(text).text()
        except ValueError as exc:
            raise RigError(f"process_tuning of {node}: {exc}") from None
    return tuning


def node_tuning(tuning: Mapping[str, str], name: str) -> str:
    """The tuning text of node ``name``: the view node, off the loop's path like the recorder, is
    tuned as the recorder unless named itself."""
    if name == VIEW_NODE and VIEW_NODE not in tuning:
        return tuning.get(RECORDER_NODE, "")
    return tuning.get(name, "")


def _started_line(name: str, pid: int, tuning: Mapping[str, str]) -> str:
    text = node_tuning(tuning, name)
    return f"started {name} (pid {pid}" + (f", {text})" if text else ")")


def _child_environment(domain_id: int, log_dir: Path) -> dict[str, str]:
    env = ros_process_environment(domain_id, log_dir / "ros")
    env[PARENT_PID_VARIABLE] = str(os.getpid())
    return env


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


# the ROS names (not the executables): a hand-started player is "player"
RIG_NODE_NAMES = (*NODE_MODULES, RECORDER_NODE, PLAYER_NODE)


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
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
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


def check_record_destination(record_dir: Path) -> None:
    """A bag directory must be new or empty, and creatable: checked before any node starts."""
    path = Path(record_dir)
    if path.exists() and not path.is_dir():
        raise RigError(f"record destination {path} exists and is not a directory")
    if path.is_dir() and any(path.iterdir()):
        raise RigError(f"record destination {path} is not empty (a bag is there?): choose a new directory")
    parent = path.parent if not path.exists() else path
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise RigError(f"record destination {path}: {parent} is not writable")


def view_topics(view: Mapping[str, Any] | None) -> frozenset[str]:
    """The topics a view started with these parameters subscribes to (its ``topics``, default all;
    the sampled copies of /plant/state and /controller/command on its default grid)."""
    from suspension_view.live_view import DEFAULT_MAX_RATE_HZ, VIEW_TOPICS, ViewError, view_subscriptions

    if view is None:
        return frozenset()
    topics = view.get("topics")
    served = str(topics).split() if topics is not None else list(VIEW_TOPICS)
    try:
        max_rate_hz = float(view.get("max_rate_hz", DEFAULT_MAX_RATE_HZ))
        return frozenset(view_subscriptions(served, max_rate_hz).values())
    except (TypeError, ValueError, ViewError):  # view_parameters refuses the value with its reason
        return frozenset(view_subscriptions(served, DEFAULT_MAX_RATE_HZ).values())


def with_startup_counts(sc: Scenario, with_recorder: bool,
                        with_view: bool | Collection[str] = False) -> Scenario:
    """The plant waits for every subscriber of /plant/state: a timer road has none, a recorder is one
    more (and an observer of /plant/timing, /clock and /rig/verdict); road and controller wait for
    the recorder on their topics too, so the bag starts at step 0 on every topic.

    The view node (``with_view``: True for its default topics, or the topics it subscribes to,
    ``view_topics``) is counted where it subscribes, or a plant or controller could take its match
    for the recorder's and start before the bag does: /plant/state at the plant; /controller/command
    and /controller/status (both: an observer; the command only: one more command reader) at the
    controller. A view of the status alone is not counted there (the controller counts status
    readers as observers of both topics). On its default grid the view reads the sampled copies
    instead (rig_topics.SAMPLED_COPIES), counted as ``startup_sample_readers`` of the plant and the
    controller. The rig so waits for the view *node* to start, never for a viewer to connect."""
    plant = sc.effective(PLANT_NODE)
    subscribers, observers = plant["startup_subscribers"], plant["startup_observers"]
    if subscribers and sc.effective(ROAD_NODE)["timing"] == "timer":
        subscribers -= 1
    road_readers = sc.effective(ROAD_NODE)["startup_subscribers"]
    controller_observers = sc.effective(CONTROLLER_NODE).get("startup_observers", 0)
    if with_recorder:
        subscribers, observers = subscribers + 1, observers + 1
        road_readers, controller_observers = road_readers + 1, controller_observers + 1
    controller_readers = sc.effective(CONTROLLER_NODE).get("startup_subscribers")
    viewed = (view_topics({}) if with_view is True else frozenset(with_view) if with_view else frozenset())
    if PLANT_STATE_TOPIC in viewed:
        subscribers += 1
    plant_samplers = plant.get("startup_sample_readers", 0) + (PLANT_STATE_SAMPLED in viewed)
    controller_samplers = (sc.effective(CONTROLLER_NODE).get("startup_sample_readers", 0)
                           + (CONTROLLER_COMMAND_SAMPLED in viewed))
    if {CONTROLLER_COMMAND_TOPIC, CONTROLLER_STATUS_TOPIC} <= viewed:
        controller_observers += 1
    elif CONTROLLER_COMMAND_TOPIC in viewed and controller_readers is not None:
        controller_readers += 1
    overrides: dict[str, Any] = {f"{PLANT_NODE}.startup_subscribers": subscribers,
                                 f"{PLANT_NODE}.startup_observers": observers,
                                 f"{ROAD_NODE}.startup_subscribers": road_readers}
    if "startup_observers" in sc.effective(CONTROLLER_NODE):
        overrides[f"{CONTROLLER_NODE}.startup_observers"] = controller_observers
    if plant_samplers:
        overrides[f"{PLANT_NODE}.startup_sample_readers"] = plant_samplers
    if controller_samplers and "startup_sample_readers" in sc.effective(CONTROLLER_NODE):
        overrides[f"{CONTROLLER_NODE}.startup_sample_readers"] = controller_samplers
    if controller_readers is not None and controller_readers != sc.effective(CONTROLLER_NODE).get(
            "startup_subscribers"):
        overrides[f"{CONTROLLER_NODE}.startup_subscribers"] = controller_readers
    return sc.with_overrides(overrides)


def plant_pipeline_steps(sc: Scenario) -> int:
    """d of the plant's timing (0 for same_period; ``auto`` is pipelined in realtime)."""
    plant = sc.effective(PLANT_NODE)
    timing = plant.get("timing", "same_period")
    if timing == "auto":
        timing = "pipelined" if plant["mode"] == "realtime" else "same_period"
    return int(plant["pipeline_steps"]) if timing == "pipelined" else 0


def with_pipeline(sc: Scenario) -> Scenario:
    """The controller plans for the plant's d and substeps (its commands say d, and a profile has one
    sub-command per substep; the plant rejects others)."""
    controller = sc.effective(CONTROLLER_NODE)
    overrides: dict[str, Any] = {}
    if "pipeline_steps" in controller:
        overrides[f"{CONTROLLER_NODE}.pipeline_steps"] = plant_pipeline_steps(sc)
    if "substeps" in controller:
        overrides[f"{CONTROLLER_NODE}.substeps"] = sc.effective(PLANT_NODE)["substeps"]
    return sc.with_overrides(overrides) if overrides else sc


def view_parameters(sc: Scenario, view: Mapping[str, Any]) -> dict[str, Any]:
    """The view node's parameters: ``view``'s (checked against its table) and the reference lines
    of the scenario's true plant (``graph_report.plant_facts``: travel limit, spool stop, theta*).
    ``RigError`` for an unknown or invalid one, or a host:port it could not listen on now."""
    from rig_runtime.node_parameters import check_values, spec_table
    from suspension_rig.graph_report import plant_facts
    from suspension_view.live_view import DEFAULT_HOST, DEFAULT_PORT, Reference, port_problem, view_node_specs

    facts = Reference.from_facts(plant_facts(sc))
    values: dict[str, Any] = {"travel_limit": facts.travel_limit, "spool_limit": facts.spool_limit,
                              "theta_true": facts.theta_true}
    try:
        values.update(check_values(spec_table(view_node_specs()), dict(view), VIEW_NODE))
    except ValueError as exc:
        raise RigError(f"view: {exc}") from None
    host, port = values.get("host", DEFAULT_HOST), values.get("port", DEFAULT_PORT)
    problem = port_problem(host, port) if port else ""
    if problem:
        raise RigError(f"view: {problem} (another viewer or rig running? choose another port)")
    return values


def with_run_id(sc: Scenario, run_id: str) -> Scenario:
    """Every node of the run (that knows the parameter) gets the same run id."""
    overrides = {f"{node}.run_id": run_id for node in NODE_MODULES if "run_id" in sc.effective(node)}
    return sc.with_overrides(overrides)


def run_scenario(
    scenario: Path | str | Mapping[str, Any] | Scenario,
    *,
    domain_id: int | str,
    record_dir: Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    progress: Progress | None = None,
    log_dir: Path | None = None,
    process_tuning: str | Mapping[str, str] | None = None,
    view: Mapping[str, Any] | None = None,
    external_controller: bool = False,
) -> GraphRunResult:
    """Run the graph until the plant finishes; ``GraphRunError`` if any node failed.

    ``overrides``: ``{"plant_node.alpha_scale": 1.05}`` or ``{"plant_node": {...}}`` (see
    ``Scenario.with_overrides``). ``log_dir``: where the params file and one log per node go (a
    new temporary directory if None). ``record_dir``: bag directory for the recorder.
    ``process_tuning``: a preset (``"realtime"``, ``"none"``) or node -> ``ProcessTuning`` text.
    ``domain_id``: 0..232, or ``"auto"`` for the first free domain (``result.domain_id`` says which).
    ``view``: also start the Foxglove live view (``view_node``) with these parameters, e.g.
    ``{"port": 8765}`` (host 127.0.0.1 unless given); its port is checked before any node starts.
    ``external_controller``: start no controller; the plant waits up to its ``startup_timeout``
    for one on ``domain_id`` (docs/controller_contract.md), the result and the bag name it.
    """
    say = progress or (lambda _message: None)
    if external_controller and domain_id == "auto":
        raise RigError("an external controller runs on a domain of its own choosing: give its "
                       "--domain-id (or ROS_DOMAIN_ID), not auto")
    if domain_id != "auto" and (isinstance(domain_id, bool) or not isinstance(domain_id, int)
                                or not 0 <= domain_id <= 232):
        raise RigError(f"domain_id must be an integer in 0..232 or 'auto', got {domain_id!r}")
    try:
        sc = resolve(scenario).with_overrides(overrides)
        with_recorder = record_dir is not None
        if with_recorder and importlib.util.find_spec(RECORDER_MODULE) is None:
            raise RigError(f"record_dir needs the recorder node {RECORDER_MODULE}, which is not installed")
        if with_recorder:
            check_record_destination(Path(record_dir))  # type: ignore[arg-type]
        run_id = new_run_id()
        sc = with_run_id(with_pipeline(with_startup_counts(sc, with_recorder, view_topics(view))), run_id)
        view_values = view_parameters(sc, view) if view is not None else None
    except ScenarioError as exc:
        raise RigError(str(exc)) from None
    tuning = resolve_tuning(process_tuning)
    auto = domain_id == "auto"
    domain_id, lock = claim_domain(domain_id, say, probe=auto)  # "auto" probed while choosing
    probe = None if auto else DomainProbe(domain_id)
    own_log_dir = not log_dir
    log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix=f"rig-{sc.name}-"))
    try:
        return _run_claimed(sc, run_id, domain_id, record_dir, log_dir, own_log_dir, tuning, say, probe,
                            view_values, external_controller)
    except DomainBusyError:
        if own_log_dir:
            shutil.rmtree(log_dir, ignore_errors=True)  # refused before any node ran: nothing to keep
        raise
    except KeyboardInterrupt:
        # the logs of an interrupted run are kept: the command line's last line names them, also
        # when a second Ctrl-C cut the orderly stop short
        raise KeyboardInterrupt(f"logs kept in {log_dir}") from None
    finally:
        if probe is not None:
            probe.cancel()
        lock.release()


def _run_claimed(
    sc: Scenario,
    run_id: str,
    domain_id: int,
    record_dir: Path | None,
    log_dir: Path,
    own_log_dir: bool,
    tuning: dict[str, str],
    say: Progress,
    probe: DomainProbe | None = None,
    view_values: Mapping[str, Any] | None = None,
    external_controller: bool = False,
) -> GraphRunResult:
    log_dir.mkdir(parents=True, exist_ok=True)
    params_file = sc.write_params_file(log_dir / f"{sc.name}.params.yaml")
    result = GraphRunResult(
        scenario=sc.name, controller=EXTERNAL if external_controller else sc.controller, mode=sc.mode,
        domain_id=domain_id, params_file=params_file, log_dir=log_dir,
        record_dir=Path(record_dir) if record_dir else None, run_id=run_id,
    )
    env = _child_environment(domain_id, log_dir)
    # a recorded run: the plant may wait at its end for a recorder that lags (RECORDER_FLUSH_LIMIT)
    recorder_allowance = RECORDER_FLUSH_LIMIT if record_dir else 0.0
    wall_timeout = sc.rig.wall_timeout or default_wall_timeout(sc) + recorder_allowance

    launches = graph_nodes(record_dir, view_values, controller=not external_controller)

    say(
        f"scenario {sc.name}: {sc.controller}, {sc.mode} at {sc.rate_hz:g} Hz for {sc.duration:g} s "
        f"({sc.steps} steps), ROS_DOMAIN_ID {domain_id}, run {run_id}, logs in {log_dir}"
    )
    processes: dict[str, subprocess.Popen] = {}
    started_at = time.monotonic()
    previous_sigterm = _sigterm_as_interrupt()
    gate = StartGate() if probe is not None else None
    try:
        for node in launches:
            name = node.name
            log_path = log_dir / f"{name}.log"
            cmd = [sys.executable, "-m", node.module, "--ros-args", "--params-file", str(params_file),
                   "-r", f"__node:={name}", *ros_arguments(node.parameters)]
            node_env = dict(env)
            node_env.pop(PROCESS_TUNING_VARIABLE, None)  # the option decides, not the caller's shell
            if node_tuning(tuning, name):
                node_env[PROCESS_TUNING_VARIABLE] = node_tuning(tuning, name)
            pass_fds: tuple[int, ...] = ()
            if gate is not None:
                node_env[START_GATE_VARIABLE] = str(gate.read_fd)
                pass_fds = (gate.read_fd,)
                gate.count += 1
            with log_path.open("w") as log:
                # own session: a Ctrl-C in the terminal reaches the launcher, which stops the
                # nodes in order instead of all of them dying at once
                proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=node_env,
                                        stdin=subprocess.DEVNULL, start_new_session=True, pass_fds=pass_fds)
            processes[name] = proc
            result.nodes[name] = NodeOutcome(name, node.module, proc.pid, log_path)
            if gate is None:
                say(_started_line(name, proc.pid, tuning))
            else:
                say(f"prepared {name} (pid {proc.pid}): importing, held at the start gate off the domain")
        if probe is not None and gate is not None:
            try:
                check_probe(domain_id, probe.result(), external_controller)
            except RigError:
                for proc in processes.values():  # held at the gate: they never joined the domain
                    proc.kill()
                    proc.wait(timeout=10)
                processes.clear()
                gate.close()
                raise
            gate.open()
            say(f"ROS_DOMAIN_ID {domain_id} is free: nodes released")
            for name, proc in processes.items():
                say(_started_line(name, proc.pid, tuning))
        if external_controller:
            say(external_controller_wait(sc, domain_id))
        _follow(sc, processes, result, wall_timeout, started_at, say)
        if external_controller:
            _name_external_controller(result, say)
    except KeyboardInterrupt:
        result.failures.append("interrupted (SIGINT/SIGTERM to the launcher): the rig was stopped")
        say("interrupted: stopping the rig")
        raise
    finally:
        if gate is not None:
            gate.close()
        try:
            _stop_all(processes, result, say)
            if not result.summary and PLANT_NODE in result.nodes:
                # a run stopped early (a node failed first): the plant's summary came at its stop
                plant_log = _PlantLog(result.nodes[PLANT_NODE].log, lambda _message: None)
                plant_log.poll()
                result.summary = plant_log.summary
        finally:
            _restore_sigterm(previous_sigterm)
            result.wall_time = time.monotonic() - started_at
            clean_fastdds_shm()
            check_bag_complete(result, sc.rate_hz)
            _record_verdict(result)
    if result.ok and not result.verdict["valid"]:
        result.failures.append("run invalid: " + "; ".join(result.verdict["reasons"]))
    if own_log_dir and result.ok:
        shutil.rmtree(log_dir, ignore_errors=True)  # nothing to look at after a valid run
    _check_outcome(result)
    return result


def external_controller_wait(sc: Scenario, domain_id: int) -> str:
    """The terminal line saying what the rig waits for when the controller is not its own."""
    timeout = sc.effective(PLANT_NODE)["startup_timeout"]
    return (f"waiting up to {timeout:g} s for an external controller on ROS_DOMAIN_ID {domain_id}: a node "
            f"subscribing to {PLANT_STATE_TOPIC} (PlantState) and publishing {CONTROLLER_COMMAND_TOPIC} "
            f"(ValveCommand), contract version {CONTRACT_VERSION} (docs/controller_contract.md)")


def _name_external_controller(result: GraphRunResult, say: Progress) -> None:
    """The external controller's node and ``controller`` field from the plant's summary."""
    nodes = result.summary.get("command_publishers") or []
    names = result.summary.get("controllers") or []
    result.controller_node = ", ".join(nodes)
    if names:
        result.controller = ", ".join(names)
    if nodes or names:
        say(f"external controller: node {result.controller_node or 'unknown'}, controller "
            f"{', '.join(names) or 'unnamed'}")


def _sigterm_as_interrupt() -> Any:
    """SIGTERM to the launcher stops the rig in order, as Ctrl-C does (main thread only)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def interrupt(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, interrupt)


def _restore_sigterm(previous: Any) -> None:
    if previous is not None:
        signal.signal(signal.SIGTERM, previous)


def _record_verdict(result: GraphRunResult) -> None:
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


def _follow(
    sc: Scenario,
    processes: dict[str, subprocess.Popen],
    result: GraphRunResult,
    wall_timeout: float,
    started_at: float,
    say: Progress,
) -> None:
    """Wait for the plant to exit, noting every other node that exits on its own."""
    plant_log = _PlantLog(result.nodes[PLANT_NODE].log, say)
    plant = processes[PLANT_NODE]
    while True:
        plant_log.poll()
        for name, proc in processes.items():
            outcome = result.nodes[name]
            if name == PLANT_NODE or outcome.exited_early or proc.poll() is None:
                continue
            outcome.exited_early = True
            outcome.returncode = _settled_code(outcome, proc.returncode, result, say)
            when = "while the plant was running" if plant_log.started else "before the run started"
            write_error = recorder_write_error(outcome.log) if name == RECORDER_NODE else ""
            if write_error:
                # a run whose bag cannot be written is lost: stop it in order, in one line
                message = f"recorder: {write_error}; the run was stopped"
                result.failures.append(message)
                say(f"{message} (the bag holds what was written before: rig repair {result.record_dir} "
                    "--out DIR rebuilds it elsewhere)")
                return
            meaning = NODE_EXIT_MEANINGS.get(outcome.returncode) if outcome.returncode is not None else None
            message = (f"{name} exited with code {outcome.returncode}"
                       f"{f' ({meaning})' if meaning else ''} {when}")
            result.failures.append(message + ("\n" + _tail(outcome.log) if _tail(outcome.log) else ""))
            if plant_log.started:
                say(f"{message}; the plant carries on with its fallback")
            else:
                say(f"{message}: stopping")
                return
        if plant.poll() is not None:
            plant_log.poll()
            result.summary = plant_log.summary
            code = _settled_code(result.nodes[PLANT_NODE], plant.returncode, result, say)
            result.nodes[PLANT_NODE].returncode = code
            if code == 0:
                s = result.summary
                say(
                    f"plant_node done: {s.get('step')} steps in {s.get('wall_time', 0.0):.2f} s "
                    f"({s.get('steps_per_second', 0.0):.0f} steps/s), late {s.get('late_commands')}, "
                    f"rejected {s.get('rejected_commands')}, fallback steps {s.get('fallback_steps')}"
                )
            else:
                meaning = PLANT_EXIT_MEANINGS.get(code, "see its log") if code is not None else "see its log"
                reasons = (result.summary.get("verdict") or {}).get("reasons") or []
                why = f"{meaning}: {'; '.join(reasons)}" if reasons else meaning
                result.failures.append(
                    f"plant_node exited with code {code} ({why})\n{_tail(result.nodes[PLANT_NODE].log)}"
                )
            return
        if time.monotonic() - started_at > wall_timeout:
            result.failures.append(
                f"plant_node did not finish within {wall_timeout:.0f} s (rig.wall_timeout); "
                f"last progress: {plant_log.summary or 'none'}\n{_tail(result.nodes[PLANT_NODE].log)}"
            )
            return
        time.sleep(POLL_PERIOD)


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


def _not_recorded() -> set[str]:
    """The topics the launcher's recorder leaves out (its ``exclude`` default)."""
    default = next(spec.default for spec in RECORDER_NODE_PARAMETERS if spec.name == "exclude")
    return {str(topic) for topic in default} if isinstance(default, tuple) else set()


def sent_by_nodes(result: GraphRunResult) -> dict[str, SentTopic]:
    """topic -> what the run's nodes (not the recorder) said at their exit they sent on it, for
    the topics the recorder records. A node that did not say (killed) adds nothing."""
    records = []
    for name, outcome in result.nodes.items():
        if name == RECORDER_NODE:
            continue
        try:
            sent = declared_sent(outcome.log.read_text(errors="replace"))
        except OSError:
            sent = None
        if sent:
            records.append({topic: SentTopic.from_record(entry) for topic, entry in sent.items()})
    left_out = _not_recorded()
    return {topic: sent for topic, sent in merge_sent(records).items() if topic not in left_out}


def _wait_for_recorder(recorder: subprocess.Popen, result: GraphRunResult, say: Progress) -> None:
    """Before the recorder's SIGINT: wait until it has received every message the other nodes
    said they sent, while its counts still grow (``RECORDER_STALL``), ``RECORDER_CATCH_UP_LIMIT``
    in all. A recorder that fell behind under load catches up here instead of being cut off."""
    expected = {topic: sent.count for topic, sent in sent_by_nodes(result).items()}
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


def check_bag_complete(result: GraphRunResult, rate_hz: float) -> None:
    """A closed bag that holds fewer messages than the nodes sent is a failure naming the topics
    and the step ranges missing (the verdict, metadata.yaml and the exit code then say invalid)."""
    bag = result.record_dir
    if bag is None or not (bag / "metadata.yaml").exists():
        return  # not closed: the recorder's failure says why
    sent = sent_by_nodes(result)
    if not sent:
        return
    from suspension_bags.errors import BagFormatError

    try:
        stamps = recorded_stamps(bag)
    except BagFormatError as exc:
        result.failures.append(f"the bag could not be checked for completeness: {exc}")
        return
    missing = incomplete_topics(sent, stamps, rate_hz)
    if missing:
        result.failures.append("bag incomplete: " + "; ".join(missing))


def _wait(processes: list[tuple[str, subprocess.Popen]], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    for _name, proc in processes:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return
        try:
            proc.wait(timeout=remaining)
        except subprocess.TimeoutExpired:
            return


def _send(running: list[tuple[str, subprocess.Popen]], sig: int) -> None:
    for _name, proc in running:
        try:
            proc.send_signal(sig)
        except ProcessLookupError:
            pass


def _stop_all(processes: dict[str, subprocess.Popen], result: GraphRunResult, say: Progress) -> None:
    """SIGINT every running node; SIGTERM, then SIGKILL, whatever is still there.

    The recorder goes last: the nodes wait for its acknowledgements of their last messages before
    they exit, and it drains what DDS still holds only after its SIGINT.
    """
    groups = stop_stages(list(processes))
    killed: list[tuple[str, subprocess.Popen]] = []
    for group in groups:
        running = [(n, processes[n]) for n in group if processes[n].poll() is None]
        if RECORDER_NODE in dict(running) and len(groups) > 1:
            _wait_for_recorder(processes[RECORDER_NODE], result, say)
        if running:
            say(f"stopping {', '.join(n for n, _ in running)}")
        for sig, timeout in ((signal.SIGINT, SIGINT_TIMEOUT), (signal.SIGTERM, SIGTERM_TIMEOUT)):
            running = [(n, p) for n, p in running if p.poll() is None]
            if not running:
                break
            if sig == signal.SIGTERM:
                # where it hangs: every rig process dumps its stacks into its log on this signal
                _send(running, STACK_DUMP_SIGNAL)
                time.sleep(STACK_DUMP_WAIT)
                say(f"{', '.join(n for n, _ in running)} still running {SIGINT_TIMEOUT:g} s after SIGINT:"
                    " stacks in the log, SIGTERM")
            _send(running, sig)
            _wait(running, timeout)
        for name, proc in running:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
                settled = _settled_code(result.nodes[name], proc.returncode, result, say)
                if settled != proc.returncode:
                    result.nodes[name].returncode = settled  # hung in its teardown after its work: a warning
                    continue
                result.nodes[name].killed = True
                result.failures.append(
                    f"{name} did not stop on SIGINT or SIGTERM and was killed (the stacks it hung in end"
                    f" its log)\n{_tail(result.nodes[name].log, STACK_TAIL_LINES)}"
                )
                killed.append((name, proc))
    for name, proc in processes.items():
        outcome = result.nodes[name]
        if outcome.returncode is None:
            outcome.returncode = _settled_code(outcome, proc.returncode, result, say)
            write_error = recorder_write_error(outcome.log) if name == RECORDER_NODE else ""
            if write_error:  # its summary or metadata.yaml did not fit: one line, no log tail
                result.failures.append(f"recorder: {write_error} (the bag was not finalised)")
            elif outcome.returncode != 0 and not outcome.killed and name != PLANT_NODE:
                result.failures.append(
                    f"{name} exited with code {outcome.returncode} when stopped\n{_tail(outcome.log)}"
                )


def _check_outcome(result: GraphRunResult) -> None:
    if result.ok:
        return
    first_lines = [f.splitlines()[0] for f in result.failures]
    # each failure's first line is in the summary line already: the detail adds only the logs' tails
    detail = "\n".join(f.split("\n", 1)[1] for f in result.failures if "\n" in f)
    if result.invalid_only:
        reasons = "; ".join((result.summary.get("verdict") or {}).get("reasons") or first_lines)
        summary = f"graph run of {result.scenario} is invalid: {reasons}"
    else:
        summary = f"graph run of {result.scenario} failed: {'; '.join(first_lines)}"
    raise GraphRunError(f"{summary} (logs kept in {result.log_dir})" + (f"\n{detail}" if detail else ""),
                        result)
