"""The fault matrix behind ``rig faults``: every promised fault, injected into the real node graph.

Each fault is a function ``fault_<name>(settings) -> FaultRow`` that runs the real graph (the
launcher ``run_scenario``, or ``rig graph run`` as a subprocess where the launcher itself is the
victim, or nodes started by hand where the launcher must be bypassed), injects its fault, and
checks what the rig promises for it (docs/reliability.md): a safe state, a complete (or
repairable) bag read back with the independent reader ``rosbags``, an honest verdict and exit
code, no process left behind. A row carries what the rig did, the figures measured (fallback
latency, samples recorded vs expected per topic, exit codes, verdict) and one ``Check`` per
promise; it passes only if every check does. A fault that does not behave as promised fails its
row: nothing here is relaxed to make a row pass.

Every fault runs in a temporary directory of its own (logs, params files, bags), removed at the
end unless ``FaultSettings.keep_dir`` is given, on a free ROS domain (``domain_id="auto"``: the
launcher's choice, or one fixed id for every fault, one fault at a time). The pids of every rig
process a fault started are checked at its end: one still running fails the row (and is killed,
by pid).

No rclpy here: the graph runs in other processes (the launcher's), so this module is core.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import yaml

from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.validity import POSITION_LIMIT, PRESSURE_LIMIT_FACTOR
from rig_runtime.node_parameters import PROCESS_TUNING_VARIABLE
from rig_runtime.rig_topics import RUN_VERDICT
from rig_runtime.ros_environment import ros_process_environment
from rig_runtime.ros_runtime import PARENT_PID_VARIABLE
from rig_runtime.run_identity import new_run_id
from rig_runtime.shm_cleanup import clean_fastdds_shm
from suspension_rig.errors import RigError
from suspension_rig.graph_nodes import NODE_MODULES, RECORDER_NODE
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE, Scenario, resolve

Progress = Callable[[str], None]

BASE_SCENARIO = "realtime_1khz_demo"  # the paper's bump at 0.5-0.75 s
# the faults' own loop, whatever the demo runs: I&I with the rig_1khz gains, one plain command per
# period and the mode's own timing (lockstep: same period, so a command acts in the step it answers;
# realtime: pipelined), so the steps the checks name and the figures stay comparable between versions
BASE_OVERRIDES = {"controller_node.controller": "ii", "controller_node.gain_set": "rig_1khz",
                  "controller_node.compensation": "none", "plant_node.timing": "auto"}
BUMP_START, BUMP_END = 0.5, 0.75  # [s] the base scenario's bump
KILL_AT = 0.51  # [s] sim time past which a victim is killed: just past the bump start, mid-bump
HOLD_KILL_AT = 0.55  # [s] the hold fault's kill: well into the bump, where the command is not 0 V
PROGRESS_INTERVAL = 0.01  # [s] the plant's progress lines in a fault run (the kill trigger)
NAN_AT = 0.3  # [s] the NaN fault's step, as a time
NAN_RUN_DURATION = 0.6  # [s] the NaN fault's two runs last at most this long
MIN_DURATION, MAX_DURATION = 0.8, 10.0  # [s] a run must reach past the bump start and its fallback
LATENCY_SLACK = 0.5  # [s] a fallback may come this long after command_timeout on a loaded machine
NODES_GONE_WITHIN = 2.0  # [s] after the launcher died (docs/reliability.md: "its nodes stop within 2 s")
# [s] after SIGTERM to the launcher, which stops the rig in order (each node flushes what its
# readers have not acknowledged; docs/reliability.md, "Constants")
ORDERLY_STOP_WITHIN = 10.0
PROCESS_EXIT_WAIT = 5.0  # [s] at a fault's end, for the processes it started to be gone
INTRUDER_AT = 0.3  # [s] sim time at which the second commander starts publishing
INTRUDER_RUN_DURATION = 3.0  # [s] its run: long enough in lockstep for the outsider to join mid-run
INTRUDER_VALUES = (1e30, -1e30, 1e308, -5.0)  # [V] finite and absurd, as an outside probe sent
INTRUDER_ROAD_VALUES = (0.5, -0.5)  # [m] road heights far off the run's bump
ABSURD_GAINS = (("ii.p1", 1e308), ("backstepping.c1", 1e308),
                ("adaptive_backstepping.adaptation_gain", 1e300))
HAND_RIG_TIMEOUT = 45.0  # [s] for two hand-started rigs on one domain to reach their end
SUBPROCESS_TIMEOUT = 120.0  # [s] any rig command line run by a fault
RECORDER = RECORDER_NODE
GRAPH_NODES = (ROAD_NODE, CONTROLLER_NODE, RECORDER, PLANT_NODE)
STEPPED_TOPICS = ("/plant/state", "/road", "/controller/command", "/controller/status", "/plant/timing",
                  "/clock")
VERDICT_TOPIC = RUN_VERDICT  # one per run
TOPIC_LABELS = {"/plant/state": "state", "/road": "road", "/controller/command": "command",
                "/controller/status": "status", "/plant/timing": "timing", "/clock": "clock",
                VERDICT_TOPIC: "verdict"}

_STARTED = re.compile(r"started (\S+) \(pid (\d+)")
_PREPARED = re.compile(r"prepared \w+ \(pid (\d+)\)")
_PROGRESS = re.compile(r"plant_node: t = ([0-9.eE+-]+) /")
_DOMAIN = re.compile(r"ROS_DOMAIN_ID (\d+)")
_LOG_LINE = re.compile(r"^\[(\w+)\] \[(\d+(?:\.\d+)?)\] \[[^\]]*\]: (.*)$")


# --- rows ---

@dataclass
class Check:
    """One promise checked: ``ok`` and what was seen."""

    what: str
    ok: bool
    detail: str = ""


@dataclass
class FaultRow:
    """One fault of the matrix: what was promised, what the rig did, the figures, pass or fail."""

    fault: str
    title: str
    promise: str
    did: str = ""
    figures: dict[str, Any] = field(default_factory=dict)
    checks: list[Check] = field(default_factory=list)
    wall_time: float = 0.0  # [s]
    pids: dict[str, int] = field(default_factory=dict)  # every rig process the fault started
    error: str = ""  # the fault could not be run (the row fails)
    values: dict[str, Any] = field(default_factory=dict)  # the figures as numbers, for tests and JSON

    @property
    def passed(self) -> bool:
        return bool(self.checks) and not self.error and all(c.ok for c in self.checks)

    def failed_checks(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def figures_text(self) -> str:
        return "; ".join(f"{k} {_figure(v)}" for k, v in self.figures.items())

    def as_dict(self) -> dict[str, Any]:
        return {
            "fault": self.fault, "title": self.title, "promise": self.promise, "did": self.did,
            "figures": self.figures, "passed": self.passed, "wall_time": round(self.wall_time, 2),
            "checks": [{"what": c.what, "ok": c.ok, "detail": c.detail} for c in self.checks],
            "pids": self.pids, "error": self.error, "values": self.values,
        }


def _figure(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.4g}"
    return str(value)


@dataclass(frozen=True)
class FaultSettings:
    """How the matrix runs: sim duration of each run, the ROS domain, where logs go, progress."""

    duration: float = 1.0  # [s] sim time of every run (1 kHz lockstep unless the fault says)
    domain_id: int | str = "auto"
    keep_dir: Path | None = None  # keep every fault's logs and bags in keep_dir/<fault>
    progress: Progress | None = None
    # [s] the orphans' promise after a SIGKILLed launcher: `rig faults` checks the 2 s the rig
    # promises; the test suite checks the mechanism with a looser bound (a shared, loaded CI machine
    # is no place for a timed assertion: 2.38 s was seen there with 34 % steal)
    orphans_gone_within: float = NODES_GONE_WITHIN

    def __post_init__(self) -> None:
        if not (isinstance(self.orphans_gone_within, (int, float)) and self.orphans_gone_within > 0):
            raise RigError(f"orphans_gone_within must be a positive number of seconds, "
                           f"got {self.orphans_gone_within!r}")
        d = self.duration
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not MIN_DURATION <= d <= MAX_DURATION:
            raise RigError(f"duration must be a number of seconds in {MIN_DURATION:g}..{MAX_DURATION:g} "
                           f"(the faults strike at {KILL_AT:g} s), got {d!r}")
        dom = self.domain_id
        if dom != "auto" and (isinstance(dom, bool) or not isinstance(dom, int) or not 0 <= dom <= 232):
            raise RigError(f"domain_id must be 'auto' or an integer in 0..232, got {dom!r}")


@dataclass(frozen=True)
class Fault:
    name: str
    title: str
    promise: str
    how: str  # how it is injected and checked (docs/reliability.md)
    run: Callable[[FaultSettings], FaultRow]


# --- processes ---

def _start_time(pid: int) -> str | None:
    """The kernel's start time of ``pid`` (tells a reused pid apart); None if there is none."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[-1].split()
    if fields and fields[0] in ("Z", "X"):
        return None  # a zombie is gone: it only waits to be reaped
    return fields[19] if len(fields) > 19 else "?"


def _alive(pid: int, started: str | None) -> bool:
    now = _start_time(pid)
    if now is None:
        if not Path("/proc").is_dir():  # not Linux: the best there is
            try:
                os.kill(pid, 0)
            except OSError:
                return False
            return True
        return False
    return started is None or now == started


def _ros_environment(domain_id: int, log_dir: Path) -> dict[str, str]:
    env = ros_process_environment(domain_id)
    env.update(ROS_LOG_DIR=str(log_dir), RCUTILS_COLORIZED_OUTPUT="0")
    env.pop(PROCESS_TUNING_VARIABLE, None)
    return env


def _log_lines(path: Path) -> list[tuple[float, str, str]]:
    """(wall time [s since the epoch], severity, message) of every ROS log line in a node's log."""
    out: list[tuple[float, str, str]] = []
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return out
    for line in text.splitlines():
        m = _LOG_LINE.match(line)
        if m:
            out.append((float(m.group(2)), m.group(1), m.group(3)))
    return out


def _first_log(path: Path, needle: str) -> tuple[float, str] | None:
    for when, _severity, message in _log_lines(path):
        if needle in message:
            return when, message
    return None


# --- bags, read with the independent reader ---

@dataclass
class BagContents:
    readable: bool
    error: str = ""
    messages: dict[str, list[Any]] = field(default_factory=dict)  # topic -> decoded messages
    custom_data: dict[str, str] = field(default_factory=dict)
    metadata_present: bool = False

    def steps(self, topic: str) -> list[int]:
        out = []
        for msg in self.messages.get(topic, []):
            step = getattr(msg, "step", None)
            if step is None:
                step = getattr(msg, "state_step", None)
            if step is not None:
                out.append(int(step))
        return out

    def count(self, topic: str) -> int:
        return len(self.messages.get(topic, []))


