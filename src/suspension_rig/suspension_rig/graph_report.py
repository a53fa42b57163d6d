"""The main job: the paper's five cases through the ROS node graph, recorded, then compared.

For every paper case scenario (``ros2_ws/scenarios/paper_case*.yaml``) and every law of its
``rig.controllers``: ``run_plan.plan_run`` plans the run and ``launcher.run`` runs road, plant,
controller and recorder in lockstep, recording into ``<bags>/<case>/<controller>/``; the bag's
``custom_data`` is annotated with what the comparison needs and a bag does not carry
(``plant_facts``: scenario, true theta, settling reference, limits). Then
``comparison.compare_bags`` writes one figure and metrics table per case into the report
folder, and ``report.md`` / ``metrics.csv`` collect them.

Each run records into a staging directory first; the bag in ``<bags>`` is replaced only when the
run's deterministic content differs from it (``bag_format.content_difference``: every message
except the wall-clock topic /plant/timing, without run ids and compute times, and the custom_data
that describes the run). An unchanged run leaves the committed bag byte for byte, so rerunning
the main job on an unchanged tree leaves no diff. The report's run table shows the wall time and
steps/s of the runs this invocation made (an unchanged bag keeps the timings of the run that
recorded it in its metadata); ``--compare-only`` runs nothing and shows the bags' own.
"""

from __future__ import annotations

import csv
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from quarter_car_plant.parameters import PlantParameters
from suspension_bags.errors import BagFormatError
from suspension_bags.fingerprint import content_difference
from suspension_bags.metadata import annotate_bag, read_custom_data
from suspension_rig.comparison import ComparisonOutput, compare_bags, metrics_rows, verdict_cell
from suspension_rig.plant_facts import plant_facts
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE, Scenario, available, resolve

Progress = Callable[[str], None]
PAPER_CASE_PREFIX = "paper_case"


@dataclass
class RunRecord:
    case: str
    controller: str
    bag: Path
    ok: bool
    wall_time: float = 0.0
    summary: dict[str, Any] = field(default_factory=dict)
    error: str = ""
    bag_outcome: str = ""  # new | replaced | unchanged ("" when the graph did not run)
    bag_change: str = ""  # the first deterministic difference that made a bag be replaced


@dataclass
class ReportResult:
    out_dir: Path
    runs: list[RunRecord]
    comparisons: dict[str, ComparisonOutput]
    index: Path
    realtime: list[Any] = field(default_factory=list)  # realtime_report.RealtimeRecord, one per run
    realtime_index: Path | None = None

    @property
    def failures(self) -> list[RunRecord]:
        return [r for r in self.runs if not r.ok]


def paper_scenarios(selection: Sequence[str] = ()) -> list[Scenario]:
    """The paper case scenarios in case order; ``selection`` by number (``2``) or name."""
    names = sorted(n for n in available() if n.startswith(PAPER_CASE_PREFIX))
    if not names:
        raise ValueError("no paper_case*.yaml scenarios found (ros2_ws/scenarios or RIG_SCENARIO_PATH)")
    if selection:
        chosen = []
        for item in selection:
            match = [n for n in names if n == item or n.startswith(f"{PAPER_CASE_PREFIX}{item}_")]
            if not match:
                raise ValueError(
                    f"unknown paper case {item!r}; known: {', '.join(names)} (or 1-{len(names)})"
                )
            chosen += [m for m in match if m not in chosen]
        names = chosen
    return [resolve(n) for n in names]


RUN_INFO_KEYS = ("steps_per_second", "late_commands", "rejected_commands", "fallback_steps")


def _run_info(record: RunRecord) -> dict[str, str]:
    """How the run went, kept in the bag so a --compare-only report can show it again."""
    info = {"run_wall_time": repr(record.wall_time)}
    info.update({f"run_{k}": repr(record.summary[k]) for k in RUN_INFO_KEYS if k in record.summary})
    return info


def _restore_run_info(record: RunRecord) -> None:
    custom = read_custom_data(record.bag)
    try:
        record.wall_time = float(custom.get("run_wall_time", "nan"))
        for key in RUN_INFO_KEYS:
            if f"run_{key}" in custom:
                value = float(custom[f"run_{key}"])
                record.summary[key] = value if key == "steps_per_second" else int(value)
    except ValueError:
        pass  # a hand-edited bag: the table shows what is left


