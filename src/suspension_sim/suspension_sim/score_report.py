"""The files ``rig score`` writes: ranking and per-case tables (Markdown, CSV), a figure, the
benchmark's identity and the machine it ran on (score.json)."""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
from pathlib import Path
from typing import TypedDict

from suspension_controllers.registry import CONTROLLERS
from suspension_sim.score import PAPER_TIMINGS, ScoreReport, rows_as_dicts
from suspension_sim.tables import markdown_table, write_csv

RANKING_COLUMNS = (
    "rank", "law", "origin", "relative_rms_acceleration", "rms_body_acceleration", "peak_body_acceleration",
    "peak_suspension_travel", "travel_violations", "peak_command", "divergences",
)
RANKING_HEADERS = {
    "relative_rms_acceleration": "RMS accel / best [1]",
    "rms_body_acceleration": "mean RMS accel [m/s^2]",
    "peak_body_acceleration": "peak accel [m/s^2]",
    "peak_suspension_travel": "peak travel [m]",
    "travel_violations": "runs > 8 cm",
    "peak_command": "peak valve cmd [V]",
    "divergences": "diverged runs",
}
ROW_COLUMNS = (
    "part", "case", "law", "runs", "rms_body_acceleration", "peak_body_acceleration",
    "peak_suspension_travel",
    "travel_violations", "peak_command", "spool_saturation_time", "divergences",
)
ROW_HEADERS = {
    **RANKING_HEADERS,
    "rms_body_acceleration": "RMS accel [m/s^2]",
    "spool_saturation_time": "on spool stop [s]",
}


class MachineInfo(TypedDict):
    """The machine a score ran on: what its wall time depends on."""

    cpu: str  # the CPU model
    cores: int | None  # os.cpu_count()
    load_average_1_5_15: list[float]  # at the end of the run
    python: str  # the interpreter's version


def machine() -> MachineInfo:
    """CPU model, cores and load: what the wall time of a score depends on."""
    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return {"cpu": model, "cores": os.cpu_count(), "load_average_1_5_15": [round(v, 2) for v in load],
            "python": platform.python_version()}


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             timeout=10, cwd=Path(__file__).resolve().parent)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _figure(report: ScoreReport, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    parts = list(dict.fromkeys(r.part for r in report.rows))
    laws = [r.law for r in report.ranking]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(laws)), 4.0))
    width = 0.8 / max(1, len(parts))
    for j, part in enumerate(parts):
        means = []
        for law in laws:
            values = [r.rms_body_acceleration for r in report.rows if r.part == part and r.law == law]
            means.append(float(np.nanmean(values)) if values else np.nan)
        ax.bar(np.arange(len(laws)) + (j - (len(parts) - 1) / 2) * width, means, width, label=part)
    ax.set_xticks(np.arange(len(laws)), laws, rotation=30, ha="right")
    ax.set_ylabel("mean RMS body acceleration [m/s^2]")
    ax.set_yscale("log")
    ax.set_title(f"rig score v{report.identity()['benchmark_version']} (laws in rank order)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_score(report: ScoreReport, out_dir: Path, command: str) -> dict[str, Path]:
    """score.md, ranking.csv, cases.csv, score.png and score.json in ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ranking = rows_as_dicts(report.ranking)
    rows = rows_as_dicts(report.rows)
    paths = {
        "ranking_csv": write_csv(ranking, RANKING_COLUMNS, out_dir / "ranking.csv"),
        "cases_csv": write_csv(rows, ROW_COLUMNS, out_dir / "cases.csv"),
        "figure": _figure(report, out_dir / "score.png"),
    }
    identity = report.identity()
    machine_info = machine()
    sources = CONTROLLERS.sources()
    # a law with a diverged case has an infinite relative score: say why in the Markdown
    shown = [{**r, "relative_rms_acceleration": "inf (a run diverged)"}
             if r["relative_rms_acceleration"] == float("inf") else r for r in ranking]
    info = {
        **identity,
        "laws": {law: {"origin": sources[law].origin, "distribution": sources[law].distribution,
                       "compiled_step": sources[law].compiled_step} for law in report.laws},
        "paper_timings": PAPER_TIMINGS,
        "command": command,
        "machine": machine_info,
        "date_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "commit": _commit(),
        "wall_s": round(report.wall_s, 1),
    }
    paths["json"] = out_dir / "score.json"
    paths["json"].write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
    m = machine_info
    standard = "" if identity["standard"] else (
        " **Partial run** (not every case or not the standard draws): not comparable with a full score.")
    text = [
        f"# rig score, benchmark v{identity['benchmark_version']}",
        "",
        f"`{command}`: {info['date_utc']}, commit {info['commit']}, {m['cpu']} ({m['cores']} cores, load "
        f"{m['load_average_1_5_15'][0]} at the end), {info['wall_s']} s wall.{standard}",
        "",
        f"Paper cases {', '.join(identity['paper_cases'])} at 20 kHz (gain set paper) and at 1 kHz with one "
        f"period of delay (rig_1khz); robustness: {identity['robustness_draws']} ISO 8608 roads and plants, "
        f"seed {identity['robustness_seed']} (1 kHz, one period of delay, rig_1khz). Ranked by diverged "
        "runs, then the mean over cases of RMS body acceleration relative to the best law of the case; "
        "runs beyond the 8 cm travel limit are a column, not a rank key (suspension_sim/score.py).",
        "",
        "## Ranking",
        "",
        markdown_table(shown, RANKING_COLUMNS, RANKING_HEADERS).rstrip("\n"),
        "",
        "## Per case",
        "",
        markdown_table(rows, ROW_COLUMNS, ROW_HEADERS).rstrip("\n"),
        "",
        "![score](score.png)",
        "",
    ]
    no_compiled = [law for law in report.laws if not sources[law].compiled_step]
    if no_compiled:
        text += [f"Laws without a compiled step (ran their Python code): {', '.join(no_compiled)}.", ""]
    paths["markdown"] = out_dir / "score.md"
    paths["markdown"].write_text("\n".join(text), encoding="utf-8")
    return paths