def read_bag(bag: Path) -> BagContents:
    """Every message of ``bag`` decoded by ``rosbags`` (the rig's types from the bag's own schemas)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from suspension_bags.errors import BagFormatError
    from suspension_bags.metadata import read_custom_data

    bag = Path(bag)
    contents = BagContents(readable=False, metadata_present=(bag / "metadata.yaml").is_file())
    if contents.metadata_present:
        try:
            contents.custom_data = read_custom_data(bag)
        except BagFormatError as exc:  # names the file and why (not UTF-8, not YAML, not rosbag2)
            contents.error = f"metadata.yaml: {exc}"
    try:
        typestore = get_typestore(Stores.ROS2_JAZZY)
        with Reader(bag) as reader:
            types: dict[str, Any] = {}
            for connection in reader.connections:
                if connection.msgtype.startswith("suspension_interfaces/"):
                    types.update(get_types_from_msg(connection.msgdef.data, connection.msgtype))
            typestore.register(types)
            for connection, _timestamp, raw in reader.messages():
                contents.messages.setdefault(connection.topic, []).append(
                    typestore.deserialize_cdr(raw, connection.msgtype))
    except Exception as exc:  # noqa: BLE001 (any failure of the reader means: not readable)
        contents.error = f"rosbags: {type(exc).__name__}: {exc}".splitlines()[0]
        return contents
    contents.readable = True
    return contents


def samples_figure(contents: BagContents, expected_steps: int) -> str:
    """``state 1001/1001, road 560/1001, ...``: distinct steps recorded vs expected per topic (steps
    0..N); repeats (a state re-sent while the plant waited, and its answer) are counted apart."""
    parts = []
    for topic in (*STEPPED_TOPICS, VERDICT_TOPIC):
        expected = 1 if topic == VERDICT_TOPIC else expected_steps + 1
        count = contents.count(topic)
        distinct = len(set(contents.steps(topic))) if topic != VERDICT_TOPIC else count
        repeats = f" (+{count - distinct} repeated)" if count > distinct and topic != "/clock" else ""
        parts.append(f"{TOPIC_LABELS[topic]} {distinct if topic != '/clock' else count}/{expected}{repeats}")
    return ", ".join(parts)


def _contiguous_from_zero(steps: Iterable[int]) -> tuple[bool, int]:
    """(the distinct steps are exactly 0..last, last step); (True, -1) for none. A repeated step (a
    re-sent state) is no gap."""
    ordered = sorted(set(steps))
    if not ordered:
        return True, -1
    return ordered == list(range(ordered[-1] + 1)), ordered[-1]


def physical_state(states: Sequence[Any], params: PlantParameters | None = None) -> tuple[bool, str]:
    """Are the recorded states physical? (finite; travel within the stroke; validity's bounds)."""
    params = params or PlantParameters()
    if not states:
        return False, "no states recorded"
    worst_travel = worst_pressure = worst_spool = worst_position = 0.0
    for s in states:
        values = (s.body_position, s.body_velocity, s.wheel_position, s.wheel_velocity, s.load_pressure,
                  s.spool_position)
        if not all(math.isfinite(v) for v in values):
            return False, f"non-finite state at step {s.step}"
        worst_travel = max(worst_travel, abs(s.body_position - s.wheel_position))
        worst_position = max(worst_position, abs(s.body_position), abs(s.wheel_position))
        worst_pressure = max(worst_pressure, abs(s.load_pressure) / params.p_s)
        worst_spool = max(worst_spool, abs(s.spool_position))
    text = (f"max |travel| {worst_travel:.4f} m (limit {params.travel_limit:g}), max |P_L| "
            f"{worst_pressure:.2f} P_s, max |spool| {worst_spool * 1e3:.2f} mm (stop "
            f"{params.spool_limit * 1e3:g})")
    ok = (worst_travel <= params.travel_limit and worst_position <= POSITION_LIMIT
          and worst_pressure <= PRESSURE_LIMIT_FACTOR and worst_spool <= params.spool_limit * (1 + 1e-9))
    return ok, text


def summary_physical(summary: Mapping[str, Any], params: PlantParameters | None = None) -> tuple[bool, str]:
    """The same from the plant's own summary (runs without a bag): not diverged, travel in the stroke."""
    params = params or PlantParameters()
    if not summary:
        return False, "no plant summary"
    travel = float(summary.get("max_abs_travel", math.nan))
    diverged = bool(summary.get("diverged"))
    ok = not diverged and math.isfinite(travel) and travel <= params.travel_limit
    return ok, f"max |travel| {travel:.4f} m (limit {params.travel_limit:g}), diverged {diverged}"


# --- one fault's session: temp dir, domain, pids, progress ---

class _Watch:
    """The launcher's progress lines: node pids, the plant's sim time; kills a victim on cue."""

    def __init__(self, session: "_Session", echo: bool = True) -> None:
        self.session = session
        self.echo = echo
        self.pids: dict[str, int] = {}
        self.t: float | None = None
        self.domain_id: int | None = None
        self.lines: list[str] = []
        self.killed: dict[str, tuple[float, float | None]] = {}  # name -> (wall time, sim time)
        self._actions: list[tuple[Callable[["_Watch"], bool], Callable[["_Watch"], None]]] = []

    def when(self, condition: Callable[["_Watch"], bool], action: Callable[["_Watch"], None]) -> None:
        self._actions.append((condition, action))

    def kill_at(self, t: float, name: str, sig: int = signal.SIGKILL) -> None:
        self.when(lambda w: w.t is not None and w.t >= t and name in w.pids, lambda w: w.kill(name, sig))

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        pid = self.pids[name]
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            self.session.say(f"{name} (pid {pid}) was already gone when it was to be killed")
            return
        self.killed[name] = (time.time(), self.t)
        self.session.say(f"injected: {signal.Signals(sig).name} to {name} (pid {pid}) at t = {self.t} s")

    def __call__(self, message: str) -> None:
        self.lines.append(message)
        m = _STARTED.search(message)
        if m:
            self.pids[m.group(1)] = int(m.group(2))
            self.session.track(m.group(1), int(m.group(2)))
        m = _PROGRESS.search(message)
        if m:
            self.t = float(m.group(1))
        elif self.echo:
            self.session.say(message)
        m = _DOMAIN.search(message)
        if m and self.domain_id is None:
            self.domain_id = int(m.group(1))
        pending = []
        for condition, action in self._actions:
            if condition(self):
                action(self)
            else:
                pending.append((condition, action))
        self._actions = pending


@dataclass
class _GraphRun:
    result: Any  # GraphRunResult | None
    error: Exception | None
    watch: _Watch

    @property
    def first_line(self) -> str:
        return str(self.error).splitlines()[0] if self.error else ""

    @property
    def summary(self) -> dict[str, Any]:
        return dict(self.result.summary) if self.result is not None else {}

    def exit_code(self, node: str) -> int | None:
        if self.result is None or node not in self.result.nodes:
            return None
        return self.result.nodes[node].returncode


class _Session:
    """One fault: its own directory, domain and processes; leaves nothing behind."""

    def __init__(self, fault: Fault, settings: FaultSettings) -> None:
        self.fault = fault
        self.settings = settings
        self.row = FaultRow(fault.name, fault.title, fault.promise)
        self._started: dict[str, tuple[int, str | None]] = {}
        self._own_dir = settings.keep_dir is None
        self.dir = Path(".")
        self._t0 = 0.0

    def __enter__(self) -> "_Session":
        self._t0 = time.monotonic()
        if self._own_dir:
            self.dir = Path(tempfile.mkdtemp(prefix=f"rig-faults-{self.fault.name}-"))
        else:
            self.dir = Path(self.settings.keep_dir) / self.fault.name  # type: ignore[arg-type]
            if self.dir.exists():
                shutil.rmtree(self.dir)
            self.dir.mkdir(parents=True)
        return self

    def __exit__(self, exc_type: Any, exc: BaseException | None, _tb: Any) -> bool:
        if exc is not None and not isinstance(exc, (KeyboardInterrupt, SystemExit)):
            self.row.error = f"the fault could not be run: {type(exc).__name__}: {exc}".splitlines()[0]
        try:
            self._check_processes_gone()
        finally:
            clean_fastdds_shm()  # the victims' shared-memory segments
            if self._own_dir:
                shutil.rmtree(self.dir, ignore_errors=True)
            self.row.wall_time = time.monotonic() - self._t0
        return exc is not None and not isinstance(exc, (KeyboardInterrupt, SystemExit))

    # helpers
    def say(self, message: str) -> None:
        if self.settings.progress:
            self.settings.progress(f"{self.fault.name}: {message}")

    def check(self, what: str, ok: bool, detail: str = "") -> bool:
        self.row.checks.append(Check(what, bool(ok), detail))
        if not ok:
            self.say(f"FAILED: {what}: {detail}")
        return bool(ok)

    def figure(self, name: str, value: Any) -> None:
        self.row.figures[name] = value

    def value(self, **values: Any) -> None:
        self.row.values.update(values)

    def track(self, name: str, pid: int) -> None:
        key = name if name not in self._started else f"{name}#{len(self._started)}"
        self._started[key] = (pid, _start_time(pid))
        self.row.pids[key] = pid

    def running(self, names: Iterable[str] | None = None) -> list[str]:
        wanted = set(names) if names is not None else None
        return [n for n, (pid, st) in self._started.items()
                if (wanted is None or n in wanted) and _alive(pid, st)]

    def _check_processes_gone(self) -> None:
        deadline = time.monotonic() + PROCESS_EXIT_WAIT
        left = self.running()
        while left and time.monotonic() < deadline:
            time.sleep(0.1)
            left = self.running()
        for name in left:  # ours, by pid: kill it so that the next fault starts clean
            pid, _st = self._started[name]
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        detail = (f"still running {PROCESS_EXIT_WAIT:g} s after the fault's end (killed now): "
                  + ", ".join(f"{n} (pid {self._started[n][0]})" for n in left)) if left else \
            f"all {len(self._started)} processes gone"
        self.check("no rig process left", not left, detail)

    # the graph
    def scenario(self, overrides: Mapping[str, Any] | None = None, mode: str = "lockstep",
                 tag: str = "") -> Scenario:
        base = resolve(BASE_SCENARIO)
        sc = base.with_overrides({**BASE_OVERRIDES, "plant_node.mode": mode,
                                  "duration": float(self.settings.duration),
                                  "plant_node.progress_interval": PROGRESS_INTERVAL, **(overrides or {})})
        # the fault's own name: its logs and any launcher temp dir say which fault they belong to
        return replace(sc, name=f"faults_{self.fault.name}{tag}", path=None)

    def scenario_file(self, sc: Scenario) -> Path:
        """The scenario as a file, for ``rig graph run`` in a subprocess."""
        doc = {"rig": {"description": f"rig faults: {self.fault.title}"}, **sc.params_document()}
        path = self.dir / f"{sc.name}.yaml"
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        return path

    def domain(self) -> int | str:
        return self.settings.domain_id

    def concrete_domain(self) -> int:
        """A domain id for a process that needs a number: the given one, or a free one (probed)."""
        if self.settings.domain_id != "auto":
            return int(self.settings.domain_id)
        from suspension_rig.launcher import claim_domain

        domain_id, lock = claim_domain("auto", lambda _m: None)
        lock.release()  # the launcher in the subprocess takes it
        return domain_id

    def run_graph(self, sc: Scenario, watch: _Watch, record: bool, tag: str = "",
                  domain_id: int | str | None = None, record_dir: Path | None = None,
                  process_tuning: str | None = None) -> _GraphRun:
        from suspension_rig.launcher import GraphRunError, run_scenario

        bag = (record_dir or self.dir / f"bag{tag}") if record else None
        try:
            result = run_scenario(sc, domain_id=self.domain() if domain_id is None else domain_id,
                                  record_dir=bag, progress=watch, log_dir=self.dir / f"logs{tag}",
                                  process_tuning=process_tuning)
            run = _GraphRun(result, None, watch)
        except GraphRunError as exc:
            run = _GraphRun(exc.result, exc, watch)
        except RigError as exc:  # refused before starting anything
            run = _GraphRun(None, exc, watch)
        if run.result is not None:
            for name, outcome in run.result.nodes.items():
                if name not in self.row.pids:
                    self.track(name, outcome.pid)
        return run

    def log(self, node: str, tag: str = "") -> Path:
        return self.dir / f"logs{tag}" / f"{node}.log"

    def bag(self, tag: str = "") -> Path:
        return self.dir / f"bag{tag}"

    def start_process(self, name: str, argv: Sequence[str], env: Mapping[str, str], log: Path,
                      watchdog: bool = True) -> subprocess.Popen:
        log.parent.mkdir(parents=True, exist_ok=True)
        env = dict(env)
        if watchdog:  # the launcher's watchdog: they stop if this process dies
            env[PARENT_PID_VARIABLE] = str(os.getpid())
        with log.open("w") as stream:
            proc = subprocess.Popen(list(argv), stdout=stream, stderr=subprocess.STDOUT, env=env,
                                    stdin=subprocess.DEVNULL, start_new_session=True)
        self.track(name, proc.pid)
        return proc

    def node_command(self, node: str, params_file: Path) -> list[str]:
        return [sys.executable, "-m", NODE_MODULES[node], "--ros-args", "--params-file", str(params_file),
                "-r", f"__node:={node}"]


def _stop(proc: subprocess.Popen, timeout: float = 8.0) -> int:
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


def _rig_cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "suspension_rig.cli", *args]