def _check_bag_dir(bag: Path) -> None:
    """An earlier run's bag may be replaced; anything else in its place is refused (before a run)."""
    if bag.exists() and (
        not bag.is_dir() or any(p.suffix not in (".mcap", ".yaml", ".damaged") for p in bag.iterdir())
    ):
        raise ValueError(f"{bag} exists and is not a bag of an earlier report; move it away")


def keep_or_replace(staged: Path, bag: Path) -> tuple[str, str]:
    """Put the freshly recorded ``staged`` bag at ``bag`` unless ``bag`` already holds the same
    deterministic content: (``new`` | ``replaced`` | ``unchanged``, the difference found). An
    unchanged bag keeps its files byte for byte; the staged copy is removed either way."""
    if not bag.exists():
        outcome, difference = "new", ""
    else:
        try:
            difference = content_difference(bag, staged)
        except BagFormatError as exc:  # a damaged committed bag is replaced
            difference = f"the earlier bag is unreadable ({exc})"
        outcome = "replaced" if difference else "unchanged"
    if outcome == "unchanged":
        shutil.rmtree(staged)
        return outcome, ""
    _check_bag_dir(bag)
    if bag.exists():
        shutil.rmtree(bag)
    bag.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(staged), str(bag))
    return outcome, difference


def run_report(
    out_dir: Path,
    bags_dir: Path,
    *,
    domain_id: int,
    cases: Sequence[str] = (),
    overrides: dict[str, Any] | None = None,
    run_graph: bool = True,
    offline_check: bool = True,
    realtime: bool = True,
    progress: Progress | None = None,
) -> ReportResult:
    """Run (unless ``run_graph`` is False: compare existing bags) and write the report; with
    ``realtime`` also the realtime section (realtime_report: 1 kHz realtime runs, realtime.md)."""
    from suspension_rig.errors import RigError
    from suspension_rig.launcher import run
    from suspension_rig.run_plan import plan_run

    say = progress or (lambda _m: None)
    scenarios = paper_scenarios(cases)
    plan = [(sc, law) for sc in scenarios for law in (sc.rig.controllers or (sc.controller,))]
    runs: list[RunRecord] = []
    started = time.monotonic()
    staging = Path(tempfile.mkdtemp(prefix="rig-report-")) if run_graph else None
    try:
        for index, (sc, law) in enumerate(plan, start=1):
            case_overrides = {f"{CONTROLLER_NODE}.controller": law, **(overrides or {})}
            bag = bags_dir / sc.name / law
            record = RunRecord(sc.name, law, bag, ok=False)
            runs.append(record)
            if staging is None:
                record.ok = bag.exists()
                record.error = "" if record.ok else f"no bag {bag} (run without --compare-only first)"
                if record.ok:
                    _restore_run_info(record)
                continue
            staged = staging / sc.name / law  # the same directory name: the same .mcap file name
            run_plan = plan_run(sc, domain_id=domain_id, overrides=case_overrides, record_dir=staged)
            run_sc = run_plan.scenario
            say(
                f"[{index}/{len(plan)}] {sc.name}: {law} ({run_sc.steps} steps at {run_sc.rate_hz:g} Hz), "
                f"recording to {bag}"
            )
            _check_bag_dir(bag)
            staged.parent.mkdir(parents=True, exist_ok=True)
            try:
                result = run(run_plan, progress=lambda m: say(f"  {m}"))
            except RigError as exc:
                record.error = str(exc).splitlines()[0]
                say(f"  FAILED: {record.error} (the bag in {bag.parent} is left as it was)")
                continue
            record.ok = True
            record.wall_time = result.wall_time
            record.summary = dict(result.summary)
            annotate_bag(staged, {**plant_facts(run_sc), "controller": law, **_run_info(record)})
            record.bag_outcome, record.bag_change = keep_or_replace(staged, bag)
            # the table keeps this run's timings, whatever an unchanged bag recorded days earlier
            change = f": {record.bag_change}" if record.bag_change else ""
            say(
                f"  done in {result.wall_time:.1f} s ({result.summary.get('steps_per_second', 0):.0f} "
                f"steps/s); bag {record.bag_outcome}{change}"
            )
    finally:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    comparisons: dict[str, ComparisonOutput] = {}
    for sc in scenarios:
        bags = [r.bag for r in runs if r.case == sc.name and r.ok]
        if not bags:
            continue
        title = _case_title(sc.with_overrides(overrides or None))
        say(f"comparing {sc.name}: {len(bags)} runs -> {out_dir / sc.name}.png")
        comparisons[sc.name] = compare_bags(bags, out_dir, title=title, name=sc.name)
    agreement: list[OfflineAgreement] = []
    if offline_check:
        for sc in scenarios:
            if sc.name in comparisons:
                say(f"offline simulator check of {sc.name}")
                agreement += offline_agreement(sc.with_overrides(overrides or None), comparisons[sc.name])
    realtime_records: list[Any] = []
    realtime_index = None
    if realtime:
        from suspension_rig import realtime_report

        # the user's overrides too (a shorter duration, say); rate, timing, gains and compensation
        # are the section's own
        realtime_records = realtime_report.run_realtime_section(
            [sc.with_overrides(overrides or None) for sc in scenarios], bags_dir, domain_id=domain_id,
            run_graph=run_graph, progress=say)
        rt_comparisons = realtime_report.add_fidelity(realtime_records, scenarios, out_dir, say)
        realtime_index = out_dir / "realtime.md"
        realtime_index.write_text(realtime_report.realtime_markdown(realtime_records, rt_comparisons),
                                  encoding="utf-8")
    say(f"report assembled in {time.monotonic() - started:.0f} s")
    index_path = _write_index(out_dir, scenarios, runs, comparisons, agreement, realtime=realtime,
                              timings_recorded=not run_graph)
    _write_all_metrics(out_dir / "metrics.csv", comparisons)
    return ReportResult(out_dir, runs, comparisons, index_path, realtime_records, realtime_index)


