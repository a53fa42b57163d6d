"""The main job's realtime section: the paper cases through the 1 kHz realtime rig.

The lockstep report (graph_report) shows that the graph computes what the offline simulator
computes. This section shows what a hardware-in-the-loop rig does with the same laws: the plant
paced by the wall clock at 1 kHz, the paper's own gains, one period of declared transport delay
(pipelined timing, d = 1) and the controller's ``profile`` delay compensation (10 sub-commands a
period, the law run along its predicted trajectory). Each run's late share, trip and verdict come
from the plant; its figures from its bag; its fidelity from the same law and case at 20 kHz
offline (studies.reference_metrics), with the fidelity bounds (studies.within_fidelity).

Realtime bags are not deterministic (lateness is the machine's), so they are recorded under
``BAGS/realtime_1khz/<case>/<law>`` (node logs in ``<law>.logs`` beside) and not committed; their
section is ``realtime.md`` beside report.md, so ``rig report --compare-only`` on a clean clone
still reproduces report.md from the lockstep bags.

Validity: every run tolerates the late share the realtime scenario declares
(``realtime_1khz_demo``'s ``plant_node.verdict.max_late_share``, ``tolerated_late_share``), or its
``rig.late_share_floor_factor`` times the machine's OS floor measured before the section, whichever
is larger (``suspension_rig.realtime_tolerance``: the same for every run, stated beside each); the
plant judges it (a run with more late commands than that is invalid, as is a tripped one), and a
run is *valid* when the plant's verdict is valid and its figures are within the fidelity bounds.
A realtime run that the plant judged invalid is reported as such, never as a success.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from rig_runtime.rig_topics import PLANT_STATE
from suspension_bags.errors import BagFormatError
from suspension_bags.metadata import annotate_bag, read_custom_data
from suspension_bags.reader import BagReader
from suspension_rig.comparison import VERDICT_KEY, VERDICT_REASONS_KEY
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, Scenario, resolve

Progress = Callable[[str], None]
REALTIME_DIR = "realtime_1khz"
REALTIME_SCENARIO = "realtime_1khz_demo"  # declares the late share a realtime run tolerates
TOLERANCE_PARAMETER = "verdict.max_late_share"
REALTIME_RATE_HZ = 1000.0
# the scenario of every realtime run: the case's road, plant and laws, the rig's realtime loop
REALTIME_OVERRIDES: dict[str, Any] = {
    "rate_hz": REALTIME_RATE_HZ,
    "plant_node.mode": "realtime",
    "plant_node.timing": "pipelined",
    "plant_node.pipeline_steps": 1,
    "plant_node.substeps": 10,
    "controller_node.gain_set": "paper",
    "controller_node.compensation": "profile",
    "controller_node.law_kernel": "compiled",  # the same commands as the Python law, in time for 1 kHz
}
RUN_KEYS = ("late_commands", "step", "tripped_at", "held_steps", "rejected_commands", "command_latency_p50",
            "command_latency_p99", "steps_per_second")


@dataclass
class RealtimeRecord:
    case: str
    controller: str
    bag: Path
    recorded: bool = False  # a bag exists (a run that failed to start has none)
    has_states: bool = False  # the bag holds plant states (a plant that never started sent none)
    summary: dict[str, Any] = field(default_factory=dict)
    verdict: str = "unknown"  # the plant's: valid | invalid (| unknown)
    reasons: tuple[str, ...] = ()
    error: str = ""
    metrics: dict[str, float] = field(default_factory=dict)
    reference: dict[str, float] = field(default_factory=dict)
    tolerance: float = float("nan")  # the late share the run tolerated (its plant's max_late_share)
    tolerance_source: str = ""  # how that tolerance was derived (realtime_tolerance.Tolerance.describe)

    @property
    def late_share(self) -> float:
        steps = float(self.summary.get("step") or 0)
        return float(self.summary.get("late_commands", 0)) / steps if steps else float("nan")

    @property
    def fidelity(self) -> bool:
        """Within the fidelity bounds against the 20 kHz offline reference (False when unknown)."""
        from suspension_sim.studies import within_fidelity

        m, ref = self.metrics, self.reference
        if not (m and ref):
            return False
        return within_fidelity(False, m["rms_body_acceleration"] / ref["rms_body_acceleration"] - 1.0,
                               m["peak_body_acceleration"] / ref["peak_body_acceleration"] - 1.0,
                               m["peak_suspension_travel"])

    @property
    def valid(self) -> bool:
        """The plant's verdict (late share within the tolerance, not tripped, ...) and fidelity."""
        return self.recorded and self.has_states and self.verdict == "valid" and self.fidelity