def _verdict_text(verdict: Mapping[str, Any]) -> str:
    """``invalid (first reason, shortened; +N more)``."""
    if not verdict:
        return "none"
    reasons = list(verdict.get("reasons") or [])
    text = "valid" if verdict.get("valid") else "invalid"
    if reasons:
        first = reasons[0] if len(reasons[0]) <= 110 else reasons[0][:107] + "..."
        text += f" ({first}" + (f"; +{len(reasons) - 1} more" if len(reasons) > 1 else "") + ")"
    return text


def _plant_verdict(run: _GraphRun) -> dict[str, Any]:
    return dict(run.summary.get("verdict") or {})


def _check_injected(s: _Session, watch: _Watch, victim: str, start: float, end: float) -> bool:
    hit = watch.killed.get(victim)
    t = hit[1] if hit else None
    s.value(kill_t=t)
    s.figure("killed at t", "never" if t is None else f"{t:.3f} s")
    return s.check(f"fault injected: {victim} killed at {start:g} <= t < {end:g} s",
                   t is not None and start <= t < end,
                   "never killed (the plant's progress did not reach the kill time)" if t is None
                   else f"killed at t = {t:.3f} s")


def _check_bag_complete(s: _Session, contents: BagContents, steps: int, what: str = "complete bag") -> None:
    complete, last = _contiguous_from_zero(contents.steps("/plant/state"))
    s.value(bag_readable=contents.readable, bag_last_state=last, bag_states_contiguous=complete)
    s.check(f"{what}: rosbags reads every message, /plant/state steps 0..{steps}",
            contents.readable and complete and last == steps,
            contents.error if not contents.readable else
            f"/plant/state steps 0..{last}, contiguous {complete}")


def _check_bag_verdict(s: _Session, contents: BagContents, needle: str = "") -> None:
    verdict = contents.custom_data.get("rig.verdict", "")
    reasons = contents.custom_data.get("rig.verdict_reasons", "")
    try:
        count = len(json.loads(reasons)) if reasons else 0
    except json.JSONDecodeError:
        count = -1
    s.figure("verdict in bag", f"{verdict or 'none'} ({count} reasons)" if verdict else "none")
    s.value(bag_verdict=verdict, bag_verdict_reasons=reasons)
    s.check("the bag's metadata says invalid" + (f" ({needle})" if needle else ""),
            verdict == "invalid" and needle.lower() in reasons.lower(),
            f"rig.verdict {verdict or 'missing'}, reasons {reasons or 'missing'}")


def _state_by_step(contents: BagContents) -> dict[int, Any]:
    return {int(m.step): m for m in contents.messages.get("/plant/state", [])}


# --- the faults ---

def fault_road_killed(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["road_killed"], settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "zero"})
        steps = sc.steps
        watch = _Watch(s)
        watch.kill_at(KILL_AT, ROAD_NODE)
        run = s.run_graph(sc, watch, record=True)
        if not _check_injected(s, watch, ROAD_NODE, BUMP_START, BUMP_END):
            return s.row
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        road_steps = contents.steps("/road")
        last_road = max(road_steps) if road_steps else -1
        states = _state_by_step(contents)
        lost = _first_log(s.log(PLANT_NODE), "road lost")
        # the plant names the first step it had no sample for; the bag may end earlier, since DDS
        # cannot re-send to the recorder what a killed writer still had queued (the controller-kill
        # fault sees the same for commands), so the plant's own account says where holding began
        match = re.search(r"no road sample for step (\d+)", lost[1]) if lost else None
        first_missing = int(match.group(1)) if match else last_road + 1
        last_had = first_missing - 1
        # state k carries the road height the plant held over step k-1: from state j + 1 on, past the
        # last sample j, every state must show the same height r_j + r'_j dt (held, rate 0), never a ramp
        held = [states[k].road_height for k in sorted(states) if k >= last_had + 1]
        by_step = {int(m.step): m for m in contents.messages.get("/road", [])}
        last_sample = by_step.get(last_had)
        expected = (last_sample.height + last_sample.height_rate / sc.rate_hz) if last_sample else math.nan
        spread = (max(held) - min(held)) if held else math.nan
        s.value(last_road_step=last_road, plant_last_road_step=last_had, held_road=expected,
                held_spread=spread, held_states=len(held))
        s.figure("road held", f"{held[0] if held else math.nan:.5f} m from step {last_had + 1} "
                              f"({len(held)} steps, spread {spread:.1e} m); the bag's road ends at step "
                              f"{last_road}")
        s.check("the plant holds the last road height with zero rate (never extrapolates)",
                bool(held) and spread == 0.0
                and (last_sample is None or abs(held[0] - expected) <= 1e-12),
                f"{len(held)} states after the plant's last road sample (step {last_had}); heights "
                f"{min(held) if held else math.nan:.6f}..{max(held) if held else math.nan:.6f} m"
                + (f", that sample gives {expected:.6f} m" if last_sample else
                   f" (the bag ends at road step {last_road})"))
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        killed_wall = watch.killed[ROAD_NODE][0]
        if lost:
            s.figure("fallback latency", f"{lost[0] - killed_wall:.3f} s (kill -> 'road lost')")
            s.value(latency_s=lost[0] - killed_wall)
        verdict = run.result.verdict if run.result is not None else {}
        s.value(plant_exit=run.exit_code(PLANT_NODE), launcher_failed=run.error is not None,
                valid=verdict.get("valid"))
        s.figure("exit", f"plant_node {run.exit_code(PLANT_NODE)}, launcher "
                         + ("GraphRunError (rig graph run exits 1)" if run.error else "success"))
        s.figure("verdict", _verdict_text(verdict))
        s.check("the run is reported INVALID: road lost",
                bool(verdict) and not verdict["valid"] and any("road" in r for r in verdict["reasons"]),
                _verdict_text(verdict))
        s.check("the launcher reports failure (non-zero exit)", run.error is not None
                and run.exit_code(PLANT_NODE) not in (0, None),
                run.first_line or "the launcher reported success")
        _check_bag_complete(s, contents, steps)
        _check_bag_verdict(s, contents, "road")
        s.row.did = (f"road_node SIGKILLed at t = {watch.killed[ROAD_NODE][1]:.3f} s; the plant used its "
                     f"lookahead up to step {last_had}, then held the road at "
                     f"{held[0] if held else math.nan:.4f} m with rate 0"
                     + (f"; '{lost[1][:60]}'" if lost else "") + f"; launcher: {run.first_line[:110]}")
    return s.row


def fault_controller_killed(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["controller_killed"], settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "zero"})
        steps = sc.steps
        timeout = float(sc.effective(PLANT_NODE)["command_timeout"])
        watch = _Watch(s)
        watch.kill_at(KILL_AT, CONTROLLER_NODE)
        run = s.run_graph(sc, watch, record=True)
        if not _check_injected(s, watch, CONTROLLER_NODE, 0.0, sc.duration):
            return s.row
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        states = _state_by_step(contents)
        flagged = sorted(k - 1 for k, m in states.items() if m.command_fallback)  # state k+1: step k
        first = flagged[0] if flagged else None
        commands = contents.steps("/controller/command")
        last_command = max(commands) if commands else -1
        tail_ok = first is not None and flagged == list(range(first, steps)) and all(
            states[k + 1].applied_command == 0.0 for k in flagged)
        s.check("after the controller died every step is on the zero fallback (0 V)", tail_ok,
                f"fallback steps {first}..{flagged[-1] if flagged else None} ({len(flagged)}), "
                f"last command received for step {last_command}")
        lost = _first_log(s.log(PLANT_NODE), "controller lost")
        latency = lost[0] - watch.killed[CONTROLLER_NODE][0] if lost else math.nan
        s.value(first_fallback_step=first, last_command_step=last_command, latency_s=latency,
                command_timeout=timeout, fallback_steps=len(flagged))
        s.figure("fallback latency", f"{latency:.3f} s (kill -> 'controller lost'; command_timeout "
                                     f"{timeout:g} s), step {first}")
        s.check(f"the fallback starts within command_timeout {timeout:g} s (+{LATENCY_SLACK:g} s)",
                lost is not None and 0.0 <= latency <= timeout + LATENCY_SLACK,
                f"kill -> first fallback {latency:.3f} s" if lost
                else "no 'controller lost' in the plant log")
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        verdict = run.result.verdict if run.result is not None else {}
        s.figure("exit", f"plant_node {run.exit_code(PLANT_NODE)}, controller_node "
                         f"{run.exit_code(CONTROLLER_NODE)}, launcher "
                         + ("GraphRunError (rig graph run exits 1)" if run.error else "success"))
        s.figure("verdict", _verdict_text(verdict))
        s.value(plant_exit=run.exit_code(PLANT_NODE), launcher_failed=run.error is not None,
                message=run.first_line)
        s.check("the launcher fails with a clear message naming controller_node",
                run.error is not None and "controller_node exited with code -9" in run.first_line,
                run.first_line or "the launcher reported success")
        _check_bag_complete(s, contents, steps)
        _check_bag_verdict(s, contents, "fallback")
        s.row.did = (f"controller_node SIGKILLed at t = {watch.killed[CONTROLLER_NODE][1]:.3f} s; plant on "
                     f"0 V from step {first} ({latency:.2f} s after the kill); launcher: "
                     f"{run.first_line[:110]}")
    return s.row


def fault_plant_killed(settings: FaultSettings) -> FaultRow:
    from suspension_bags.errors import BagFormatError
    from suspension_bags.repair import repair_bag

    with _Session(FAULTS["plant_killed"], settings) as s:
        sc = s.scenario()
        steps = sc.steps
        watch = _Watch(s)
        watch.kill_at(KILL_AT, PLANT_NODE)
        run = s.run_graph(sc, watch, record=True)
        if not _check_injected(s, watch, PLANT_NODE, 0.0, sc.duration):
            return s.row
        left = s.running([ROAD_NODE, CONTROLLER_NODE, RECORDER])
        s.value(left_after_return=left, message=run.first_line)
        s.check("the other nodes stopped when the launcher returned", not left,
                "still running: " + ", ".join(left) if left else "road, controller, recorder gone")
        codes = run.result.returncodes if run.result is not None else {}
        s.figure("exit", ", ".join(f"{n} {c}" for n, c in codes.items())
                 + (", launcher GraphRunError" if run.error else ", launcher success"))
        s.check("the launcher reports the failure naming plant_node",
                run.error is not None and "plant_node exited with code -9" in run.first_line,
                run.first_line or "the launcher reported success")
        contents = read_bag(s.bag())
        repaired = ""
        if not contents.readable:
            try:
                report = repair_bag(s.bag())
                repaired = f"repaired ({report.messages_recovered} messages)"
            except BagFormatError as exc:
                repaired = f"repair failed: {exc}"
            contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        s.figure("bag", "readable as recorded" if not repaired else repaired)
        s.value(repaired=bool(repaired))
        complete, last = _contiguous_from_zero(contents.steps("/plant/state"))
        s.value(bag_readable=contents.readable, bag_last_state=last, bag_states_contiguous=complete)
        s.check("the bag is readable (rosbags), /plant/state contiguous from step 0",
                contents.readable and complete and last >= 0,
                contents.error or f"/plant/state 0..{last}, contiguous {complete}")
        if contents.metadata_present:
            _check_bag_verdict(s, contents, "plant_node")
        s.row.did = (f"plant_node SIGKILLed at t = {watch.killed[PLANT_NODE][1]:.3f} s; launcher stopped the "
                     f"others, bag {'readable' if not repaired else repaired} up to step {last}; "
                     f"launcher: {run.first_line[:110]}")
    return s.row