@dataclass(frozen=True)
class OfflineAgreement:
    """How far a recorded graph run is from the offline simulator's run of the same case."""

    case: str
    controller: str
    steps: int
    body_acceleration: float  # max |x2' graph - x2' offline| [m/s^2]
    body_travel: float  # max |x1 graph - x1 offline| [m]


def offline_run(sc: Scenario, controller: str) -> Any:
    """The offline simulator's run of ``sc`` with ``controller``: the same effective parameters
    the nodes get (true plant, alpha scale, initial state, road, nominal model, gain set and gain
    overrides, theta_hat scale, rate, substeps, delay), so a lockstep run must equal it exactly."""
    from road_profile.registry import make_profile
    from road_profile.road_node_parameters import profile_values
    from suspension_controllers.registry import CONTROLLERS, make_controller
    from suspension_sim.simulator import simulate

    def prefixed(values: dict[str, Any], prefix: str) -> dict[str, Any]:
        return {k[len(prefix):]: v for k, v in values.items() if k.startswith(prefix)}

    plant = sc.effective(PLANT_NODE)
    ctrl = sc.effective(CONTROLLER_NODE)
    road_values = sc.effective(ROAD_NODE)
    nominal = PlantParameters(**prefixed(ctrl, "nominal."))
    law = make_controller(controller, nominal, str(ctrl["gain_set"]), **prefixed(ctrl, f"{controller}."))
    theta0 = float(ctrl["theta_hat_scale"]) * nominal.theta if CONTROLLERS[controller].adaptive else None
    return simulate(
        law,
        make_profile(road_values["profile"], **profile_values(road_values, road_values["profile"])),
        PlantParameters(**prefixed(plant, "model.")),
        plant_alpha_scale=float(plant["alpha_scale"]),
        x0=[float(v) for v in plant["initial_state"]],
        theta_hat0=theta0,
        duration=sc.duration,
        rate_hz=sc.rate_hz,
        substeps=int(plant["substeps"]),
        delay_steps=int(plant["command_delay_steps"]),
        on_divergence="stop",
    )


def offline_agreement(sc: Scenario, comparison: ComparisonOutput) -> list[OfflineAgreement]:
    """Compare every recorded run of ``sc`` with ``offline_run``, step by step. The lockstep rig
    steps the same SampledPlant as the simulator, so the expected difference is zero."""
    import numpy as np

    results = {run.controller: offline_run(sc, run.controller) for run in comparison.runs}
    out = []
    for run in comparison.runs:
        offline = results.get(run.controller)
        if offline is None:
            continue
        steps = run.steps[run.steps < offline.t.size]
        graph_index = np.searchsorted(run.steps, steps)
        accel = run.series.body_acceleration[graph_index] - offline.body_acceleration[steps]
        travel = run.series.body_travel[graph_index] - offline.states[steps, 0]
        out.append(
            OfflineAgreement(
                sc.name,
                run.controller,
                int(steps.size),
                float(np.nanmax(np.abs(accel))),
                float(np.nanmax(np.abs(travel))),
            )
        )
    return out