def tolerated_late_share(scenario: Scenario | str = REALTIME_SCENARIO) -> float:
    """The late share the realtime scenario declares it tolerates (``plant_node.verdict.max_late_share``)."""
    return float(resolve(scenario).effective(PLANT_NODE)[TOLERANCE_PARAMETER])


def realtime_scenario(sc: Scenario, law: str, tolerance: float | None = None) -> Scenario:
    """The case ``sc`` as a realtime run of ``law``, tolerating ``tolerance`` late commands
    (default: what the realtime scenario declares)."""
    share = tolerated_late_share() if tolerance is None else tolerance
    return sc.with_overrides({**REALTIME_OVERRIDES, f"{PLANT_NODE}.{TOLERANCE_PARAMETER}": share,
                              f"{CONTROLLER_NODE}.controller": law})


def run_realtime_section(
    scenarios: Sequence[Scenario],
    bags_dir: Path,
    *,
    domain_id: int,
    run_graph: bool = True,
    progress: Progress | None = None,
    process_tuning: str | None = "realtime",
    floor_seconds: float | None = None,
) -> list[RealtimeRecord]:
    """Run (or with ``run_graph`` False, read back) every law of every case in the realtime rig,
    each tolerating the section's tolerance (the OS floor measured first, ``floor_seconds``: default
    ``realtime_tolerance.FLOOR_SECONDS``, 0 = not measured: the declared share alone)."""
    from suspension_rig.errors import RigError
    from suspension_rig.launcher import GraphRunError, run
    from suspension_rig.plant_facts import plant_facts
    from suspension_rig.run_plan import plan_run

    say = progress or (lambda _m: None)
    plan = [(sc, law) for sc in scenarios for law in (sc.rig.controllers or (sc.controller,))]
    records: list[RealtimeRecord] = []
    allowed = section_tolerance(say, floor_seconds) if run_graph and plan else None
    for index, (sc, law) in enumerate(plan, start=1):
        bag = bags_dir / REALTIME_DIR / sc.name / law
        record = RealtimeRecord(sc.name, law, bag)
        records.append(record)
        if run_graph:
            run_sc = realtime_scenario(sc, law, allowed.late_share if allowed else None)
            say(f"[realtime {index}/{len(plan)}] {sc.name}: {law}, 1 kHz realtime, paper gains, profile, "
                f"d = 1 ({run_sc.steps} steps), recording to {bag}")
            # the node logs beside the bag: a late or tripped run is the one whose logs are wanted
            logs = bag.parent / f"{law}.logs"
            for old in (bag, logs):
                if old.exists():
                    shutil.rmtree(old)  # the previous run's: realtime bags are measurements, not references
            bag.parent.mkdir(parents=True, exist_ok=True)
            started = time.monotonic()
            result = None
            try:
                run_plan = plan_run(run_sc, domain_id=domain_id, record_dir=bag, tuning=process_tuning)
                result = run(run_plan, log_dir=logs, progress=lambda m: say(f"  {m}"))
            except GraphRunError as exc:
                result = exc.result
                record.error = str(exc).splitlines()[0]
            except RigError as exc:
                record.error = str(exc).splitlines()[0]
            if result is not None and bag.exists():
                summary = {k: result.summary[k] for k in RUN_KEYS if k in result.summary}
                tolerance = run_sc.effective(PLANT_NODE)[TOLERANCE_PARAMETER]
                annotate_bag(bag, {**plant_facts(run_sc), "controller": law,
                                   **{f"run_{k}": repr(v) for k, v in summary.items()},
                                   "run_late_share_tolerance": repr(float(tolerance)),
                                   "run_late_share_tolerance_source": allowed.describe() if allowed else ""})
            say(f"  {time.monotonic() - started:.1f} s: " + (record.error or "valid"))
        _read_back(record)
    return records