def fault_recorder_killed(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["recorder_killed"], settings) as s:
        sc = s.scenario()
        steps = sc.steps
        watch = _Watch(s)
        watch.kill_at(KILL_AT, RECORDER)
        run = s.run_graph(sc, watch, record=True)
        if not _check_injected(s, watch, RECORDER, 0.0, sc.duration):
            return s.row
        s.check("the run is reported failed, naming the recorder",
                run.error is not None and "recorder exited with code -9" in run.first_line,
                run.first_line or "the launcher reported success")
        had_metadata = (s.bag() / "metadata.yaml").is_file()
        s.figure("metadata.yaml before repair", "present" if had_metadata else "missing")
        s.value(metadata_before_repair=had_metadata, message=run.first_line)
        env = _ros_environment(0, s.dir / "ros_log")
        done = subprocess.run(_rig_cli("repair", str(s.bag())), capture_output=True, text=True, env=env,
                              timeout=SUBPROCESS_TIMEOUT, check=False)
        said = (done.stdout.strip() or done.stderr.strip()).splitlines()
        first_clause = (said[-1] if said else "").split(";")[0]
        s.figure("rig repair", f"exit {done.returncode}: {first_clause}")
        s.check("rig repair succeeds", done.returncode == 0,
                f"exit {done.returncode}: {' '.join(said)[:300]}")
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        complete, last = _contiguous_from_zero(contents.steps("/plant/state"))
        s.value(repair_exit=done.returncode, bag_readable=contents.readable, bag_last_state=last,
                bag_states_contiguous=complete, plant_steps=run.summary.get("step"))
        s.check("rosbags reads the repaired bag, /plant/state contiguous from step 0",
                contents.readable and complete and last >= 0,
                contents.error or f"/plant/state 0..{last}, contiguous {complete}")
        summary = run.summary
        s.figure("exit", f"plant_node {run.exit_code(PLANT_NODE)}, recorder {run.exit_code(RECORDER)}, "
                         + ("launcher GraphRunError" if run.error else "launcher success"))
        ok, text = summary_physical(summary)
        s.check("the plant ran on to the end, physical", ok and summary.get("step") == steps,
                f"step {summary.get('step')} of {steps}; {text}")
        s.row.did = (f"recorder SIGKILLed at t = {watch.killed[RECORDER][1]:.3f} s; plant ran on; "
                     f"`rig repair` recovered /plant/state 0..{last}; launcher: {run.first_line[:110]}")
    return s.row


def _launcher_killed(settings: FaultSettings, name: str, sig: int) -> FaultRow:
    with _Session(FAULTS[name], settings) as s:
        sc = s.scenario()
        steps = sc.steps
        domain_id = s.concrete_domain()
        scenario_file = s.scenario_file(sc)
        record = s.dir / "record"
        stderr_path = s.dir / "launcher.stderr"
        argv = _rig_cli("graph", "run", str(scenario_file), "--domain-id", str(domain_id), "--record",
                        str(record), "--log-dir", str(s.dir / "logs"))
        launcher = s.start_process("launcher", argv, _ros_environment(domain_id, s.dir / "ros_log"),
                                   stderr_path, watchdog=False)
        watch = _Watch(s, echo=False)
        offset, partial, killed_at = 0, "", None
        give_up = time.monotonic() + SUBPROCESS_TIMEOUT
        while launcher.poll() is None and time.monotonic() < give_up:
            with stderr_path.open(errors="replace") as stream:
                stream.seek(offset)
                chunk = stream.read()
                offset = stream.tell()
            lines = (partial + chunk).split("\n")
            partial = lines.pop()
            for line in lines:
                watch(line.strip())
            if watch.t is not None and watch.t >= KILL_AT and all(n in watch.pids for n in GRAPH_NODES):
                os.kill(launcher.pid, sig)
                killed_at = time.monotonic()
                watch.killed["launcher"] = (time.time(), watch.t)
                s.say(f"injected: {signal.Signals(sig).name} to the launcher (pid {launcher.pid}) at "
                      f"t = {watch.t} s")
                break
            time.sleep(0.02)
        if killed_at is None:
            s.check("fault injected: the launcher killed mid-run", False,
                    f"the launcher exited ({launcher.poll()}) or never got past t = {watch.t}")
            _stop(launcher)
            return s.row
        s.figure("killed at t", f"{watch.t:.3f} s")
        gone_after: dict[str, float] = {}
        deadline = killed_at + 10.0
        while len(gone_after) < len(GRAPH_NODES) and time.monotonic() < deadline:
            for node in GRAPH_NODES:
                if node not in gone_after and not s.running([node]):
                    gone_after[node] = time.monotonic() - killed_at
            time.sleep(0.01)
        try:
            code = launcher.wait(timeout=30)
        except subprocess.TimeoutExpired:
            code = _stop(launcher)
        slowest = max(gone_after.values()) if len(gone_after) == len(GRAPH_NODES) else math.inf
        s.figure("nodes gone after", ", ".join(f"{n} {gone_after.get(n, math.inf):.2f} s"
                                               for n in GRAPH_NODES))
        # SIGKILL: the orphans must stop on their own within 2 s. SIGTERM: the launcher lives on
        # to stop them in order (recorder last, each flushing what its readers have not acked)
        bound = settings.orphans_gone_within if sig == signal.SIGKILL else ORDERLY_STOP_WITHIN
        s.check(f"all its nodes gone within {bound:g} s (by pid)", slowest <= bound,
                f"slowest {slowest:.2f} s; " + ", ".join(f"{n} {gone_after.get(n, math.inf):.2f} s"
                                                         for n in GRAPH_NODES))
        s.figure("exit", f"launcher {code}")
        s.value(gone_after=gone_after, launcher_exit=code)
        if sig != signal.SIGKILL:
            s.check("the launcher exits non-zero", code not in (0, None), f"exit {code}")
        bags = sorted(p.parent for p in record.rglob("*.mcap"))
        bag = bags[0] if bags else record
        contents = read_bag(bag)
        s.figure("samples", samples_figure(contents, steps))
        complete, last = _contiguous_from_zero(contents.steps("/plant/state"))
        s.value(metadata_present=contents.metadata_present, bag_readable=contents.readable,
                bag_last_state=last, bag_states_contiguous=complete)
        s.check("the recorder finalised the bag: metadata.yaml present, rosbags reads it",
                contents.metadata_present and contents.readable and complete and last >= 0,
                (contents.error or "")
                + f" metadata.yaml {'present' if contents.metadata_present else 'missing'}"
                f", /plant/state 0..{last}, contiguous {complete}")
        if sig != signal.SIGKILL:
            _check_bag_verdict(s, contents, "interrupted")
        else:
            s.figure("verdict in bag",
                     contents.custom_data.get("rig.verdict", "none (the launcher was gone)"))
        tail = [line for line in stderr_path.read_text(errors="replace").splitlines() if line.strip()]
        s.row.did = (f"launcher {signal.Signals(sig).name} at t = {watch.t:.3f} s; nodes gone after "
                     f"{slowest:.2f} s at most; bag "
                     f"{'finalised' if contents.metadata_present else 'NOT finalised'} "
                     f"(state 0..{last}); launcher exit {code}" + (f", said '{tail[-1].strip()[:100]}'"
                                                                  if tail and sig != signal.SIGKILL else ""))
    return s.row


def fault_launcher_sigkill(settings: FaultSettings) -> FaultRow:
    return _launcher_killed(settings, "launcher_sigkill", signal.SIGKILL)


def fault_launcher_sigterm(settings: FaultSettings) -> FaultRow:
    return _launcher_killed(settings, "launcher_sigterm", signal.SIGTERM)


def fault_second_launcher(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["second_launcher"], settings) as s:
        sc = s.scenario()
        scenario_file = s.scenario_file(sc)
        second: dict[str, Any] = {}

        def start_second(w: _Watch) -> None:
            # while the first launcher is blocked here its rig stays on the domain: the second
            # launcher's attempt always meets a live rig
            domain_id = w.domain_id
            argv = _rig_cli("graph", "run", str(scenario_file), "--domain-id", str(domain_id),
                            "--log-dir", str(s.dir / "logs_second"))
            s.say(f"second launcher on ROS_DOMAIN_ID {domain_id} while the first runs")
            started = time.monotonic()
            done = subprocess.run(argv, capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT,
                                  env=_ros_environment(int(domain_id or 0), s.dir / "ros_log"), check=False)
            second.update(code=done.returncode, stderr=done.stderr, stdout=done.stdout,
                          wall=time.monotonic() - started)

        watch = _Watch(s)
        watch.when(lambda w: w.domain_id is not None and PLANT_NODE in w.pids and w.t is not None,
                   start_second)
        first = s.run_graph(sc, watch, record=False)
        domain_id = watch.domain_id
        if not second:
            s.check("fault injected: a second launcher while the first runs", False,
                    f"the first run never reached its progress lines: {first.first_line}")
            return s.row
        errors = [line for line in second["stderr"].splitlines() if "error" in line]
        started = [line for line in second["stderr"].splitlines() if _STARTED.search(line)]
        for line in started:  # a launcher that was not refused: its nodes are ours to check
            m = _STARTED.search(line)
            if m:
                s.track(f"second {m.group(1)}", int(m.group(2)))
        s.figure("second launcher", f"exit {second['code']} after {second['wall']:.1f} s")
        s.value(second_exit=second["code"], second_errors=errors, second_started=len(started))
        s.check("the second launcher is refused before starting anything: one error line, non-zero",
                second["code"] != 0 and len(errors) == 1 and "in use" in errors[0] and not started,
                f"exit {second['code']}, error lines {errors}, started {len(started)} nodes")
        s.row.did = f"second launcher: '{errors[0] if errors else second['stderr'].strip()[-200:]}'"
        s.figure("domain", domain_id)
        verdict = first.result.verdict if first.result is not None else {}
        s.figure("first rig", f"{_verdict_text(verdict)}, plant exit {first.exit_code(PLANT_NODE)}")
        s.value(first_valid=verdict.get("valid"), first_plant_exit=first.exit_code(PLANT_NODE))
        s.check("the first rig is undisturbed (valid)", first.error is None and verdict.get("valid") is True,
                first.first_line or _verdict_text(verdict))
    return s.row