def _case_title(sc: Scenario) -> str:
    """Short enough for a figure title: the paper's figure caption (cases.PAPER_CASES) and the rig."""
    from suspension_sim.cases import PAPER_CASES

    n = sc.rig.paper_case
    if n is not None and 1 <= n <= len(PAPER_CASES):
        caption = PAPER_CASES[n - 1].title
    else:
        caption = sc.rig.description or sc.name
    return f"{caption} (ROS graph, lockstep {sc.rate_hz:g} Hz)"


def _write_all_metrics(path: Path, comparisons: dict[str, ComparisonOutput]) -> None:
    rows = [{"case": case, **row} for case, comp in comparisons.items() for row in metrics_rows(comp.runs)]
    if not rows:
        return
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def _write_index(
    out_dir: Path,
    scenarios: Sequence[Scenario],
    runs: Sequence[RunRecord],
    comparisons: dict[str, ComparisonOutput],
    agreement: Sequence[OfflineAgreement] = (),
    realtime: bool = False,
    timings_recorded: bool = False,
) -> Path:
    """report.md: the runs' timings are this invocation's, or with ``timings_recorded``
    (``--compare-only``) those the bags recorded, and the text says which."""
    recorded = sum(r.wall_time for r in runs if r.ok and r.wall_time == r.wall_time)
    whose = "as the bags recorded them" if timings_recorded else "of this run of the job"
    lines = [
        "# The paper's five cases through the ROS 2 node graph",
        "",
        "Generated by `rig report`: every case and law ran as separate road, plant, controller and "
        "recorder processes in lockstep (real DDS), recorded into rosbag2 MCAP bags; figures and "
        "metrics are computed from the bags (`rig compare`), with the same code as the offline simulator.",
        "",
        f"{len(runs)} runs, {sum(r.ok for r in runs)} succeeded"
        + (f"; the runs took {recorded:.0f} s of wall time." if recorded else ".")
        + f" Wall time and steps/s {whose}.",
        "",
    ]
    if realtime:
        lines += [
            "The same cases through the 1 kHz realtime rig (paper gains, `profile` compensation, one "
            "period of delay; lateness is the machine's): [realtime.md](realtime.md).",
            "",
        ]
    lines += [
        "| case | controller | bag | verdict | wall time [s] | steps/s | late | rejected | fallback steps "
        "| result |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    verdicts = {run.bag: verdict_cell(run) for comp in comparisons.values() for run in comp.runs}
    for r in runs:
        s = r.summary
        cells = [
            r.case,
            r.controller,
            f"`{r.bag}`",
            verdicts.get(r.bag, "-"),
            f"{r.wall_time:.1f}",
            f"{s.get('steps_per_second', 0):.0f}",
            s.get("late_commands", "-"),
            s.get("rejected_commands", "-"),
            s.get("fallback_steps", "-"),
            "ok" if r.ok else "FAILED: " + r.error,
        ]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    if agreement:
        lines += [
            "",
            "## Agreement with the offline simulator",
            "",
            "Each recorded run against the offline simulator run with the scenario's effective "
            "parameters (plant, road, nominal model, gains, rate, substeps, delay), step by step "
            "(the lockstep rig steps the same plant code: expected 0).",
            "",
            "| case | controller | steps compared | max abs diff x2' [m/s^2] | max abs diff x1 [m] |",
            "| --- | --- | --- | --- | --- |",
        ]
        lines += [
            f"| {a.case} | {a.controller} | {a.steps} | {a.body_acceleration:.3g} | {a.body_travel:.3g} |"
            for a in agreement
        ]
    for sc in scenarios:
        comp = comparisons.get(sc.name)
        if comp is None:
            continue
        lines += [
            "",
            comp.markdown.read_text(encoding="utf-8").strip(),
            "",
            f"![{sc.name}]({comp.figure.name})",
        ]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