def section_tolerance(say: Progress, floor_seconds: float | None = None) -> Any:
    """The realtime scenario's tolerance on this machine (``realtime_tolerance.Tolerance``): its
    declared share, or its floor factor times the OS floor measured now, whichever is larger."""
    from suspension_rig import realtime_tolerance as rt

    declared = resolve(REALTIME_SCENARIO)
    factor = declared.rig.late_share_floor_factor
    floor = None
    seconds = rt.FLOOR_SECONDS if floor_seconds is None else floor_seconds
    if factor is not None and seconds > 0:
        say(f"[realtime] the machine's OS floor first: {seconds:g} s of 1 ms sleeps at SCHED_FIFO 50 "
            "(rig_runtime.wakeup_floor)")
        floor = rt.measure_os_floor(seconds)
        failed = "not measured (the floor run failed): the declared share alone"
        say("  " + (floor["line"] if floor else failed))
    allowed = rt.tolerance(tolerated_late_share(declared), factor, rt.floor_share(floor))
    say(f"[realtime] every run tolerates {allowed.describe()}")
    return allowed


def _read_back(record: RealtimeRecord) -> None:
    """What the bag records about its run (the verdict the launcher wrote, the run's counters)."""
    import ast

    if not record.bag.exists():
        record.error = record.error or f"no bag {record.bag} (run `rig report` without --compare-only)"
        return
    record.recorded = True
    try:
        with BagReader(record.bag) as reader:
            record.has_states = PLANT_STATE in reader.topics
    except (BagFormatError, OSError) as exc:
        record.error = record.error or f"bag {record.bag} unreadable: {exc}"
    custom = read_custom_data(record.bag)
    record.verdict = custom.get(VERDICT_KEY, "unknown")
    try:
        reasons = json.loads(custom.get(VERDICT_REASONS_KEY, "[]"))
    except ValueError:
        reasons = []
    record.reasons = tuple(str(r) for r in reasons) if isinstance(reasons, list) else ()
    try:
        record.tolerance = float(custom.get("run_late_share_tolerance", "nan"))
    except ValueError:
        record.tolerance = float("nan")
    record.tolerance_source = custom.get("run_late_share_tolerance_source", "")
    for key in RUN_KEYS:
        text = custom.get(f"run_{key}")
        if text is not None:
            try:
                record.summary[key] = ast.literal_eval(text)
            except (ValueError, SyntaxError):
                pass  # a hand-edited bag: the table shows what is left


def add_fidelity(records: Sequence[RealtimeRecord], scenarios: Sequence[Scenario], out_dir: Path,
                 progress: Progress | None = None) -> dict[str, Any]:
    """Figures and metrics of the recorded runs (compare_bags, per case: ``realtime_<case>.png``)
    and the 20 kHz offline reference of each law; returns the comparisons by case."""
    from suspension_controllers.registry import adaptive_laws
    from suspension_rig.comparison import compare_bags, metrics_rows
    from suspension_sim.cases import PAPER_CASES, panel_series
    from suspension_sim.studies import reference_run

    say = progress or (lambda _m: None)
    comparisons: dict[str, Any] = {}
    for sc in scenarios:
        # a run whose plant never started has a bag without states: in the table, not the figure
        mine = [r for r in records if r.case == sc.name and r.recorded and r.has_states]
        if not mine:
            continue
        case = PAPER_CASES[sc.rig.paper_case - 1] if sc.rig.paper_case else None
        # the 20 kHz offline run of each law: the figure overlays what the table judges against
        references = {r.controller: reference_run(case, r.controller, duration=sc.duration)
                      for r in mine} if case is not None else {}
        say(f"comparing the realtime runs of {sc.name} -> {out_dir / ('realtime_' + sc.name)}.png")
        comparison = compare_bags([r.bag for r in mine], out_dir, name=f"realtime_{sc.name}",
                                  title=f"{sc.rig.description or sc.name} (1 kHz realtime, profile, d = 1)",
                                  references=[panel_series(ref, law in adaptive_laws())
                                              for law, ref in references.items()])
        comparisons[sc.name] = comparison
        rows = {row["bag"]: row for row in metrics_rows(comparison.runs)}
        for r in mine:
            row = rows.get(r.bag.name, {})
            r.metrics = {k: float(row[k]) for k in ("rms_body_acceleration", "peak_body_acceleration",
                                                   "peak_suspension_travel") if k in row}
            if r.controller in references:
                ref = references[r.controller].metrics
                r.reference = {"rms_body_acceleration": float(ref.rms_body_acceleration),
                               "peak_body_acceleration": float(ref.peak_body_acceleration)}
    return comparisons


