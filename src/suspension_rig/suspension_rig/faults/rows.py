"""One row of the fault matrix (``FaultRow``, one ``Check`` per promise) and the markdown table."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence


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
