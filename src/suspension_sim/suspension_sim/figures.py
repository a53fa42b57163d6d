"""The paper's figure panels, drawn from plain arrays (offline runs and bags use the same code).

One implementation of the plots, so a figure made from a recorded bag and one made from the
offline simulator are the same drawing of the same quantities.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Sequence

import numpy as np

from quarter_car_plant.numeric_types import FloatArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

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


def _pyplot() -> ModuleType:
    """pyplot on the Agg backend (files only: the rig runs headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Figure, path: Path) -> Path:
    """Lay out ``fig``, write it to ``path`` (PNG at 110 dpi) and close it."""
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
    t: FloatArray  # [s]
    body_acceleration: FloatArray  # x2' [m/s^2]
    body_travel: FloatArray  # x1 [m]
    suspension_travel: FloatArray  # x1 - x3 [m]
    wheel_travel: FloatArray  # x3 [m]
    road: FloatArray  # r [m]
    theta_hat: FloatArray | None = None  # [N/m^3], adaptive runs
    theta_true: float | None = None
    label: str | None = None
    style: dict[str, object] = field(default_factory=dict)
    # the actuator's side, drawn when a run carries all three: what the valve was told, where the
    # spool went and the pressure it made (a saturated command or a spool on its stop shows here)
    command: FloatArray | None = None  # u applied [V]
    spool: FloatArray | None = None  # x6 [m]
    load_pressure: FloatArray | None = None  # x5 [Pa]
    invalid: bool = False  # a run whose verdict is invalid: drawn faded, "(invalid)" in its label

    @property
    def has_actuator(self) -> bool:
        """The run carries the actuator's series (command, spool, load pressure): they get panels."""
        return self.command is not None and self.spool is not None and self.load_pressure is not None

    def line_style(self, emphasis: bool = False) -> dict[str, object]:
        """Matplotlib line properties of this run (the law's style, thicker when ``emphasis``)."""
        style = dict(LINE_STYLES.get(self.controller, {"linewidth": 1.0, "label": self.controller}))
        if emphasis:
            style["linewidth"] = 2.6
        style.update(self.style)
        if self.label:
            style["label"] = self.label
        if self.invalid:
            style["label"] = f"{style.get('label', self.controller)} (invalid)"
            style["alpha"] = 0.55
        return style


def reference_style(run: PanelSeries) -> dict[str, object]:
    """A reference run (the 20 kHz offline run a realtime run is judged against): the law's
    colour, dotted and thin, behind the runs."""
    law = LINE_STYLES.get(run.controller, {})
    return {"linewidth": 1.3, "linestyle": ":", "color": law.get("color", "k"), "zorder": 1,
            "label": run.label or f"{law.get('label', run.controller)}, 20 kHz offline"}


def plot_paper_panels(
    runs: Sequence[PanelSeries],
    title: str,
    path: Path,
    travel_limit: float = 0.08,
    emphasise: str | None = None,
    references: Sequence[PanelSeries] = (),
    spool_limit: float = 0.01,
    command_limit: float = 1.0,
) -> Path:
    """Write the paper's panels (body acceleration, body, suspension and wheel travel, and
    theta_hat when any run carries it) to a PNG and return its path. When every run carries the
    actuator's series, the command, the spool and the load pressure get panels too. Invalid runs
    are drawn faded and named so (the title counts them); ``references`` (a realtime run's 20 kHz
    offline run) are drawn thin and black behind the runs."""
    plt = _pyplot()

    if not runs:
        raise ValueError("plot_paper_panels needs at least one run")
    adaptive = any(r.theta_hat is not None for r in runs)
    actuator = all(r.has_actuator for r in runs)
    rows = 4 if actuator else (3 if adaptive else 2)
    fig, axes = plt.subplots(rows, 2, figsize=(11, 3.0 * rows + 0.6), sharex=True)
    ax = axes.ravel()
    theta_ax = ax[7] if actuator else (ax[4] if adaptive else None)
    drawn = [(ref, reference_style(ref)) for ref in references]
    drawn += [(run, run.line_style(emphasis=(emphasise == run.controller))) for run in runs]
    for run, st in drawn:
        ax[0].plot(run.t, run.body_acceleration, **st)
        ax[1].plot(run.t, run.body_travel * 100.0, **st)
        ax[2].plot(run.t, run.suspension_travel * 100.0, **st)
        ax[3].plot(run.t, run.wheel_travel * 100.0, **st)
        if actuator and run.has_actuator:
            assert run.command is not None and run.spool is not None and run.load_pressure is not None
            ax[4].plot(run.t, run.command, **st)
            ax[5].plot(run.t, run.spool * 1000.0, **st)
            ax[6].plot(run.t, run.load_pressure / 1e6, **st)
        if theta_ax is not None and run.theta_hat is not None:
            theta_ax.plot(run.t, run.theta_hat, **st)
    ax[3].plot(runs[0].t, runs[0].road * 100.0, color="0.6", linewidth=0.8, label="road r")
    for lim in (travel_limit, -travel_limit):
        ax[2].axhline(lim * 100.0, color="k", linestyle=":", linewidth=0.8)
    ax[0].set_ylabel("body acceleration [m/s²]")
    ax[1].set_ylabel("body travel x1 [cm]")
    ax[2].set_ylabel("suspension travel x1-x3 [cm]")
    ax[3].set_ylabel("wheel travel x3 [cm]")
    if actuator:
        # the amplifier's limit and the spool's stops, where a run comes near them (drawn always,
        # they would flatten a command of a few mV into a line)
        peak_u = max(float(np.nanmax(np.abs(r.command))) for r in runs if r.command is not None)
        peak_x6 = max(float(np.nanmax(np.abs(r.spool))) for r in runs if r.spool is not None)
        if peak_u > 0.5 * command_limit:
            for lim in (command_limit, -command_limit):
                ax[4].axhline(lim, color="k", linestyle=":", linewidth=0.8)
        if peak_x6 > 0.5 * spool_limit:
            for lim in (spool_limit, -spool_limit):
                ax[5].axhline(lim * 1000.0, color="k", linestyle=":", linewidth=0.8)
        ax[4].set_ylabel("valve command u [V]")
        ax[5].set_ylabel("spool x6 [mm]")
        ax[6].set_ylabel("load pressure x5 [MPa]")
    if theta_ax is not None and adaptive:
        truth = next((r.theta_true for r in runs if r.theta_true is not None), None)
        if truth is not None:
            theta_ax.axhline(truth, color="k", linewidth=0.8, linestyle=":", label="θ* (true)")
        theta_ax.set_ylabel("θ̂ [N/m³]")
        theta_ax.legend(fontsize=8)
    if adaptive and not actuator:
        ax[5].axis("off")  # theta_hat alone on its row
    if actuator and not adaptive:
        ax[7].axis("off")
    for a in ax[: 2 * rows]:
        if a.axison:
            a.grid(True, alpha=0.3)
            a.set_xlabel("time [s]")
    ax[0].legend(fontsize=8)
    ax[3].legend(fontsize=8)
    invalid = sum(r.invalid for r in runs)
    fig.suptitle(title + (f" - {invalid} of {len(runs)} runs INVALID" if invalid else ""))
    return _save(fig, path)


def plot_xy_table(
    x: FloatArray,
    series: dict[str, FloatArray],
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
