"""Rows of results as Markdown and CSV: the one table writer of every report."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Mapping, Sequence, SupportsFloat


def format_cell(value: object) -> str:
    """Human-readable cell: 4 significant digits, yes/no, '-' for NaN, 'not settled' for inf."""
    if isinstance(value, (bool,)) or type(value).__name__ == "bool_":
        return "yes" if value else "no"
    if isinstance(value, float) or (
        type(value).__name__.startswith("float") and isinstance(value, SupportsFloat)  # numpy's
    ):
        v = float(value)
        if math.isnan(v):
            return "-"
        if math.isinf(v):
            return "not settled" if v > 0 else "-inf"
        return f"{v:.4g}"
    return str(value)


def markdown_table(
    rows: Sequence[Mapping[str, object]], columns: Sequence[str], headers: Mapping[str, str] | None = None
) -> str:
    """A Markdown table of ``rows`` with ``columns`` (``headers`` renames them), cells by ``format_cell``."""
    headers = headers or {}
    head = [headers.get(c, c) for c in columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(" --- " for _ in head) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(format_cell(row.get(c, "")) for c in columns) + " |")
    return "\n".join(lines) + "\n"


def write_csv(rows: Sequence[Mapping[str, object]], columns: Sequence[str], path: Path) -> Path:
    """Full-precision CSV (floats by repr, so values read back exactly)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(float(v)) if isinstance(v, float) else v) for k, v in row.items()})
    return path