def realtime_markdown(records: Sequence[RealtimeRecord], comparisons: dict[str, Any]) -> str:
    """realtime.md: one row per run (late share beside its tolerance, trip, verdict, fidelity,
    valid), then the figures."""
    from suspension_rig.comparison import short_reasons

    valid = sum(r.valid for r in records)
    tolerances = sorted({r.tolerance for r in records if r.tolerance == r.tolerance})
    tolerated = ", ".join(f"{100 * t:.3g} %" for t in tolerances) or "unknown"
    sources = sorted({r.tolerance_source for r in records if r.tolerance_source})
    lines = [
        "# The paper's cases through the 1 kHz realtime rig",
        "",
        "Generated by `rig report` (realtime section): every law of every paper case ran as separate "
        "road, plant, controller and recorder processes with the plant paced by the wall clock at 1 kHz, "
        "the paper's gains, pipelined timing with one period of declared delay and `profile` delay "
        "compensation (docs/controllers.md), the realtime process tuning. Lateness is this machine's. "
        f"Each run tolerates the late share the realtime scenario declares (`{REALTIME_SCENARIO}`'s "
        f"`plant_node.{TOLERANCE_PARAMETER}`) or its `rig.late_share_floor_factor` times the machine's "
        "OS floor measured before the runs (the share of 1 ms wake-ups of a process that only sleeps, "
        "at the plant's priority, later than the 0.5 ms a command has at d = 1), whichever is larger: "
        f"{tolerated}. More late commands than that make the "
        "plant's verdict invalid, as does the deadline trip (more than half of the commands late in "
        "0.1 s: cut off to 0 V, docs/nodes.md). *rms/peak change*: against the same law and case at "
        "20 kHz offline; *fidelity*: RMS within 5 %, peak within 10 %, travel under 8 cm, for the run "
        "as it happened. A run is *valid* when its verdict is valid and it is within the fidelity bounds.",
        "",
        f"{len(records)} runs, {valid} valid (late share within {tolerated} and within the fidelity bounds).",
        "",
        *[f"Tolerance: {source}." for source in sources],
        *([""] if sources else []),
        "| case | controller | late share / tolerated | tripped at step | command latency p50 / p99 [ms] "
        "| verdict | rms [m/s^2] | rms change | peak [m/s^2] | peak change | travel [m] | fidelity | valid |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in records:
        s, m, ref = r.summary, r.metrics, r.reference
        rms, peak, travel = (m.get(k, float("nan")) for k in (
            "rms_body_acceleration", "peak_body_acceleration", "peak_suspension_travel"))
        rms_change = rms / ref["rms_body_acceleration"] - 1.0 if ref else float("nan")
        peak_change = peak / ref["peak_body_acceleration"] - 1.0 if ref else float("nan")
        latency = (f"{1e3 * s['command_latency_p50']:.2f} / {1e3 * s['command_latency_p99']:.2f}"
                   if "command_latency_p50" in s and "command_latency_p99" in s else "-")
        # every reason, whole: a reason cut short could hide the one that matters
        verdict = r.verdict if r.verdict != "invalid" else "invalid: " + short_reasons(r.reasons, None)
        if not r.recorded:
            verdict = "not run: " + r.error
        elif not r.has_states:
            why = r.error or short_reasons(r.reasons, None) or "the plant sent none"
            verdict = "no states recorded: " + why
        share = f"{100 * r.late_share:.3f} %" if s else "-"
        tolerance = f"{100 * r.tolerance:.3g} %" if r.tolerance == r.tolerance else "?"
        cells = [r.case, r.controller, f"{share} / {tolerance}",
                 s.get("tripped_at") if s.get("tripped_at") is not None else "-", latency, verdict,
                 f"{rms:.3g}", f"{100 * rms_change:+.1f} %", f"{peak:.3g}", f"{100 * peak_change:+.1f} %",
                 f"{travel:.4f}", "yes" if r.fidelity else "no", "yes" if r.valid else "no"]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    for case, comparison in comparisons.items():
        lines += ["", f"![realtime {case}]({comparison.figure.name})"]
    return "\n".join(lines) + "\n"
