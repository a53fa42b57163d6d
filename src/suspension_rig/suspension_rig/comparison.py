"""Offline comparison of recorded runs: the paper's panels and the metrics table from bags.

Works on any rosbag2 MCAP bag carrying the rig's topics (decoded with the schemas stored in the
bag, so the interface package need not be installed). One bag is one run:

- /plant/state (required): t = header.stamp, body acceleration x2', body travel x1,
  suspension travel x1 - x3, wheel travel x3, road r, spool x6, load pressure x5, the applied
  command and the spool-on-stop flag;
- /controller/status (optional): the controller's name and theta_hat per answered state step
  (the panel of theta_hat is drawn for adaptive laws); without it the name comes from
  /controller/command, else "unknown".

Metrics come from ``suspension_sim.metrics`` (the single implementation) and figures from
``suspension_sim.figures`` (the same drawing as the offline simulator's). Plant facts a bag does
not carry (true theta, limits, the settling reference) come from the bag's ``custom_data``
(keys ``theta_true``, ``travel_limit``, ``spool_limit``, ``settle_reference``), else from
arguments, else from nominal parameters; the settling reference defaults to the first sample
after the road's last non-zero rate (the end of a bump).

The run's verdict comes from the bag's ``custom_data`` (``rig.verdict`` = valid | invalid and
``rig.verdict_reasons``, a JSON list, stored by the launcher after the recording), else from the
last ``suspension_interfaces/msg/RunVerdict`` on ``/rig/verdict`` (the plant's, at the run's end),
else "unknown" (bags recorded before verdicts existed). Whatever it says, a run reads as invalid
when a repair lost some of its bag (custom_data ``rig.repaired``) or when plant states are missing
between its first and last step: a verdict was given on the complete run, not on what is left.
Messages are always decoded with the schema stored in the bag, so bags recorded before a field was
added (``run_id``) still read.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from rig_runtime.rig_topics import CONTROLLER_COMMAND, CONTROLLER_STATUS, PLANT_STATE, ROAD, RUN_VERDICT
from rig_runtime.stamps import seconds
from suspension_bags.errors import BagFormatError
from suspension_bags.metadata import REPAIRED_KEY, VERDICT_KEY, VERDICT_REASONS_KEY
from suspension_bags.reader import BagReader
from suspension_controllers.registry import adaptive_laws
from suspension_sim.figures import PanelSeries, plot_paper_panels
from suspension_sim.metrics import METRIC_UNITS, Metrics, compute_metrics
from suspension_sim.tables import markdown_table, write_csv

RUN_ID_KEY = "rig.run_id"
VERDICTS = ("valid", "invalid", "unknown")
_STATE_FIELDS = (
    "body_acceleration",
    "body_position",
    "suspension_travel",
    "wheel_position",
    "road_height",
    "spool_position",
    "load_pressure",
    "applied_command",
)


@dataclass
class BagRun:
    """One recorded run: its panel series, extra series for the metrics, and the metrics."""

    bag: Path
    controller: str
    gain_set: str
    steps: np.ndarray
    series: PanelSeries
    spool: np.ndarray
    load_pressure: np.ndarray
    command: np.ndarray
    spool_on_stop: np.ndarray
    metrics: Metrics
    verdict: str = "unknown"  # valid | invalid | unknown (a bag without a verdict)
    verdict_reasons: list[str] = field(default_factory=list)
    verdict_source: str = ""  # custom_data | /rig/verdict | "" (none)

    @property
    def invalid(self) -> bool:
        return self.verdict == "invalid"

    @property
    def label(self) -> str:
        return self.series.label or self.controller

    @property
    def missing_steps(self) -> int:
        """Plant states absent between the first and the last recorded step (0 for a complete run)."""
        return int(self.steps[-1] - self.steps[0] + 1 - self.steps.size) if self.steps.size else 0


def _custom_float(custom: dict[str, str], key: str, bag: Path) -> float | None:
    if key not in custom:
        return None
    try:
        return float(custom[key])
    except ValueError:
        raise BagFormatError(f"bag {bag}: custom_data {key}={custom[key]!r} is not a number") from None


def verdict_from_custom_data(custom: dict[str, str], bag: Path) -> tuple[str, list[str]] | None:
    """(verdict, reasons) stored by the launcher in custom_data, None if there is none;
    BagFormatError for a value that is not valid/invalid or reasons that are not a JSON list."""
    if VERDICT_KEY not in custom:
        return None
    verdict = custom[VERDICT_KEY].strip()
    if verdict not in ("valid", "invalid"):
        raise BagFormatError(
            f"bag {bag}: custom_data {VERDICT_KEY}={verdict!r} is neither 'valid' nor 'invalid'"
        )
    text = custom.get(VERDICT_REASONS_KEY, "").strip()
    try:
        reasons = json.loads(text) if text else []
    except ValueError:
        reasons = None
    if not isinstance(reasons, list):
        raise BagFormatError(f"bag {bag}: custom_data {VERDICT_REASONS_KEY} is not a JSON list of strings")
    return verdict, [str(r) for r in reasons]


def incomplete_run_verdict(
    verdict: str, reasons: list[str], repaired: str, missing: int
) -> tuple[str, list[str]]:
    """The verdict of a run whose bag is incomplete: invalid when a repair lost data (``repaired``,
    custom_data ``rig.repaired``) or ``missing`` plant states are absent, with that as a reason
    (the repair's once: ``rig repair`` already adds it to a stored verdict's reasons)."""
    added = []
    if repaired.strip() and not any(r.startswith("repair lost") for r in reasons):
        added.append(f"repair {repaired.strip()}")
    if missing > 0:
        added.append(f"{missing} plant states missing from the bag")
    if not added and not (repaired.strip() and verdict != "invalid"):
        return verdict, reasons
    return "invalid", reasons + added


def short_reasons(reasons: Sequence[str], limit: int | None = 80) -> str:
    """The reasons of an invalid run on one line: joined with '; ', cut at ``limit`` (None: whole)."""
    text = "; ".join(" ".join(r.split()) for r in reasons).replace("|", "/")
    return text if limit is None or len(text) <= limit else text[: limit - 3].rstrip() + "..."


def verdict_cell(run: BagRun) -> str:
    """``valid``, ``unknown`` or ``invalid: <every reason>`` (a table cell: a reason cut short
    could hide the one that matters)."""
    if run.verdict == "invalid" and run.verdict_reasons:
        return f"invalid: {short_reasons(run.verdict_reasons, None)}"
    return run.verdict


def disturbance_end_from_road(t: np.ndarray, road_rate: np.ndarray) -> float:
    """The first sample time after the last non-zero road rate (0 if the road never moves,
    0 too if it still moves at the last sample: no end of the disturbance in the record)."""
    moving = np.flatnonzero(np.abs(road_rate) > 0.0)
    if moving.size == 0 or moving[-1] + 1 >= t.size:
        return 0.0
    return float(t[moving[-1] + 1])


def load_run(
    bag: Path | str,
    *,
    theta_true: float | None = None,
    settle_reference: float | None = None,
    travel_limit: float | None = None,
    spool_limit: float | None = None,
) -> BagRun:
    """Extract one run from a bag; BagFormatError if the bag lacks /plant/state."""
    with BagReader(bag) as reader:
        reader.require_topics([PLANT_STATE])
        custom = reader.custom_data
        bag_dir = reader.bag_dir
        stored_verdict = verdict_from_custom_data(custom, bag_dir)
        optional: tuple[str, ...] = (CONTROLLER_STATUS, CONTROLLER_COMMAND, ROAD)
        if stored_verdict is None:
            optional += (RUN_VERDICT,)
        wanted = [PLANT_STATE] + [t for t in optional if t in reader.topics]
        verdict_messages: list[tuple[bool, list[str]]] = []
        states: dict[int, tuple[float, list[float], bool]] = {}
        theta_by_step: dict[int, float] = {}
        road_rate_by_step: dict[int, float] = {}
        names: list[str] = []
        gain_sets: list[str] = []
        for message, decoded in reader.decoded(wanted):
            try:
                if message.topic == PLANT_STATE:
                    states[int(decoded.step)] = (
                        seconds(decoded.header.stamp),
                        [float(getattr(decoded, f)) for f in _STATE_FIELDS],
                        bool(decoded.spool_on_stop),
                    )
                elif message.topic == CONTROLLER_STATUS:
                    theta_by_step[int(decoded.state_step)] = float(decoded.theta_hat)
                    names.append(str(decoded.controller))
                    gain_sets.append(str(decoded.gain_set))
                elif message.topic == ROAD:
                    road_rate_by_step[int(decoded.step)] = float(decoded.height_rate)
                elif message.topic == RUN_VERDICT:
                    verdict_messages.append((bool(decoded.valid), [str(r) for r in decoded.reasons]))
                elif CONTROLLER_STATUS not in wanted:  # the command names its law too
                    names.append(str(decoded.controller))
            except AttributeError as exc:
                raise BagFormatError(
                    f"bag {bag_dir}: {message.topic} does not carry the rig's message ({exc})"
                ) from None
    if not states:
        raise BagFormatError(f"bag {bag_dir} has no messages on {PLANT_STATE}")
    verdict, source = "unknown", ""
    reasons: list[str] = []
    if stored_verdict is not None:
        (verdict, reasons), source = stored_verdict, "custom_data"
    elif verdict_messages:  # the last one: a plant publishes once, at the end
        valid, reasons = verdict_messages[-1]
        verdict, source = ("valid" if valid else "invalid"), RUN_VERDICT
    steps = np.array(sorted(states))
    verdict, reasons = incomplete_run_verdict(verdict, list(reasons), custom.get(REPAIRED_KEY, ""),
                                              int(steps[-1] - steps[0] + 1 - steps.size))
    t = np.array([states[k][0] for k in steps])
    values = np.array([states[k][1] for k in steps]).T
    on_stop = np.array([states[k][2] for k in steps])
    series = dict(zip(_STATE_FIELDS, values))
    controller = max(set(names), key=names.count) if names else "unknown"
    gain_set = max(set(gain_sets), key=gain_sets.count) if gain_sets else ""

    # Every law reports theta_hat (the nominal theta if not adaptive): the metrics use it for all,
    # the panels draw it for the adaptive laws only, as the paper does.
    theta_hat = _held_series(steps, theta_by_step) if theta_by_step else None
    panel_theta_hat = theta_hat if controller in adaptive_laws() else None
    theta_true = theta_true if theta_true is not None else _custom_float(custom, "theta_true", bag_dir)
    if settle_reference is None:
        settle_reference = _custom_float(custom, "settle_reference", bag_dir)
    if settle_reference is None:
        if road_rate_by_step:
            road_rate = np.array([road_rate_by_step.get(int(k), 0.0) for k in steps])
        else:  # a change of height from sample i to i+1 counts as motion at sample i
            road_rate = np.append(np.diff(series["road_height"]), 0.0)
        settle_reference = disturbance_end_from_road(t, road_rate)
    limits = _default_limits()
    travel_limit = (
        travel_limit
        if travel_limit is not None
        else (_custom_float(custom, "travel_limit", bag_dir) or limits["travel_limit"])
    )
    spool_limit = (
        spool_limit
        if spool_limit is not None
        else (_custom_float(custom, "spool_limit", bag_dir) or limits["spool_limit"])
    )

    panel = PanelSeries(
        controller=controller,
        t=t,
        body_acceleration=series["body_acceleration"],
        body_travel=series["body_position"],
        suspension_travel=series["suspension_travel"],
        wheel_travel=series["wheel_position"],
        road=series["road_height"],
        theta_hat=panel_theta_hat,
        theta_true=theta_true,
        command=series["applied_command"],
        spool=series["spool_position"],
        load_pressure=series["load_pressure"],
    )
    metrics = compute_metrics(
        t,
        series["body_acceleration"],
        series["suspension_travel"],
        series["spool_position"],
        series["applied_command"],
        series["load_pressure"],
        theta_hat=theta_hat,
        theta_true=theta_true,
        spool_on_stop=on_stop,
        spool_limit=spool_limit,
        travel_limit=travel_limit,
        settle_reference=settle_reference,
    )
    panel.invalid = verdict == "invalid"
    return BagRun(
        Path(bag_dir),
        controller,
        gain_set,
        steps,
        panel,
        series["spool_position"],
        series["load_pressure"],
        series["applied_command"],
        on_stop,
        metrics,
        verdict,
        list(reasons),
        source,
    )


def _held_series(steps: np.ndarray, by_step: dict[int, float]) -> np.ndarray:
    """Values per state step; a step without one (e.g. the answer to the final state, which the
    launcher may stop the controller before it is recorded) holds the previous value."""
    values = np.full(steps.size, math.nan)
    last = math.nan
    for i, k in enumerate(steps.tolist()):
        last = by_step.get(int(k), last)
        values[i] = last
    return values


def _default_limits() -> dict[str, float]:
    from quarter_car_plant.parameters import PlantParameters

    nominal = PlantParameters()
    return {"travel_limit": float(nominal.travel_limit), "spool_limit": float(nominal.spool_limit)}


def label_runs(runs: Sequence[BagRun]) -> None:
    """Label runs by controller; add the bag name where two runs share a controller."""
    seen: dict[str, int] = {}
    for run in runs:
        seen[run.controller] = seen.get(run.controller, 0) + 1
    for run in runs:
        run.series.label = f"{run.controller} ({run.bag.name})" if seen[run.controller] > 1 else None


# ---------------------------------------------------------------------------------------------
# Tables

ROW_KEYS = ("bag", "controller", "verdict", "samples", "missing")
TABLE_COLUMNS = (
    "peak_body_acceleration",
    "rms_body_acceleration",
    "peak_suspension_travel",
    "peak_spool",
    "peak_command",
    "settling_time",
    "spool_saturation_time",
    "final_theta_hat_error",
    "travel_exceeded",
    "diverged",
)


def metrics_rows(runs: Iterable[BagRun]) -> list[dict[str, Any]]:
    rows = []
    for run in runs:
        row: dict[str, Any] = {
            "bag": run.bag.name,
            "controller": run.label,
            "verdict": verdict_cell(run),
            "verdict_reasons": "; ".join(run.verdict_reasons),
            "samples": int(run.steps.size),
            "missing": run.missing_steps,
        }
        row.update({name: run.metrics.as_dict()[name] for name in TABLE_COLUMNS})
        rows.append(row)
    return rows


def metrics_markdown(runs: Sequence[BagRun], title: str | None = None) -> str:
    """The metrics table as Markdown (one row per run, units in the header). The bag column is
    left out where each bag is named after its law (`<case>/<law>/`): it would repeat the law."""
    keys = [k for k in ROW_KEYS if k != "bag" or any(r.bag.name != r.controller for r in runs)]
    columns = [*keys, *TABLE_COLUMNS]
    headers = {
        name: f"{name} [{METRIC_UNITS[name]}]"
        for name in TABLE_COLUMNS
        if METRIC_UNITS.get(name) not in (None, "bool", "1")
    }
    heading = f"## {title}\n\n" if title else ""
    return heading + markdown_table(metrics_rows(runs), columns, headers)


def write_metrics_csv(runs: Sequence[BagRun], path: Path) -> Path:
    """The metrics table as CSV (SI values, full precision, inf/nan spelled out; the verdict
    plain and its reasons in full)."""
    rows = [{**row, "verdict": run.verdict} for row, run in zip(metrics_rows(runs), runs)]
    keys = list(ROW_KEYS)
    keys.insert(keys.index("verdict") + 1, "verdict_reasons")
    return write_csv(rows, [*keys, *TABLE_COLUMNS], path)


# ---------------------------------------------------------------------------------------------
# The comparison of several bags


@dataclass(frozen=True)
class ComparisonOutput:
    runs: list[BagRun]
    figure: Path
    markdown: Path
    csv: Path

    @property
    def invalid_runs(self) -> list[BagRun]:
        return [r for r in self.runs if r.invalid]


def compare_bags(
    bags: Sequence[Path | str],
    out_dir: Path | str,
    *,
    title: str | None = None,
    name: str = "comparison",
    theta_true: float | None = None,
    settle_reference: float | None = None,
    references: Sequence[PanelSeries] = (),
) -> ComparisonOutput:
    """Overlay the runs of ``bags`` in the paper's panels and tabulate their metrics into
    ``out_dir/<name>.png``, ``<name>.md`` and ``<name>.csv``; ``references`` (runs the bags are
    judged against, such as the 20 kHz offline run) are drawn behind them."""
    if not bags:
        raise ValueError("compare_bags needs at least one bag")
    runs = [load_run(b, theta_true=theta_true, settle_reference=settle_reference) for b in bags]
    label_runs(runs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    title = title or " vs ".join(r.label for r in runs)
    figure = plot_paper_panels([r.series for r in runs], title, out / f"{name}.png", references=references)
    markdown = out / f"{name}.md"
    markdown.write_text(metrics_markdown(runs, title), encoding="utf-8")
    table = write_metrics_csv(runs, out / f"{name}.csv")
    return ComparisonOutput(runs, figure, markdown, table)