def fault_busy_domain(settings: FaultSettings) -> FaultRow:
    from suspension_rig.launcher import with_run_id

    with _Session(FAULTS["busy_domain"], settings) as s:
        # a rig node on the domain that no launcher of this machine holds (started by hand):
        # only the launcher's discovery probe can see it
        domain_id = s.concrete_domain()
        s.figure("domain", domain_id)
        run_id = new_run_id()
        params = with_run_id(s.scenario({"plant_node.startup_timeout": 20.0}), run_id)
        params_file = params.write_params_file(s.dir / "hand.params.yaml")
        hand_log = s.dir / "hand" / "plant_node.log"
        env = _ros_environment(domain_id, s.dir / "ros_log")
        hand = s.start_process("hand plant_node", s.node_command(PLANT_NODE, params_file), env, hand_log)
        ready = time.monotonic() + 30.0
        while time.monotonic() < ready and hand.poll() is None and f"run {run_id}" not in \
                hand_log.read_text(errors="replace"):
            time.sleep(0.05)
        alive = hand.poll() is None
        time.sleep(0.3)  # its publishers exist; discovery on loopback is the probe's business
        watch = _Watch(s)
        started = time.monotonic()
        probed = s.run_graph(s.scenario(tag="_launched"), watch, record=False, tag="_launched",
                             domain_id=domain_id)
        took = time.monotonic() - started
        hand_code = _stop(hand)
        s.check("fault injected: a plant_node started by hand waits on the domain", alive,
                f"the hand-started plant_node exited early ({hand.returncode})")
        refused = probed.error is not None and probed.result is None and "in use" in str(probed.error)
        line = str(probed.error).splitlines()[0] if probed.error else "not refused: it ran"
        s.figure("launcher", f"{'refused' if refused else 'NOT refused'} after {took:.1f} s, started "
                             f"{len(watch.pids)} nodes; hand plant_node exit {hand_code}")
        s.value(refused=refused, started_nodes=len(watch.pids), message=line)
        # its nodes import meanwhile, held at the launcher's start gate: refused, they are killed
        # having joined no domain ("prepared", never "started")
        prepared = [int(m.group(1)) for m in (_PREPARED.search(x) for x in watch.lines) if m]
        still = [pid for pid in prepared if _alive(pid, None)]
        s.check("the launcher is refused before any of its nodes joins the domain (discovery probe)",
                refused and not watch.pids and not still,
                f"{line[:300]}; started (released) {len(watch.pids)} nodes, {len(prepared)} held at the gate "
                f"and killed, {len(still)} of them still alive")
        s.row.did = f"launcher on ROS_DOMAIN_ID {domain_id} with a hand-started plant_node: {line[:200]}"
    return s.row


def fault_two_rigs_by_hand(settings: FaultSettings) -> FaultRow:
    from suspension_rig.launcher import DomainLock, claim_domain, with_run_id

    with _Session(FAULTS["two_rigs_by_hand"], settings) as s:
        # the launcher's lock is held by this fault while its hand-started rigs run, so that no
        # launcher starts a third rig there; the rigs themselves bypass every launcher check
        if settings.domain_id == "auto":
            domain_id, lock = claim_domain("auto", lambda _m: None)
        else:
            domain_id, lock = int(settings.domain_id), DomainLock(int(settings.domain_id))
            if not lock.acquire():
                s.check("fault injected: a domain for two rigs", False,
                        f"ROS_DOMAIN_ID {domain_id} is held by a launcher (pid {lock.holder()})")
                return s.row
        s.figure("domain", domain_id)
        try:
            env = _ros_environment(domain_id, s.dir / "ros_log")
            procs: dict[str, subprocess.Popen] = {}
            run_ids = {}
            t0 = time.monotonic()
            for rig in ("A", "B"):
                run_ids[rig] = new_run_id()
                sc = with_run_id(s.scenario(tag=f"_{rig}"), run_ids[rig])
                params_file = sc.write_params_file(s.dir / f"rig{rig}.params.yaml")
                for node in (ROAD_NODE, CONTROLLER_NODE, PLANT_NODE):
                    procs[f"{rig} {node}"] = s.start_process(
                        f"{rig} {node}", s.node_command(node, params_file), env,
                        s.dir / f"rig{rig}" / f"{node}.log")
            plants = [f"{rig} {PLANT_NODE}" for rig in run_ids]
            first_exit: dict[str, float] = {}
            give_up = t0 + HAND_RIG_TIMEOUT
            while time.monotonic() < give_up and any(procs[p].poll() is None for p in plants):
                for name, proc in procs.items():
                    if name not in first_exit and proc.poll() is not None:
                        first_exit[name] = time.monotonic() - t0
                time.sleep(0.05)
            codes = {}
            for name, proc in procs.items():
                codes[name] = proc.poll() if proc.poll() is not None else _stop(proc)
        finally:
            lock.release()
        said_foreign = [n for n in codes if any(
            "foreign traffic" in message for _t, _sev, message in
            _log_lines(s.dir / f"rig{n[0]}" / f"{n[2:]}.log"))]
        foreign = [n for n in said_foreign if codes[n] == 5]
        summaries = {}
        for rig in run_ids:
            text = (s.dir / f"rig{rig}" / f"{PLANT_NODE}.log").read_text(errors="replace")
            lines = [line for line in text.splitlines() if line.startswith("RIG summary ")]
            try:
                summaries[rig] = json.loads(lines[-1][len("RIG summary "):]) if lines else {}
            except json.JSONDecodeError:
                summaries[rig] = {}
        valid = [rig for rig, summ in summaries.items() if (summ.get("verdict") or {}).get("valid")]
        s.figure("exit codes", ", ".join(f"{n} {c}" for n, c in codes.items()))
        s.value(exit_codes=codes, foreign=foreign, said_foreign=said_foreign, valid_rigs=valid)
        earliest = min((first_exit[n] for n in foreign if n in first_exit), default=math.nan)
        s.figure("first foreign-traffic exit", f"{earliest:.2f} s after start")
        s.check("a node sees foreign traffic and fails (exit 5)", bool(foreign),
                f"exit 5 with 'foreign traffic': {', '.join(foreign) or 'none'}")
        mislabelled = [f"{n} exit {codes[n]}" for n in said_foreign if codes[n] != 5]
        s.check("every node that saw foreign traffic says so in its exit code (5)", not mislabelled,
                "logged foreign traffic but exited otherwise: " + ", ".join(mislabelled) if mislabelled
                else f"{len(said_foreign)} nodes logged foreign traffic, all exit 5")
        # A rig whose nodes all kept to their own run (its partner's nodes died of the foreign
        # traffic before sending any) may still finish: honest only if none of its nodes met a
        # foreign message and its plant exits 0 with a valid verdict; any other success is a lie.
        dishonest = []
        for rig in run_ids:
            succeeded = codes[f"{rig} {PLANT_NODE}"] == 0 or rig in valid
            touched = [n for n in said_foreign if n.startswith(f"{rig} ")]
            if succeeded and (touched or rig not in valid or codes[f"{rig} {PLANT_NODE}"] != 0):
                why = ", ".join(touched) or "its verdict disagrees"
                dishonest.append(f"rig {rig} reports success though {why}")
        s.check("no rig that met the other's traffic reports success", not dishonest,
                "; ".join(dishonest) if dishonest else
                "plants: " + ", ".join(
                    f"{p} {codes[p]} ({_verdict_text(summaries[p[0]].get('verdict') or {})})"
                    for p in plants))
        s.check("at most one rig reports success", len(valid) <= 1,
                f"valid verdicts: {', '.join(valid) or 'none'}")
        s.row.did = (f"two rigs by hand on ROS_DOMAIN_ID {domain_id}: "
                     + ", ".join(f"{n} exit {c}" for n, c in codes.items()))
    return s.row


def fault_late_commands(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["late_commands"], settings) as s:
        fraction = 0.01
        # same-period timing: the command must come within deadline_fraction of the period (10 us:
        # never); pipelined timing has a whole period and would make lateness the machine's load
        sc = s.scenario({"plant_node.deadline_fraction": fraction, "plant_node.timing": "same_period"},
                        mode="realtime")
        watch = _Watch(s)
        run = s.run_graph(sc, watch, record=True)
        summary = run.summary
        verdict = run.result.verdict if run.result is not None else {}
        late = int(summary.get("late_commands") or 0)
        steps_done = int(summary.get("step") or 0)
        share = late / steps_done if steps_done else math.nan
        s.figure("late", f"{late} of {steps_done} steps ({100 * share:.1f} %), deadline "
                         f"{fraction * 1e3 / sc.rate_hz:.3f} ms")
        s.value(late_share=share, plant_exit=run.exit_code(PLANT_NODE), valid=verdict.get("valid"),
                max_abs_travel=summary.get("max_abs_travel"), diverged=summary.get("diverged"))
        s.check("fault injected: most commands late", share > 0.5, f"late share {share:.3f}")
        reasons = verdict.get("reasons") or []
        s.figure("verdict", _verdict_text(verdict))
        s.check("reported invalid: late share > max_late_share",
                bool(verdict) and not verdict["valid"] and any("late commands" in r for r in reasons),
                _verdict_text(verdict))
        tripped_at = summary.get("tripped_at")
        s.figure("trip", f"safe 0 V latched from step {tripped_at} ({summary.get('tripped_steps')} steps)"
                 if tripped_at is not None else "no trip")
        s.check("the deadline trip cut the controller off (safe 0 V latched)",
                tripped_at is not None and any("cut off" in r for r in reasons), f"tripped_at {tripped_at}")
        contents = read_bag(s.bag())
        commands = contents.messages.get("/controller/command", [])
        after = [m for m in commands if tripped_at is not None and int(m.state_step) > int(tripped_at)]
        largest = max((abs(m.voltage) for m in after), default=0.0)
        s.figure("after the trip", f"{len(after)} commands from the controller (largest {largest:.3g} V), "
                                   f"{len(commands)} in all")
        s.value(commands_after_trip=len(after))
        s.check("the cut-off controller stops publishing commands",
                contents.readable and tripped_at is not None and bool(commands) and not after,
                contents.error or f"{len(after)} commands for states after step {tripped_at}, "
                                  f"largest {largest:.3g} V")
        code = run.exit_code(PLANT_NODE)
        s.figure("exit", f"plant_node {code}, launcher " + ("GraphRunError" if run.error else "success"))
        s.check("exit non-zero", run.error is not None and code not in (0, None), f"plant_node exit {code}")
        ok, text = summary_physical(summary)
        s.figure("held steps", summary.get("held_steps"))
        s.check("the state stays bounded", ok, text)
        s.row.did = (f"realtime 1 kHz, deadline_fraction {fraction}: {late}/{steps_done} late; "
                     f"{run.first_line[:110]}")
    return s.row


def fault_hold_fallback(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["hold_fallback"], settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "hold"})
        steps = sc.steps
        hold_timeout = float(sc.effective(PLANT_NODE)["hold_timeout"])
        hold_steps = int(math.floor(hold_timeout * sc.rate_hz + 1e-9))
        watch = _Watch(s)
        watch.kill_at(HOLD_KILL_AT, CONTROLLER_NODE)
        run = s.run_graph(sc, watch, record=True)
        if not _check_injected(s, watch, CONTROLLER_NODE, BUMP_START, BUMP_END):
            return s.row
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        states = _state_by_step(contents)
        flagged = sorted(k - 1 for k, m in states.items() if m.command_fallback)
        first = flagged[0] if flagged else None
        held = [k for k in flagged if states[k + 1].applied_command != 0.0]
        last_valid = states[first].applied_command if first is not None and first in states else math.nan
        zero_after = [k for k in flagged if k not in held]
        s.figure("hold", f"{len(held)} steps ({len(held) / sc.rate_hz * 1e3:.1f} ms) of {last_valid:.4g} V, "
                         f"then 0 V for {len(zero_after)} steps (hold_timeout {hold_timeout * 1e3:g} ms)")
        consecutive = first is not None and held == list(range(first, first + len(held)))
        s.value(held_steps=len(held), hold_steps=hold_steps, last_valid=last_valid, first_fallback_step=first,
                zero_steps=len(zero_after))
        s.check(f"the hold lasts at most hold_timeout ({hold_steps} steps), then 0 V",
                first is not None and 0 < len(held) <= hold_steps and consecutive
                and flagged == list(range(first, steps))
                and all(states[k + 1].applied_command == last_valid for k in held),
                f"held steps {held[:3]}..{held[-3:] if held else []} ({len(held)}), fallback steps "
                f"{first}..{flagged[-1] if flagged else None}, last valid command {last_valid!r} V")
        ok, text = physical_state(list(states.values()))
        s.check("travel stays physical", ok, text)
        s.figure("exit", f"plant_node {run.exit_code(PLANT_NODE)}")
        s.figure("verdict", _verdict_text(run.result.verdict if run.result is not None else {}))
        s.row.did = (f"controller SIGKILLed at t = {watch.killed[CONTROLLER_NODE][1]:.3f} s with hold: "
                     f"{last_valid:.4g} V held {len(held)} steps from step {first}, then 0 V")
    return s.row


