"""Following a started graph and stopping it: the plant's progress, nodes that exit on their own,
the stop in stages (SIGINT, stacks and SIGTERM, SIGKILL), the recorder last.

A node that dies after the run started does not stop the run: the plant keeps stepping on its
fallback command and the failure is reported when the plant is done. A node that dies before the
plant started stepping ends the run at once (nothing can run without it). Any node that exits
before it is asked to, exits non-zero, or has to be killed is a failure in the ``GraphRunResult``.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path
from typing import Any, Callable

from rig_runtime.node_parameters import STACK_DUMP_SIGNAL
from suspension_rig.graph_nodes import RECORDER_NODE, SIGINT_TIMEOUT, SIGTERM_TIMEOUT, stop_stages
from suspension_rig.recorder_stop import recorder_write_error, wait_for_recorder
from suspension_rig.run_result import (
    NODE_EXIT_MEANINGS,
    PLANT_EXIT_MEANINGS,
    STACK_TAIL_LINES,
    GraphRunResult,
    log_tail,
    settled_code,
)
from suspension_rig.scenario import PLANT_NODE

Progress = Callable[[str], None]
POLL_PERIOD = 0.05  # [s]
STACK_DUMP_WAIT = 0.5  # [s] for a node that did not stop to write its stacks (STACK_DUMP_SIGNAL)


class PlantLog:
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


def sigterm_as_interrupt() -> Any:
    """SIGTERM to the launcher stops the rig in order, as Ctrl-C does (main thread only)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def interrupt(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, interrupt)


def restore_sigterm(previous: Any) -> None:
    if previous is not None:
        signal.signal(signal.SIGTERM, previous)


def name_external_controller(result: GraphRunResult, say: Progress) -> None:
    """The external controller's node and ``controller`` field from the plant's summary."""
    nodes = result.summary.get("command_publishers") or []
    names = result.summary.get("controllers") or []
    result.controller_node = ", ".join(nodes)
    if names:
        result.controller = ", ".join(names)
    if nodes or names:
        say(f"external controller: node {result.controller_node or 'unknown'}, controller "
            f"{', '.join(names) or 'unnamed'}")


def follow(
    processes: dict[str, subprocess.Popen],
    result: GraphRunResult,
    wall_timeout: float,
    started_at: float,
    say: Progress,
) -> None:
    """Wait for the plant to exit, noting every other node that exits on its own."""
    plant_log = PlantLog(result.nodes[PLANT_NODE].log, say)
    plant = processes[PLANT_NODE]
    while True:
        plant_log.poll()
        for name, proc in processes.items():
            outcome = result.nodes[name]
            if name == PLANT_NODE or outcome.exited_early or proc.poll() is None:
                continue
            outcome.exited_early = True
            outcome.returncode = settled_code(outcome, proc.returncode, result, say)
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
            result.failures.append(message + ("\n" + log_tail(outcome.log) if log_tail(outcome.log) else ""))
            if plant_log.started:
                say(f"{message}; the plant carries on with its fallback")
            else:
                say(f"{message}: stopping")
                return
        if plant.poll() is not None:
            plant_log.poll()
            result.summary = plant_log.summary
            code = settled_code(result.nodes[PLANT_NODE], plant.returncode, result, say)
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
                    f"plant_node exited with code {code} ({why})\n{log_tail(result.nodes[PLANT_NODE].log)}"
                )
            return
        if time.monotonic() - started_at > wall_timeout:
            result.failures.append(
                f"plant_node did not finish within {wall_timeout:.0f} s (rig.wall_timeout); "
                f"last progress: {plant_log.summary or 'none'}\n{log_tail(result.nodes[PLANT_NODE].log)}"
            )
            return
        time.sleep(POLL_PERIOD)


def read_plant_summary(result: GraphRunResult) -> None:
    """A run stopped early (a node failed first): the plant's summary came at its stop."""
    if not result.summary and PLANT_NODE in result.nodes:
        plant_log = PlantLog(result.nodes[PLANT_NODE].log, lambda _message: None)
        plant_log.poll()
        result.summary = plant_log.summary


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


def stop_all(processes: dict[str, subprocess.Popen], result: GraphRunResult, say: Progress,
             left_out: frozenset[str] | None = None) -> None:
    """SIGINT every running node; SIGTERM, then SIGKILL, whatever is still there.

    The recorder goes last: the nodes wait for its acknowledgements of their last messages before
    they exit, and it drains what DDS still holds only after its SIGINT (``left_out``: the topics
    it does not record, not waited for).
    """
    groups = stop_stages(list(processes))
    for group in groups:
        running = [(n, processes[n]) for n in group if processes[n].poll() is None]
        if RECORDER_NODE in dict(running) and len(groups) > 1:
            wait_for_recorder(processes[RECORDER_NODE], result, say, left_out)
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
                settled = settled_code(result.nodes[name], proc.returncode, result, say)
                if settled != proc.returncode:
                    result.nodes[name].returncode = settled  # hung in its teardown after its work: a warning
                    continue
                result.nodes[name].killed = True
                result.failures.append(
                    f"{name} did not stop on SIGINT or SIGTERM and was killed (the stacks it hung in end"
                    f" its log)\n{log_tail(result.nodes[name].log, STACK_TAIL_LINES)}"
                )
    for name, proc in processes.items():
        outcome = result.nodes[name]
        if outcome.returncode is None:
            outcome.returncode = settled_code(outcome, proc.returncode, result, say)
            write_error = recorder_write_error(outcome.log) if name == RECORDER_NODE else ""
            if write_error:  # its summary or metadata.yaml did not fit: one line, no log tail
                result.failures.append(f"recorder: {write_error} (the bag was not finalised)")
            elif outcome.returncode != 0 and not outcome.killed and name != PLANT_NODE:
                result.failures.append(
                    f"{name} exited with code {outcome.returncode} when stopped\n{log_tail(outcome.log)}"
                )
