"""One fault's session: its own directory, domain and processes (``Session``); the launcher's
progress lines, which trigger the injection (``Watch``); one run of the graph (``GraphRun``).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import yaml

from rig_runtime.ros_runtime import PARENT_PID_VARIABLE
from rig_runtime.shm_cleanup import clean_fastdds_shm
from suspension_rig.errors import RigError
from suspension_rig.faults.processes import DOMAIN_LINE, PROGRESS_LINE, STARTED_LINE, alive, start_time
from suspension_rig.faults.rows import Check, FaultRow
from suspension_rig.faults.settings import (
    BASE_OVERRIDES,
    BASE_SCENARIO,
    PROCESS_EXIT_WAIT,
    PROGRESS_INTERVAL,
    Fault,
    FaultSettings,
)
from suspension_rig.graph_nodes import NODE_MODULES
from suspension_rig.scenario import Scenario, resolve


class Watch:
    """The launcher's progress lines: node pids, the plant's sim time; kills a victim on cue."""

    def __init__(self, session: "Session", echo: bool = True) -> None:
        self.session = session
        self.echo = echo
        self.pids: dict[str, int] = {}
        self.t: float | None = None
        self.domain_id: int | None = None
        self.lines: list[str] = []
        self.killed: dict[str, tuple[float, float | None]] = {}  # name -> (wall time, sim time)
        self._actions: list[tuple[Callable[["Watch"], bool], Callable[["Watch"], None]]] = []

    def when(self, condition: Callable[["Watch"], bool], action: Callable[["Watch"], None]) -> None:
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
        m = STARTED_LINE.search(message)
        if m:
            self.pids[m.group(1)] = int(m.group(2))
            self.session.track(m.group(1), int(m.group(2)))
        m = PROGRESS_LINE.search(message)
        if m:
            self.t = float(m.group(1))
        elif self.echo:
            self.session.say(message)
        m = DOMAIN_LINE.search(message)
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
class GraphRun:
    result: Any  # GraphRunResult | None
    error: Exception | None
    watch: Watch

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


class Session:
    """One fault: its own directory, domain and processes; leaves nothing behind."""

    def __init__(self, fault: Fault, settings: FaultSettings) -> None:
        self.fault = fault
        self.settings = settings
        self.row = FaultRow(fault.name, fault.title, fault.promise)
        self._started: dict[str, tuple[int, str | None]] = {}
        self._own_dir = settings.keep_dir is None
        self.dir = Path(".")
        self._t0 = 0.0

    def __enter__(self) -> "Session":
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
        self._started[key] = (pid, start_time(pid))
        self.row.pids[key] = pid

    def running(self, names: Iterable[str] | None = None) -> list[str]:
        wanted = set(names) if names is not None else None
        return [n for n, (pid, st) in self._started.items()
                if (wanted is None or n in wanted) and alive(pid, st)]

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
        from suspension_rig.domain_claim import claim_domain

        domain_id, lock = claim_domain("auto", lambda _m: None)
        lock.release()  # the launcher in the subprocess takes it
        return domain_id

    def run_graph(self, sc: Scenario, watch: Watch, record: bool, tag: str = "",
                  domain_id: int | str | None = None, record_dir: Path | None = None,
                  process_tuning: str | None = None) -> GraphRun:
        from suspension_rig.launcher import GraphRunError, run_scenario

        bag = (record_dir or self.dir / f"bag{tag}") if record else None
        try:
            result = run_scenario(sc, domain_id=self.domain() if domain_id is None else domain_id,
                                  record_dir=bag, progress=watch, log_dir=self.dir / f"logs{tag}",
                                  process_tuning=process_tuning)
            run = GraphRun(result, None, watch)
        except GraphRunError as exc:
            run = GraphRun(exc.result, exc, watch)
        except RigError as exc:  # refused before starting anything
            run = GraphRun(None, exc, watch)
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


