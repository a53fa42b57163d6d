"""What a graph run gave: each node's outcome, the plant's summary, the failures and the verdict.

``GraphRunResult`` is what ``launcher.run`` returns (and ``GraphRunError`` carries when
the run failed or was invalid); ``raise_for_outcome`` turns the failures into that error, in one
summary line first and the logs' tails after it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from rig_runtime.node_parameters import declared_exit_code
from suspension_bags.recorder_node_parameters import EXIT_WRITE_ERROR
from suspension_rig.errors import RigError

Progress = Callable[[str], None]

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


def quiet(_message: str) -> None:
    """The progress callback of a caller who asked for none."""


def log_tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    """The end of a node's log, indented, without its progress lines ("" if unreadable)."""
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    kept = [line for line in text if not line.startswith("RIG progress")][-lines:]
    return "\n".join("    " + line for line in kept)


def settled_code(outcome: NodeOutcome, code: int | None, result: GraphRunResult, say: Progress) -> int | None:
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


def raise_for_outcome(result: GraphRunResult) -> None:
    """``GraphRunError`` for a failed or invalid run: the summary line, then the logs' tails."""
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
