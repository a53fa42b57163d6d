"""The paper's figure panels, drawn from plain arrays (offline runs and bags use the same code).

One implementation of the plots, so a figure made from a recorded bag and one made from the
offline simulator are the same drawing of the same quantities.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

# The paper draws I&I thick and backstepping thin (figs 2-4); in figs 5-6 the known-parameter
# case is thick, adaptive I&I thin and tuning-function dashed.
LINE_STYLES: dict[str, dict[str, object]] = {
    "ii": {"linewidth": 2.6, "color": "tab:blue", "label": "I&I"},
    "backstepping": {"linewidth": 1.0, "color": "tab:red", "label": "backstepping"},
    "adaptive_ii": {"linewidth": 1.0, "color": "tab:green", "label": "adaptive I&I"},
    "adaptive_backstepping": {
        "linewidth": 1.2,
        "color": "tab:purple",
        "linestyle": "--",
        "label": "tuning-function backstepping",
    },
    "passive": {"linewidth": 1.0, "color": "0.5", "linestyle": ":", "label": "passive"},
}


def _pyplot() -> Any:
    """pyplot on the Agg backend (files only: the rig runs headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


@dataclass
class PanelSeries:
    """One run's time series for the paper's panels, SI units."""

    controller: str
    t: np.ndarray  # [s]
    body_acceleration: np.ndarray  # x2' [m/s^2]
    body_travel: np.ndarray  # x1 [m]
    suspension_travel: np.ndarray  # x1 - x3 [m]
    wheel_travel: np.ndarray  # x3 [m]
    road: np.ndarray  # r [m]
    theta_hat: np.ndarray | None = None  # [N/m^3], adaptive runs
    theta_true: float | None = None
    label: str | None = None
    style: dict[str, object] = field(default_factory=dict)

    def line_style(self, emphasis: bool = False) -> dict[str, object]:
        style = dict(LINE_STYLES.get(self.controller, {"linewidth": 1.0, "label": self.controller}))
        if emphasis:
            style["linewidth"] = 2.6
        style.update(self.style)
        if self.label:
            style["label"] = self.label
        return style


def plot_paper_panels(
    runs: Sequence[PanelSeries],
    title: str,
    path: Path,
    travel_limit: float = 0.08,
    emphasise: str | None = None,
) -> Path:
    """Write the paper's panels (body acceleration, body, suspension and wheel travel, and
    theta_hat when any run carries it) to a PNG and return its path."""
    plt = _pyplot()

    if not runs:
        raise ValueError("plot_paper_panels needs at least one run")
    adaptive = any(r.theta_hat is not None for r in runs)
    rows = 3 if adaptive else 2
    fig, axes = plt.subplots(rows, 2, figsize=(11, 3.0 * rows + 0.6), sharex=True)
    ax = axes.ravel()
    for run in runs:
        st = run.line_style(emphasis=(emphasise == run.controller))
        ax[0].plot(run.t, run.body_acceleration, **st)
        ax[1].plot(run.t, run.body_travel * 100.0, **st)
        ax[2].plot(run.t, run.suspension_travel * 100.0, **st)
        ax[3].plot(run.t, run.wheel_travel * 100.0, **st)
        if adaptive and run.theta_hat is not None:
            ax[4].plot(run.t, run.theta_hat, **st)
    ax[3].plot(runs[0].t, runs[0].road * 100.0, color="0.6", linewidth=0.8, label="road r")
    for lim in (travel_limit, -travel_limit):
        ax[2].axhline(lim * 100.0, color="k", linestyle=":", linewidth=0.8)
    ax[0].set_ylabel("body acceleration [m/s²]")
    ax[1].set_ylabel("body travel x1 [cm]")
    ax[2].set_ylabel("suspension travel x1-x3 [cm]")
    ax[3].set_ylabel("wheel travel x3 [cm]")
    if adaptive:
        truth = next((r.theta_true for r in runs if r.theta_true is not None), None)
        if truth is not None:
            ax[4].axhline(truth, color="k", linewidth=0.8, linestyle=":", label="θ* (true)")
        ax[4].set_ylabel("θ̂ [N/m³]")
        ax[4].legend(fontsize=8)
        ax[5].axis("off")
    for a in ax[: 2 * rows]:
        if a.axison:
            a.grid(True, alpha=0.3)
            a.set_xlabel("time [s]")
    ax[0].legend(fontsize=8)
    ax[3].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def plot_xy_table(
    x: np.ndarray,
    series: dict[str, np.ndarray],
    xlabel: str,
    ylabel: str,
    title: str,
    path: Path,
    logy: bool = False,
) -> Path:
    """A simple line plot of study results (one line per controller)."""
    plt = _pyplot()

    fig, a = plt.subplots(figsize=(7, 4.2))
    for name, y in series.items():
        style = {k: v for k, v in LINE_STYLES.get(name, {"label": name}).items() if k != "linewidth"}
        a.plot(x, y, marker="o", markersize=3, **style)
    if logy:
        a.set_yscale("log")
    a.set_xlabel(xlabel)
    a.set_ylabel(ylabel)
    a.set_title(title)
    a.grid(True, alpha=0.3)
    a.legend(fontsize=8)
    return _save(fig, path)