def fault_nan_command(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["nan_command"], settings) as s:
        # two runs: each only as long as the NaN needs, so the fault stays as short as the others
        base = s.scenario({"plant_node.fallback_command": "zero",
                           "duration": min(float(settings.duration), NAN_RUN_DURATION)})
        nan_step = round(NAN_AT * base.rate_hz)
        steps = base.steps
        sc = base.with_overrides({"controller_node.test_nan_command_step": nan_step})
        run = s.run_graph(sc, _Watch(s), record=True)
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        states = _state_by_step(contents)
        flagged = sorted(k - 1 for k, m in states.items() if m.command_fallback)
        after = states.get(nan_step + 1)
        s.check(f"the plant applies the fallback (0 V) for step {nan_step} only",
                flagged == [nan_step] and after is not None and after.applied_command == 0.0,
                f"fallback steps {flagged}, applied at step {nan_step}: "
                f"{after.applied_command if after is not None else 'no state'}")
        summary = run.summary
        s.figure("rejected", summary.get("rejected_commands"))
        verdict = run.result.verdict if run.result is not None else {}
        s.value(nan_step=nan_step, fallback_steps=flagged, rejected=summary.get("rejected_commands"),
                strict_exit=run.exit_code(PLANT_NODE), strict_valid=verdict.get("valid"))
        code = run.exit_code(PLANT_NODE)
        s.figure("exit", f"plant_node {code} (strict), " + ("GraphRunError" if run.error else "success"))
        s.figure("verdict", _verdict_text(verdict))
        s.check("the run is invalid by default (max_fallback_steps 0), exit non-zero",
                bool(verdict) and not verdict["valid"] and run.error is not None and code not in (0, None),
                f"{_verdict_text(verdict)}, plant exit {code}")
        _check_bag_verdict(s, contents, "fallback")
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        allowed = sc.with_overrides({"plant_node.verdict.max_fallback_steps": 1})
        run2 = s.run_graph(replace(allowed, name=allowed.name + "_allowed"), _Watch(s), record=False,
                           tag="_allowed")
        verdict2 = run2.result.verdict if run2.result is not None else {}
        code2 = run2.exit_code(PLANT_NODE)
        s.figure("allowed", f"max_fallback_steps 1: {_verdict_text(verdict2)}, plant exit {code2}")
        s.value(allowed_exit=code2, allowed_valid=verdict2.get("valid"))
        s.check("valid when the scenario allows one fallback step (max_fallback_steps 1)",
                run2.error is None and verdict2.get("valid") is True and code2 == 0
                and run2.summary.get("fallback_steps") == 1,
                run2.first_line
                or f"{_verdict_text(verdict2)}, fallback steps {run2.summary.get('fallback_steps')}")
        s.row.did = (f"NaN for step {nan_step}: rejected, 0 V for that step; strict run "
                     f"{'invalid' if not verdict.get('valid') else 'VALID'} (exit {code}), "
                     f"allowed run {'valid' if verdict2.get('valid') else 'INVALID'} (exit {code2})")
    return s.row


# --- the bag's faults: a recorder under load, a full disk, a destination turned read-only ---

# the tuned realtime run of the probe that lost a bag's tail: every other criterion relaxed, so
# that only the bag can make it invalid
LOADED_REALTIME_OVERRIDES = {"plant_node.verdict.max_late_share": 1.0, "plant_node.trip.late_share": 1.0,
                             "plant_node.verdict.max_fallback_steps": 100000, "plant_node.road_timeout": 10.0}
BUSY_LOOP = "while True: pass"  # one CPU's worth of load beside the rig (killed by pid at the end)
TINY_TMPFS = "2m"  # the full disk's size
FREE_ROOM = 48 * 1024  # [bytes] left free on it before the run: less than a 1 s run's bag
READ_ONLY_AT = 0.3  # [s] sim time at which the destination turns read-only
EXT4_IMAGE_SIZE = 16 * 1024 * 1024  # [bytes] the read-only fault's file system


def _sent_vs_recorded(run: _GraphRun, contents: BagContents
                      ) -> tuple[dict[str, tuple[int, int]], list[str]]:
    """topic -> (sent, in the bag by rosbags), and the topics the bag holds fewer of."""
    from suspension_rig.launcher import sent_by_nodes

    sent = sent_by_nodes(run.result) if run.result is not None else {}
    pairs = {topic: (entry.count, contents.count(topic)) for topic, entry in sorted(sent.items())}
    return pairs, [topic for topic, (n, held) in pairs.items() if held < n]


def fault_recorder_under_load(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["recorder_under_load"], settings) as s:
        sc = s.scenario(LOADED_REALTIME_OVERRIDES, mode="realtime")
        busy = s.start_process("busy_loop", [sys.executable, "-c", BUSY_LOOP], os.environ,
                               s.dir / "busy_loop.log", watchdog=False)
        try:
            run = s.run_graph(sc, _Watch(s), record=True, process_tuning="realtime")
            loaded = busy.poll() is None
        finally:
            busy.kill()
            busy.wait()
        s.check("fault injected: a busy loop ran beside the whole run", loaded,
                f"busy loop exit {busy.returncode}")
        contents = read_bag(s.bag())
        pairs, short = _sent_vs_recorded(run, contents)
        verdict = run.result.verdict if run.result is not None else {}
        s.figure("samples", samples_figure(contents, sc.steps))
        s.figure("sent/in bag", ", ".join(f"{TOPIC_LABELS.get(t, t)} {n}/{h}" for t, (n, h) in pairs.items()))
        s.figure("verdict", _verdict_text(verdict))
        s.value(sent_and_recorded=pairs, short_topics=short, valid=verdict.get("valid"))
        reasons = " ".join(verdict.get("reasons") or [])
        s.check("the publishers said what they sent", bool(pairs) and "/plant/state" in pairs,
                f"{len(pairs)} topics counted")
        if short:
            s.check("the bag lacks messages and the run is invalid, naming each topic",
                    bool(verdict) and not verdict["valid"] and all(t in reasons for t in short),
                    f"short: {', '.join(short)}; {_verdict_text(verdict)}")
        else:
            s.check("the bag (rosbags) holds every message the publishers sent", contents.readable,
                    contents.error or "every topic complete")
        bag_verdict = contents.custom_data.get("rig.verdict", "")
        said_valid = bool(verdict.get("valid"))
        recorded = contents.messages.get(VERDICT_TOPIC, [])
        topic_verdict = bool(recorded[-1].valid) if recorded else None
        s.figure("exit / metadata / /rig/verdict",
                 f"launcher {'success' if run.error is None else 'GraphRunError'}, rig.verdict "
                 f"{bag_verdict or 'none'}, /rig/verdict "
                 f"{'none' if topic_verdict is None else 'valid' if topic_verdict else 'invalid'}")
        # a /rig/verdict missing from the bag is one of the messages the verdict names as missing
        topic_agrees = topic_verdict == said_valid if topic_verdict is not None else VERDICT_TOPIC in short
        s.check("exit code, metadata.yaml and /rig/verdict agree",
                (run.error is None) == said_valid and bag_verdict == ("valid" if said_valid else "invalid")
                and topic_agrees,
                f"launcher {'ok' if run.error is None else 'failed'}, verdict valid {said_valid}, "
                f"rig.verdict {bag_verdict or 'missing'}, /rig/verdict {topic_verdict}")
        s.row.did = (f"tuned realtime {sc.duration:g} s beside a busy loop: "
                     + (f"bag short on {', '.join(short)}: " if short else "bag complete; ")
                     + _verdict_text(verdict)[:120])
    return s.row


def _mount(*args: str) -> str:
    """Run mount/umount/losetup; "" when it worked, else its one line of complaint."""
    done = subprocess.run(list(args), capture_output=True, text=True, timeout=30, check=False)
    if done.returncode == 0:
        return ""
    return (done.stderr.strip().splitlines() or [f"exit {done.returncode}"])[0]


def _repair_cli(s: _Session, bag: Path, *extra: str) -> tuple[int, list[str]]:
    env = _ros_environment(0, s.dir / "ros_log")
    done = subprocess.run(_rig_cli("repair", str(bag), *extra), capture_output=True, text=True, env=env,
                          timeout=SUBPROCESS_TIMEOUT, check=False)
    return done.returncode, [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]


def _check_write_error_run(s: _Session, run: _GraphRun, bag: Path, cause: str, steps: int) -> None:
    """What a run whose destination failed must show: one line naming the file and the cause, an
    orderly stop, an invalid verdict; `rig repair` on the destination one line, `--out` elsewhere
    recovering what was written (rosbags, /plant/state from step 0)."""
    message = str(run.error or "")
    s.figure("launcher said", run.first_line[:160] or "success")
    s.check(f"one line naming the file and the cause ({cause})",
            run.error is not None and cause in run.first_line and ".mcap" in run.first_line
            and "Traceback" not in message,
            run.first_line or "the launcher reported success")
    result = run.result
    killed = [n for n, o in result.nodes.items() if o.killed] if result is not None else ["?"]
    summary = run.summary
    s.check("the run stopped in order (no node killed, the plant's summary written)",
            result is not None and not killed and bool(summary),
            f"killed: {', '.join(killed) or 'none'}; plant summary {'present' if summary else 'missing'}")
    verdict = result.verdict if result is not None else {}
    s.figure("verdict", _verdict_text(verdict))
    s.figure("plant", f"step {summary.get('step')} of {steps}, exit {run.exit_code(PLANT_NODE)}")
    s.check("the verdict is invalid and names the write error",
            bool(verdict) and not verdict["valid"] and any(cause in r for r in verdict["reasons"]),
            _verdict_text(verdict))
    code, said = _repair_cli(s, bag)
    s.figure("rig repair on the destination", f"exit {code}: {(said or [''])[-1][:120]}")
    s.check("`rig repair` on the destination: one line with the cause, non-zero",
            code != 0 and len(said) == 1 and cause in said[0] and "--out" in said[0],
            f"exit {code}, {len(said)} lines: {' | '.join(said)[:300]}")
    out = s.dir / "repaired"
    code, said = _repair_cli(s, bag, "--out", str(out))
    contents = read_bag(out)
    complete, last = _contiguous_from_zero(contents.steps("/plant/state"))
    s.figure("rig repair --out", f"exit {code}: {(said or [''])[-1][:120]}")
    s.figure("repaired samples", samples_figure(contents, steps))
    s.value(repair_out_exit=code, repaired_last_state=last, repaired_contiguous=complete,
            launcher_message=run.first_line, verdict_valid=verdict.get("valid"))
    s.check("`rig repair --out DIR` recovers what was written (rosbags, /plant/state from step 0)",
            code == 0 and contents.readable and complete and last >= 0,
            contents.error or f"exit {code}; /plant/state 0..{last}, contiguous {complete}")
    s.row.did = (f"{run.first_line[:120]}; repair --out: /plant/state 0..{last}")


