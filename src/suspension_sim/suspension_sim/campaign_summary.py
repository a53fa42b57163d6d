"""The summary of a campaign's rows: DIR/summary.md, DIR/summary.csv and PNGs (no Dask, no ROS).

Per law: the distribution of RMS and peak body acceleration and of peak suspension travel (box
plots and CDFs over the runs that did not diverge), the share of runs that diverged or exceeded
the travel limit, the worst runs with every input (and the ``rig simulate`` line that reruns
them), and a ranking by the median RMS body acceleration with every failed run (diverged or
over the travel limit) counted as the worst (inf).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from quarter_car_plant.parameters import PlantParameters
from suspension_sim.tables import markdown_table, write_csv

DISTRIBUTIONS = (
    ("rms_body_acceleration", "RMS body acceleration [m/s²]"),
    ("peak_body_acceleration", "peak body acceleration [m/s²]"),
    ("peak_suspension_travel", "peak suspension travel [m]"),
)
WORST_PER_LAW = 3


def _columns(table: Any) -> dict[str, list[Any]]:
    return {name: table.column(name).to_pylist() for name in table.column_names}


def _q(values: np.ndarray, q: float) -> float:
    return float(np.quantile(values, q)) if values.size else math.nan


def law_rows(cols: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """One row per law: counts, failure shares and the quantiles of the three distributions."""
    laws = list(dict.fromkeys(cols["law"]))
    law = np.array(cols["law"])
    diverged = np.array(cols["diverged"], dtype=bool)
    exceeded = np.array(cols["travel_exceeded"], dtype=bool)
    rows = []
    for name in laws:
        sel = law == name
        ok = sel & ~diverged
        row: dict[str, Any] = {
            "law": name,
            "runs": int(sel.sum()),
            "diverged": float(diverged[sel].mean()),
            "travel_exceeded": float(exceeded[sel].mean()),
            "failed": float((diverged | exceeded)[sel].mean()),
        }
        for metric, _ in DISTRIBUTIONS:
            v = np.array(cols[metric], dtype=float)[ok]
            v = v[np.isfinite(v)]
            row[f"{metric}_median"] = _q(v, 0.5)
            row[f"{metric}_p95"] = _q(v, 0.95)
            row[f"{metric}_max"] = float(v.max()) if v.size else math.nan
        # the comfort score: a failed run counts as the worst RMS (inf), so a law that fails in
        # more than half of its runs scores inf whatever its comfortable runs do
        rms = np.array(cols["rms_body_acceleration"], dtype=float)[sel]
        failed = (diverged | exceeded)[sel]
        score = np.where(failed | ~np.isfinite(rms), np.inf, rms)
        row["score"] = float(np.median(score)) if score.size else math.inf
        rows.append(row)
    rows.sort(key=lambda r: (r["score"], r["failed"]))
    for rank, row in enumerate(rows, 1):
        row["rank"] = rank
    return rows


def rerun_command(row: dict[str, Any]) -> str:
    """The ``./rig simulate`` line that reruns one run (every input of its row)."""
    parts = ["./rig simulate", f"--controller {row['law']}", f"--gain-set {row['gain_set']}"]
    for name, value in json.loads(row["gains"] or "{}").items():
        parts.append(f"--gain {name}={value!r}")
    road = row["road"]
    parts.append(f"--road {road}")
    prefix = f"road.{road}."
    for key, value in row.items():
        if key.startswith(prefix) and value is not None:
            parts.append(
                f"--road-param {key[len(prefix) :]}={value!r}"
                if isinstance(value, float)
                else f"--road-param {key[len(prefix) :]}={value}"
            )
    parts += [
        f"--rate-hz {row['rate_hz']!r}",
        f"--substeps {row['substeps']}",
        f"--delay {row['delay_steps']}",
        f"--duration {row['duration']!r}",
    ]
    if row.get("plant.alpha_scale") is not None:
        parts.append(f"--alpha-scale {row['plant.alpha_scale']!r}")
    if row.get("theta_hat_scale") is not None and math.isfinite(row["theta_hat_scale"]):
        parts.append(f"--theta-hat-scale {row['theta_hat_scale']!r}")
    plant = {k[len("plant.") :]: v for k, v in row.items() if k.startswith("plant.") and v is not None}
    plant.pop("alpha_scale", None)
    payload = plant.pop("payload", None)
    if payload is not None:  # a payload is body mass: the graph sets model.m_b
        plant["m_b"] = plant.get("m_b", PlantParameters().m_b) + payload
    parts += [f"--model {k}={float(v)!r}" for k, v in plant.items()]
    if row.get("compensation", "none") != "none":
        parts.append(f"--compensation {row['compensation']}")
    return " ".join(parts)


def worst_runs(cols: dict[str, list[Any]], per_law: int = WORST_PER_LAW) -> list[dict[str, Any]]:
    """Per law the diverged runs first, then the highest RMS body acceleration."""
    n = len(cols["run_id"])
    rows = [{k: v[i] for k, v in cols.items()} for i in range(n)]
    out = []
    for law in dict.fromkeys(cols["law"]):
        mine = [r for r in rows if r["law"] == law]

        def badness(r: dict[str, Any]) -> tuple[int, int, float]:
            rms = r["rms_body_acceleration"]
            return (
                int(r["diverged"]),
                int(r["travel_exceeded"]),
                rms if rms is not None and math.isfinite(rms) else math.inf,
            )

        out.extend(sorted(mine, key=badness, reverse=True)[:per_law])
    return out


def _plots(cols: dict[str, list[Any]], out_dir: Path, laws: Sequence[str]) -> list[Path]:
    from suspension_sim.figures import _pyplot, _save

    plt = _pyplot()
    law = np.array(cols["law"])
    diverged = np.array(cols["diverged"], dtype=bool)
    paths = []
    fig, axes = plt.subplots(1, len(DISTRIBUTIONS), figsize=(4.2 * len(DISTRIBUTIONS), 4.0))
    for ax, (metric, label) in zip(axes, DISTRIBUTIONS):
        data = []
        for name in laws:
            v = np.array(cols[metric], dtype=float)[(law == name) & ~diverged]
            data.append(v[np.isfinite(v)])
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(laws) + 1), labels=laws, rotation=30, ha="right")
        ax.set_title(label, fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
    paths.append(_save(fig, out_dir / "distributions.png"))
    plt.close(fig)
    fig, axes = plt.subplots(1, len(DISTRIBUTIONS), figsize=(4.2 * len(DISTRIBUTIONS), 3.6))
    for ax, (metric, label) in zip(axes, DISTRIBUTIONS):
        for name in laws:
            v = np.sort(np.array(cols[metric], dtype=float)[(law == name) & ~diverged])
            v = v[np.isfinite(v)]
            if v.size:
                ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", label=name)
        ax.set_xlabel(label, fontsize=9)
        ax.set_ylabel("share of runs")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    paths.append(_save(fig, out_dir / "cdf.png"))
    plt.close(fig)
    return paths


def write_summary(out_dir: Path, title: str | None = None) -> Path:
    """DIR/summary.md (+ summary.csv, distributions.png, cdf.png) from DIR's chunk files."""
    from suspension_sim.campaign_runner import MANIFEST, read_rows

    out_dir = Path(out_dir)
    table = read_rows(out_dir)
    cols = _columns(table)
    manifest = json.loads((out_dir / MANIFEST).read_text()) if (out_dir / MANIFEST).exists() else {}
    laws = law_rows(cols)
    _plots(cols, out_dir, [r["law"] for r in laws])
    summary_columns = (
        "rank",
        "law",
        "score",
        "runs",
        "failed",
        "diverged",
        "travel_exceeded",
        "rms_body_acceleration_median",
        "rms_body_acceleration_p95",
        "peak_body_acceleration_median",
        "peak_body_acceleration_p95",
        "peak_suspension_travel_median",
        "peak_suspension_travel_max",
    )
    headers = {
        "score": "score [m/s²]",
        "failed": "failed (share)",
        "diverged": "diverged (share)",
        "travel_exceeded": "over travel (share)",
        "rms_body_acceleration_median": "RMS x2' median [m/s²]",
        "rms_body_acceleration_p95": "RMS x2' p95",
        "peak_body_acceleration_median": "peak x2' median [m/s²]",
        "peak_body_acceleration_p95": "peak x2' p95",
        "peak_suspension_travel_median": "peak travel median [m]",
        "peak_suspension_travel_max": "peak travel max",
    }
    write_csv(laws, summary_columns, out_dir / "summary.csv")
    n = len(cols["run_id"])
    expected = manifest.get("runs")
    lines = [f"# Campaign {title or manifest.get('name', out_dir.name)}", ""]
    lines.append(
        f"{n} runs"
        + (f" of {expected}" if expected and expected != n else "")
        + f" from `{manifest.get('file', '?')}` (digest {manifest.get('digest', '?')}); rows in "
        "`chunks/*.parquet`, one per run with every input and metric."
    )
    if expected and expected != n:
        lines.append(
            f"\n**Incomplete:** {expected - n} runs are not in the chunks yet; rerun the command to resume."
        )
    lines += [
        "",
        "## Ranking",
        "",
        "By the score: the median RMS body acceleration with every failed run (diverged, or peak "
        "travel over the plant's limit) counted as the worst (inf). The other columns: quantiles over "
        "the runs that did not diverge.",
        "",
        markdown_table(laws, summary_columns, headers),
        "![distributions](distributions.png)",
        "",
        "![cdf](cdf.png)",
        "",
        "## Worst runs",
        "",
        f"Per law the {WORST_PER_LAW} worst: diverged first, then over the travel limit, then the highest "
        "RMS body acceleration. The command reruns one offline.",
        "",
    ]
    worst = worst_runs(cols)
    worst_cols = (
        "run_id",
        "law",
        "road",
        "rms_body_acceleration",
        "peak_body_acceleration",
        "peak_suspension_travel",
        "diverged",
        "travel_exceeded",
    )
    lines.append(
        markdown_table(
            worst,
            worst_cols,
            {
                "rms_body_acceleration": "RMS x2'",
                "peak_body_acceleration": "peak x2'",
                "peak_suspension_travel": "peak travel",
            },
        )
    )
    for row in worst:
        lines += [f"- run {row['run_id']} ({row['law']}): `{rerun_command(row)}`"]
    lines.append("")
    path = out_dir / "summary.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