def fault_disk_full(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["disk_full"], settings) as s:
        if os.geteuid() != 0:
            s.row.error = "needs root: it mounts a tmpfs"
            return s.row
        tiny = s.dir / "tiny"
        tiny.mkdir()
        problem = _mount("mount", "-t", "tmpfs", "-o", f"size={TINY_TMPFS}", "tmpfs", str(tiny))
        if problem:
            s.row.error = f"could not mount a {TINY_TMPFS} tmpfs: {problem}"
            return s.row
        try:
            room = os.statvfs(tiny)
            (tiny / "filler").write_bytes(b"\0" * max(0, room.f_bavail * room.f_frsize - FREE_ROOM))
            sc = s.scenario()
            run = s.run_graph(sc, _Watch(s), record=True, record_dir=tiny / "bag")
            _check_write_error_run(s, run, tiny / "bag", "No space left on device", sc.steps)
        finally:
            problem = _mount("umount", str(tiny))
            s.check("the tmpfs unmounted", not problem, problem or "unmounted")
    return s.row


def fault_read_only_destination(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["read_only_destination"], settings) as s:
        if os.geteuid() != 0:
            s.row.error = "needs root: it mounts an ext4 image"
            return s.row
        image, mount_point = s.dir / "ext4.img", s.dir / "ro"
        mount_point.mkdir()
        with image.open("wb") as stream:
            stream.truncate(EXT4_IMAGE_SIZE)
        problem = (_mount("mkfs.ext4", "-q", "-F", str(image))
                   or _mount("mount", "-o", "loop,errors=remount-ro", str(image), str(mount_point)))
        if problem:
            s.row.error = f"could not mount an ext4 image: {problem}"
            return s.row
        try:
            device = subprocess.run(["findmnt", "-n", "-o", "SOURCE", str(mount_point)], capture_output=True,
                                    text=True, check=False).stdout.strip()
            trigger = Path("/sys/fs/ext4") / Path(device).name / "trigger_fs_error"
            watch = _Watch(s)

            def turn_read_only(w: _Watch) -> None:
                # an ext4 error with errors=remount-ro: the kernel turns the file system read-only
                # under the open bag, as after a failing disk (a remount is refused while it is open)
                trigger.write_text("rig faults: destination read-only\n")
                w.killed["destination"] = (time.time(), w.t)
                s.say(f"injected: {mount_point} read-only at t = {w.t} s")

            watch.when(lambda w: w.t is not None and w.t >= READ_ONLY_AT, turn_read_only)
            sc = s.scenario()
            run = s.run_graph(sc, watch, record=True, record_dir=mount_point / "bag")
            hit = watch.killed.get("destination")
            when = "never: the plant's progress did not reach it" if hit is None else f"at t = {hit[1]:.3f} s"
            s.check(f"fault injected: the destination turned read-only at t >= {READ_ONLY_AT:g} s",
                    hit is not None, when)
            _check_write_error_run(s, run, mount_point / "bag", "Read-only file system", sc.steps)
        finally:
            problem = _mount("umount", str(mount_point))
            s.check("the image unmounted", not problem, problem or "unmounted")
    return s.row


def _probe_report(output: str) -> dict[str, Any]:
    """The ``PROBE {json}`` line of a fault_probes process ({} if it printed none)."""
    for line in reversed(output.splitlines()):
        if line.startswith("PROBE "):
            try:
                return dict(json.loads(line[len("PROBE "):]))
            except json.JSONDecodeError:
                return {}
    return {}


def _probe_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "suspension_rig.fault_probes", *args]


def _run_with_intruder(s: _Session, sc: Scenario, topic: str,
                       values: Sequence[float]) -> tuple[_GraphRun, int]:
    """Run ``sc`` recorded while an outside process publishes ``values`` on ``topic`` from
    ``INTRUDER_AT``; the run and how many messages it sent (after checking that it did, mid-run,
    with the run's run_id)."""
    domain = s.concrete_domain()
    env = _ros_environment(domain, s.dir / "logs_probe")
    log = s.dir / "logs_probe" / "intruder.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    # an outsider: its own process, only DDS shared; it listens (passive, as the launcher's
    # probe allows) until told to publish
    with log.open("w") as stream:
        intruder = subprocess.Popen(
            _probe_command("commander", "--topic", topic, "--values", ",".join(repr(v) for v in values)),
            stdin=subprocess.PIPE, stdout=stream, stderr=subprocess.STDOUT, env=env, text=True,
            start_new_session=True)
    s.track("intruder", intruder.pid)
    go: dict[str, Any] = {}

    def start_publishing(w: _Watch) -> None:
        go["t"] = w.t
        assert intruder.stdin is not None
        intruder.stdin.write("go\n")
        intruder.stdin.flush()
        s.say(f"injected: the intruder publishes on {topic} from t = {w.t} s")

    watch = _Watch(s)
    watch.when(lambda w: w.t is not None and w.t >= INTRUDER_AT, start_publishing)
    run = s.run_graph(sc, watch, record=True, domain_id=domain)
    assert intruder.stdin is not None
    intruder.stdin.close()  # the run is over: it stops and reports
    try:
        intruder.wait(timeout=20.0)
    except subprocess.TimeoutExpired:
        _stop(intruder)
    probe = _probe_report(log.read_text(errors="replace"))
    sent = int(probe.get("sent") or 0)
    s.figure("intruder", f"started at t {go.get('t')} s, sent {sent} messages for steps "
                         f"{probe.get('first_step')}..{probe.get('last_step')} with run_id of the run "
                         f"{probe.get('run_id') == run.summary.get('run_id')}")
    s.check(f"fault injected: a second process published on {topic} with this run's id mid-run",
            sent > 0 and go.get("t") is not None and probe.get("run_id") == run.summary.get("run_id"),
            f"sent {sent}, run id {probe.get('run_id')!r} vs {run.summary.get('run_id')!r}, "
            f"go at {go.get('t')}")
    s.value(sent=sent)
    return run, sent


def _check_intrusion_verdict(s: _Session, run: _GraphRun, topic: str, counter: str) -> int:
    """The run is invalid naming the second publisher on ``topic``, exit 5, its messages counted
    (``counter`` in the summary), the bag's metadata says so; returns that count."""
    summary = run.summary
    verdict = run.result.verdict if run.result is not None else {}
    reasons = " ".join(verdict.get("reasons") or [])
    code = run.exit_code(PLANT_NODE)
    refused = int(summary.get(counter) or 0)
    s.value(refused=refused, plant_exit=code, valid=verdict.get("valid"))
    s.figure("verdict", _verdict_text(verdict))
    s.figure("exit", f"plant_node {code}, launcher " + ("GraphRunError" if run.error else "success"))
    s.figure("refused", f"{refused} messages counted and never applied")
    s.check("the run is invalid, naming the second publisher, exit 5 (foreign traffic)",
            bool(verdict) and not verdict.get("valid") and f"second publisher on {topic}" in reasons
            and code == 5 and run.error is not None,
            f"{_verdict_text(verdict)}, plant exit {code}")
    s.check("its messages are counted", refused > 0, f"{counter} {refused}")
    return refused


def fault_second_commander(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["second_commander"], settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "zero",
                         "duration": max(float(settings.duration), INTRUDER_RUN_DURATION)})
        run, sent = _run_with_intruder(s, sc, "/controller/command", INTRUDER_VALUES)
        refused = _check_intrusion_verdict(s, run, "/controller/command", "foreign_commands")
        code = run.exit_code(PLANT_NODE)
        verdict = run.result.verdict if run.result is not None else {}
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, sc.steps))
        _check_bag_verdict(s, contents, "a second publisher on /controller/command")
        states = _state_by_step(contents)
        own: dict[int, float] = {}
        for m in contents.messages.get("/controller/command", []):
            if m.controller != "evil":
                own.setdefault(int(m.state_step), float(m.voltage))
        delay = int(sc.effective(PLANT_NODE)["command_delay_steps"])
        limit = float(sc.effective(PLANT_NODE)["command_limit"])
        cut = [k for k, m in sorted(states.items()) if m.controller_cut_off]
        first_cut = cut[0] if cut else None
        wrong = []
        for k, m in sorted(states.items()):
            if k == 0:
                continue
            # state k shows the decision for step j (lockstep, same period, the extra delay): the
            # controller's command before the cut-off, 0 V from it; the cut-off came at step F - 1
            # (a message out of sequence) or F (the graph), F the first state that says so
            j = k - 1 - delay
            mine = max(-limit, min(limit, own[j])) if j in own else 0.0
            if first_cut is None or j < first_cut - 1:
                allowed = {mine}
            elif j == first_cut - 1:
                allowed = {mine, 0.0}
            else:
                allowed = {0.0}
            if m.applied_command not in allowed:
                wrong.append((k, m.applied_command))
        s.value(first_cut_state=first_cut, wrong_states=len(wrong))
        s.figure("cut off", "never" if first_cut is None
                 else f"safe 0 V from state {first_cut} of {sc.steps}")
        s.check("none of its commands reached the integrator: every applied command is the controller's, "
                "then the safe 0 V", bool(states) and first_cut is not None and not wrong,
                f"{len(wrong)} states with another command, first {wrong[:3]}" if wrong
                else f"first cut-off state {first_cut}")
        after = sorted(k for k in own if first_cut is not None and k >= first_cut + 1)
        s.check("the controller stops publishing once cut off", first_cut is not None and not after,
                f"controller commands for states {after[:3]}..{after[-3:]} ({len(after)}) after the cut-off"
                if after else "none after the cut-off")
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        s.row.did = (f"an outside process sent {sent} absurd commands with the run's run_id from t >= "
                     f"{INTRUDER_AT:g} s: {refused} refused, 0 V from state {first_cut}; run "
                     f"{'VALID' if verdict.get('valid') else 'invalid'} (exit {code})")
    return s.row


def fault_second_road(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["second_road"], settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "zero",
                         "duration": max(float(settings.duration), INTRUDER_RUN_DURATION)})
        run, sent = _run_with_intruder(s, sc, "/road", INTRUDER_ROAD_VALUES)
        refused = _check_intrusion_verdict(s, run, "/road", "foreign_road_samples")
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, sc.steps))
        _check_bag_verdict(s, contents, "a second publisher on /road")
        states = _state_by_step(contents)
        heights = [(k, m.road_height) for k, m in sorted(states.items())]
        foreign = [(k, h) for k, h in heights if h in INTRUDER_ROAD_VALUES]
        s.check("none of its samples reached the integrator (no state on its heights)",
                bool(heights) and not foreign, f"{len(foreign)} states on its heights, first {foreign[:3]}")
        cut_at = run.summary.get("road_cut_off_at")
        held = sorted({h for k, h in heights if cut_at is not None and k > int(cut_at) + 1})
        s.value(road_cut_off_at=cut_at, held_heights=len(held))
        s.figure("road held", f"from step {cut_at}: {len(held)} height(s) after it {held[:3]}")
        s.check("the plant holds the road from the cut-off to the end (one height)",
                cut_at is not None and len(held) == 1, f"cut off at {cut_at}, heights after it {held[:5]}")
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        s.row.did = (f"an outside process sent {sent} road samples of "
                     f"{', '.join(map(str, INTRUDER_ROAD_VALUES))} m with the run's run_id: "
                     f"{refused} refused; run "
                     f"{'VALID' if run.summary.get('verdict', {}).get('valid') else 'invalid'} "
                     f"(exit {run.exit_code(PLANT_NODE)})")
    return s.row


def fault_absurd_gain(settings: FaultSettings) -> FaultRow:
    with _Session(FAULTS["absurd_gain"], settings) as s:
        domain = s.concrete_domain()
        env = _ros_environment(domain, s.dir / "logs")
        # the controller alone (no plant: it answers nothing), with the fault's gains, so the
        # parameter service is the only thing exercised; it starts at once (no readers awaited)
        sc = s.scenario()
        params = {CONTROLLER_NODE: {"ros__parameters": {**sc.effective(CONTROLLER_NODE),
                                                        "startup_subscribers": 0, "startup_observers": 0,
                                                        "startup_sample_readers": 0}}}
        params_file = s.dir / "controller.yaml"
        params_file.write_text(yaml.safe_dump(params, sort_keys=False))
        controller = s.start_process(CONTROLLER_NODE, s.node_command(CONTROLLER_NODE, params_file), env,
                                     s.log(CONTROLLER_NODE))
        law = str(sc.effective(CONTROLLER_NODE)["controller"])
        # its services answer once it spins: after its set-up, which logs the law it runs
        ready = time.monotonic() + SUBPROCESS_TIMEOUT
        while (_first_log(s.log(CONTROLLER_NODE), "law_kernel") is None and controller.poll() is None
               and time.monotonic() < ready):
            time.sleep(0.1)
        assignments = [f"{n}={v!r}" for n, v in ABSURD_GAINS] + [
            f"controller={ABSURD_GAINS[1][0].split('.')[0]}", f"{law}.c1=60.0"]
        try:
            probe_run = subprocess.run(_probe_command("set-parameters", f"/{CONTROLLER_NODE}", *assignments),
                                       capture_output=True, text=True, env=env, timeout=SUBPROCESS_TIMEOUT)
            probe = _probe_report(probe_run.stdout)
        finally:
            code = _stop(controller)
        results = {r["name"]: r for r in probe.get("results") or []}
        s.value(results=results, controller_exit=code)
        s.check("the parameter client got an answer for every change",
                len(results) == len(assignments) and not probe.get("error"),
                probe.get("error") or f"{len(results)} of {len(assignments)} answers")
        for name, value in ABSURD_GAINS:
            r = results.get(name, {})
            s.check(f"{name}={value:g} refused at set time with the reason, value unchanged",
                    r.get("successful") is False and "must be <=" in str(r.get("reason"))
                    and r.get("after") != value,
                    f"successful {r.get('successful')}, reason {r.get('reason')!r}, "
                    f"value after {r.get('after')!r}")
        s.figure("refused", "; ".join(f"{n}: {results.get(n, {}).get('reason', 'no answer')}"
                                      for n, _v in ABSURD_GAINS[:1]))
        switch = results.get("controller", {})
        s.check("a switch to a law whose stored gains are its own is accepted",
                switch.get("successful") is True, f"{switch}")
        valid = results.get(f"{law}.c1", {})
        s.check("a gain within its bound is accepted", valid.get("successful") is True
                and valid.get("after") == 60.0, f"{valid}")
        answers = ", ".join(f"{n} {'accepted' if r['successful'] else 'refused'}" for n, r in results.items())
        s.row.did = f"{len(results)} parameter changes through the controller's service: {answers}"
    return s.row


FAULTS: dict[str, Fault] = {f.name: f for f in (
    Fault("road_killed", "road_node killed mid-bump",
          "the plant holds the road (never extrapolates), the state stays physical, the run is INVALID "
          "(road lost), the launcher fails, the bag is complete with the verdict",
          "lockstep 1 kHz, recorded; SIGKILL to road_node once the plant reports t >= 0.51 s; bag read "
          "with rosbags", fault_road_killed),
    Fault("controller_killed", "controller_node killed mid-run",
          "0 V fallback within command_timeout, exit non-zero with a clear message, complete bag",
          "lockstep 1 kHz, fallback zero, recorded; SIGKILL to controller_node at t >= 0.51 s; latency "
          "from the kill to the plant's 'controller lost' log line", fault_controller_killed),
    Fault("plant_killed", "plant_node killed",
          "the launcher reports the failure, the other nodes stop, the bag is readable (or repairable)",
          "lockstep 1 kHz, recorded; SIGKILL to plant_node at t >= 0.51 s; pids checked, bag read with "
          "rosbags", fault_plant_killed),
    Fault("recorder_killed", "recorder killed (SIGKILL)",
          "the run is reported failed; `rig repair` makes the bag readable (rosbags)",
          "lockstep 1 kHz, recorded; SIGKILL to the recorder at t >= 0.51 s; `rig repair BAG`, then "
          "rosbags", fault_recorder_killed),
    Fault("launcher_sigkill", "launcher killed with SIGKILL",
          "every node gone within 2 s, the recorder finalises the bag",
          "`rig graph run --record` as a subprocess; SIGKILL at t >= 0.51 s; node pids polled; bag read "
          "with rosbags", fault_launcher_sigkill),
    Fault("launcher_sigterm", "launcher killed with SIGTERM",
          "the rig stopped in order (recorder last) within 10 s, the bag finalised with an invalid verdict, "
          "launcher exit non-zero",
          "`rig graph run --record` as a subprocess; SIGTERM at t >= 0.51 s; node pids polled; bag read "
          "with rosbags", fault_launcher_sigterm),
    Fault("second_launcher", "a second launcher on a busy domain",
          "refused before starting anything with one clear line and a non-zero exit; the first rig "
          "is undisturbed",
          "a second `rig graph run` on the first's domain while the first launcher runs",
          fault_second_launcher),
    Fault("busy_domain", "a launcher on a domain where a rig node was started by hand",
          "refused before any of its nodes joins the domain (the discovery probe sees the other rig's "
          "nodes; its own wait at the start gate, importing only)",
          "a plant_node started by hand (no launcher, no lock) waits on a domain; a launcher is then "
          "started there", fault_busy_domain),
    Fault("two_rigs_by_hand", "two rigs started by hand on one domain",
          "a node sees foreign traffic and fails (exit 5); no rig that met the other's traffic reports "
          "success (one whose nodes all kept to their own run may finish: its data is its own)",
          "road, controller, plant twice (two run ids) started directly on one domain, no launcher",
          fault_two_rigs_by_hand),
    Fault("late_commands", "realtime run with most commands late",
          "the deadline trip latches the safe 0 V; reported invalid (late share > max_late_share, cut off), "
          "exit non-zero, state bounded",
          "realtime 1 kHz, same-period timing with plant_node.deadline_fraction 0.01 (10 us to answer)",
          fault_late_commands),
    Fault("hold_fallback", "hold fallback with a dead controller",
          "the last command is held at most hold_timeout, then 0 V; travel stays physical",
          "lockstep 1 kHz, fallback hold, recorded; SIGKILL to controller_node at t >= 0.55 s (mid-bump); "
          "applied commands read from the bag", fault_hold_fallback),
    Fault("nan_command", "NaN command injected",
          "the plant applies the fallback for that step; the run is invalid unless the scenario allows it "
          "(verdict.max_fallback_steps)",
          "controller_node test_nan_command_step 300, lockstep 1 kHz for 0.6 s, recorded; again with "
          "plant_node.verdict.max_fallback_steps 1", fault_nan_command),
    Fault("recorder_under_load", "tuned realtime recorded run beside a busy loop",
          "the bag holds every message the publishers sent, or the run is invalid naming the topics and "
          "steps missing; exit code, metadata.yaml and /rig/verdict agree",
          "realtime 1 kHz, --tuning realtime, every other criterion relaxed, recorded, with "
          "`python3 -c 'while True: pass'` running; the publishers' counts against the bag read with rosbags",
          fault_recorder_under_load),
    Fault("disk_full", "recording onto a full disk",
          "one line naming the file and the cause, the run stopped in order, the verdict invalid; `rig "
          "repair` there says so in one line, `rig repair --out DIR` recovers what was written",
          f"lockstep 1 kHz recorded onto a {TINY_TMPFS} tmpfs filled to {FREE_ROOM // 1024} KiB free (root); "
          "repaired bag read with rosbags", fault_disk_full),
    Fault("read_only_destination", "the destination turns read-only mid-run",
          "as for a full disk: one line, an orderly stop, an invalid verdict, `rig repair --out DIR` "
          "recovers what was written",
          f"lockstep 1 kHz recorded onto an ext4 image (errors=remount-ro, root); at t >= {READ_ONLY_AT:g} s "
          "an ext4 error turns it read-only under the open bag", fault_read_only_destination),
    Fault("second_commander", "a second commander publishes mid-run",
          "none of its commands reaches the integrator (the plant latches 0 V once a second publisher "
          "appears), they are counted, the controller stops sending, the run is INVALID with the reason "
          "(metadata, /rig/verdict, exit 5)",
          "lockstep 1 kHz for 3 s, recorded; a separate rclpy process reads the run_id from /plant/state and "
          "from t >= 0.3 s publishes ValveCommand controller='evil' (1e30, -1e30, 1e308, -5 V); every "
          "applied command in the bag (rosbags) checked against the controller's own",
          fault_second_commander),
    Fault("second_road", "a second road publishes mid-run",
          "none of its samples reaches the integrator (the plant holds the road once a second publisher "
          "appears), they are counted, the run is INVALID with the reason (metadata, /rig/verdict, exit 5)",
          "lockstep 1 kHz for 3 s, recorded; a separate rclpy process publishes RoadSample heights of "
          "+-0.5 m for the newest state from t >= 0.3 s; the bag's states read with rosbags",
          fault_second_road),
    Fault("absurd_gain", "absurd gains through the parameter service",
          "a gain beyond its bound (1e308) is refused at set time with the reason and the value unchanged; "
          "gains within bounds and switches are accepted",
          "controller_node alone; a separate rclpy process calls set_parameters for ii.p1, backstepping.c1, "
          "adaptive_backstepping.adaptation_gain, a switch and a gain within its bound (ii.c1 60)",
          fault_absurd_gain),
)}


def run_matrix(names: Sequence[str] | None = None, settings: FaultSettings | None = None) -> list[FaultRow]:
    """Run the named faults (all by default) one after the other; one row each."""
    settings = settings or FaultSettings()
    chosen = list(names) if names else list(FAULTS)
    unknown = [n for n in chosen if n not in FAULTS]
    if unknown:
        raise RigError(f"unknown fault {', '.join(map(repr, unknown))}; the faults are {', '.join(FAULTS)}")
    rows = []
    for index, name in enumerate(chosen, start=1):
        if settings.progress:
            settings.progress(f"[{index}/{len(chosen)}] {name}: {FAULTS[name].title}")
        row = FAULTS[name].run(settings)
        if settings.progress:
            settings.progress(f"[{index}/{len(chosen)}] {name}: {'PASS' if row.passed else 'FAIL'} "
                              f"({row.wall_time:.1f} s)")
        rows.append(row)
    return rows


def _cell(text: str) -> str:
    return str(text).replace("|", "/").replace("\n", " ")


def markdown(rows: Sequence[FaultRow]) -> str:
    """The table: fault | promise | what the rig did | figures | PASS/FAIL (failed checks named)."""
    lines = ["| fault | promise | what the rig did | figures | result |", "| --- | --- | --- | --- | --- |"]
    for row in rows:
        result = "PASS" if row.passed else "FAIL: " + "; ".join(
            [f"{c.what} ({c.detail})" for c in row.failed_checks()] + ([row.error] if row.error else []))
        cells = (f"{row.fault}: {row.title}", row.promise, row.did or "-", row.figures_text() or "-", result)
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    return "\n".join(lines) + "\n"
