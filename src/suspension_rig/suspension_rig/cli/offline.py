"""Offline verbs of `rig`: simulate one scenario, the paper's five cases, the rate study and
the alpha sweep. No ROS: these run the core directly."""

from __future__ import annotations

import argparse
import inspect
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from suspension_rig.cli.value_types import count, positive
from suspension_rig.errors import RigError
from suspension_sim.tables import markdown_table, write_csv

METRIC_COLUMNS = (
    "peak_body_acceleration",
    "rms_body_acceleration",
    "peak_suspension_travel",
    "peak_spool",
    "peak_command",
    "peak_load_pressure",
    "settling_time",
    "spool_saturation_time",
    "final_theta_hat_error",
)
METRIC_HEADERS = {
    "peak_body_acceleration": "peak abs x2' [m/s²]",
    "rms_body_acceleration": "RMS x2' [m/s²]",
    "peak_suspension_travel": "peak abs(x1-x3) [m]",
    "peak_spool": "peak abs x6 [m]",
    "peak_command": "peak abs u [V]",
    "peak_load_pressure": "peak abs P_L [Pa]",
    "settling_time": "settling [s]",
    "spool_saturation_time": "on stop [s]",
    "final_theta_hat_error": "θ̂ error [1]",
}


def progress(message: str) -> None:
    print(f"  {message}", file=sys.stderr, flush=True)


def _key_values(items: list[str], what: str) -> dict[str, Any]:
    """--gain / --road-param: the rig's one key=value parser (1e9 is a number, true a bool)."""
    from suspension_rig.assignments import AssignmentError, parse_assignments

    try:
        return parse_assignments(items, what)
    except AssignmentError as exc:
        raise RigError(str(exc)) from None


def figure_format_problem(path: str) -> str | None:
    """Why matplotlib could not write a figure to ``path`` (its extension names the format), or
    None. Checked before simulating, so a typo does not cost the run."""
    from suspension_rig.destinations import output_file_problem

    if Path(path).is_dir():
        return f"--plot {path} is a directory: give a file name, e.g. {Path(path) / 'run.png'}"
    suffix = Path(path).suffix.lower().lstrip(".")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    formats = sorted(FigureCanvasAgg.get_supported_filetypes())
    if not suffix:
        return f"--plot {path} has no extension: name the format, e.g. .png ({', '.join(formats)})"
    if suffix not in formats:
        return f"--plot {path}: matplotlib cannot write .{suffix} files; use one of {', '.join(formats)}"
    return output_file_problem(path, "--plot")


def _check_out_dir(out: str) -> Path:
    from suspension_rig.destinations import output_dir_problem

    problem = output_dir_problem(out, "--out")
    if problem:
        raise RigError(problem)
    return Path(out)


def cmd_simulate(args: argparse.Namespace) -> int:
    from quarter_car_plant.parameters import PlantParameters
    from road_profile.registry import make_profile
    from suspension_controllers.registry import make_controller
    from suspension_sim.simulator import simulate

    if args.plot:
        problem = figure_format_problem(args.plot)
        if problem:
            raise RigError(problem)
    try:
        nominal = PlantParameters()
        # the true plant: the nominal one with --model changes (the controller keeps the nominal)
        true_plant = nominal.replace(**_key_values(args.model, "--model"))
        controller = make_controller(
            args.controller, nominal, args.gain_set, **_key_values(args.gain, "--gain")
        )
        road = make_profile(args.road, **_key_values(args.road_param, "--road-param"))
        rate = args.rate_hz
        if rate is not None and not rate > 0:
            raise ValueError(f"--rate-hz must be > 0, got {rate}")
        steps = args.duration * rate
        if args.delay >= steps:
            # every command would arrive after the end: a passive run reported as the law's
            raise ValueError(
                f"--delay {args.delay} samples is not shorter than the run ({steps:.0f} samples)"
            )
        theta0 = None if args.theta_hat_scale is None else args.theta_hat_scale * nominal.theta
        t0 = time.perf_counter()
        result = simulate(
            controller,
            road,
            true_plant,
            plant_alpha_scale=args.alpha_scale,
            theta_hat0=theta0,
            duration=args.duration,
            rate_hz=rate,
            substeps=args.substeps,
            delay_steps=args.delay,
            compensation=args.compensation,
            road_estimate=args.road_estimate,
            law_kernel=args.law_kernel,
            on_divergence="stop",
        )
        wall = time.perf_counter() - t0
    except (ValueError, TypeError) as exc:  # TypeError: a --model value that is not a number
        raise RigError(str(exc)) from None
    row = {"controller": args.controller, **result.metrics.as_dict()}
    print(
        f"{args.controller} on {args.road}: {result.settings.n_steps} steps at {rate:g} Hz, "
        f"{args.substeps} substeps, delay {args.delay}, plant alpha x{args.alpha_scale:g} ({wall:.2f} s wall)"
    )
    if result.diverged:
        print(f"DIVERGED at t = {result.diverged_at:.4f} s")
    print(markdown_table([row], ("controller", *METRIC_COLUMNS), METRIC_HEADERS), end="")
    if args.plot:
        from suspension_sim.cases import panel_series
        from suspension_sim.figures import plot_paper_panels

        path = plot_paper_panels(
            [panel_series(result, bool(result.extra) or theta0 is not None)],
            f"{args.controller}, {args.road}",
            Path(args.plot),
        )
        print(f"wrote {path}")
    return 1 if result.diverged else 0


def _case_rows(results: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for case_key, runs in results.items():
        for name, result in runs.items():
            rows.append(
                {
                    "case": case_key,
                    "controller": name,
                    "diverged": bool(result.diverged),
                    **result.metrics.as_dict(),
                }
            )
    return rows


def cmd_paper(args: argparse.Namespace) -> int:
    from suspension_sim import paper_claims
    from suspension_sim.cases import PAPER_CASES, case_by_key, panel_series, run_case
    from suspension_sim.figures import plot_paper_panels
    from suspension_sim.simulator import SimulationSettings, check_run_memory

    out = _check_out_dir(args.out)
    if args.substeps is None:
        args.substeps = default_substeps(args.rate_hz)
    try:
        cases = [case_by_key(k) for k in args.case] if args.case else list(PAPER_CASES)
        duration = inspect.signature(run_case).parameters["duration"].default  # the paper's 3 s
        check_run_memory(duration, args.rate_hz, what="each paper case")
        # the settings validate rate and substeps as the first run starts: here, before any output
        SimulationSettings(duration=duration, rate_hz=args.rate_hz, substeps=args.substeps,
                           delay_steps=args.delay_steps, compensation=args.compensation,
                           road_estimate=args.road_estimate, law_kernel=args.law_kernel)
        if args.delay_steps >= duration * args.rate_hz:
            raise ValueError(f"--delay-steps {args.delay_steps} samples is not shorter than the run "
                             f"({duration * args.rate_hz:.0f} samples)")
    except ValueError as exc:
        raise RigError(str(exc)) from None
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, Any]] = {}
    t0 = time.perf_counter()
    for i, case in enumerate(cases):
        print(f"[{i + 1}/{len(cases)}] {case.title}", file=sys.stderr, flush=True)
        runs = run_case(
            case, rate_hz=args.rate_hz, substeps=args.substeps, gain_set=args.gain_set, progress=progress,
            delay_steps=args.delay_steps, compensation=args.compensation, road_estimate=args.road_estimate,
            law_kernel=args.law_kernel,
        )
        results[case.key] = runs
        adaptive = case.theta_hat0_scale is not None
        fig = plot_paper_panels(
            [panel_series(r, adaptive) for r in runs.values()],
            f"{case.title} (offline, {args.rate_hz:g} Hz, gains '{args.gain_set}')",
            out / f"{case.key}.png",
            emphasise=case.emphasise,
        )
        print(f"  wrote {fig}", file=sys.stderr)
    rows = _case_rows(results)
    columns = ("case", "controller", "diverged", *METRIC_COLUMNS)
    write_csv(rows, columns, out / "paper_metrics.csv")
    delay_options = delay_text = ""
    if args.delay_steps or args.compensation != "none":
        delay_options = f" --delay-steps {args.delay_steps} --compensation {args.compensation}"
        delay_text = f", {args.delay_steps} sample(s) of command delay, compensation '{args.compensation}'"
        if args.compensation != "none":
            delay_options += f" --road-estimate {args.road_estimate}"
            delay_text += f" (road estimate '{args.road_estimate}')"
    if args.law_kernel != "python":
        delay_options += f" --law-kernel {args.law_kernel}"  # the same numbers; the rerun says how
    lines = [
        "# The paper's five cases, offline",
        "",
        f"Generated by `./rig paper --out {args.out} --rate-hz {args.rate_hz:g} --substeps {args.substeps}"
        f" --gain-set {args.gain_set}{delay_options}` ({time.perf_counter() - t0:.0f} s wall). "
        f"Controller and plant at {args.rate_hz:g} Hz (RK4 step {1e6 / args.rate_hz / args.substeps:g} us)"
        f"{delay_text}, paper's bump road.",
        "",
        markdown_table(rows, columns, METRIC_HEADERS),
    ]
    if len(cases) == len(PAPER_CASES):
        claims = paper_claims.evaluate(results)
        lines += ["## The paper's claims, checked", "", "| claim | holds | measured |", "| --- | --- | --- |"]
        lines += [
            f"| {c.statement} | {'yes' if c.holds else '**no (finding)**'} | {c.measured} |" for c in claims
        ]
        lines.append("")
    lines += [f"![{c.title}]({c.key}.png)" for c in cases]
    (out / "paper_cases.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {out / 'paper_cases.md'} and {out / 'paper_metrics.csv'}")
    return 0


def default_substeps(rate_hz: float) -> int:
    """--substeps by default: a plant RK4 step of at most 50 us (1 at 20 kHz, 20 at 1 kHz)."""
    return max(1, math.ceil(20000.0 / rate_hz - 1e-9))


def cmd_compensation_study(args: argparse.Namespace) -> int:
    from suspension_sim import studies

    out = _check_out_dir(args.out)
    try:
        from suspension_sim.simulator import SimulationSettings

        SimulationSettings(duration=args.duration, rate_hz=args.rate_hz, substeps=args.substeps,
                           delay_steps=args.delay_steps)
        t0 = time.perf_counter()
        rows = studies.compensation_study(
            case_keys=args.case or None,
            variants=args.compensation or studies.COMPENSATION_VARIANTS,
            rate_hz=args.rate_hz,
            delay_steps=args.delay_steps,
            substeps=args.substeps,
            gain_set=args.gain_set,
            duration=args.duration,
            progress=progress,
        )
    except ValueError as exc:
        raise RigError(str(exc)) from None
    wall = time.perf_counter() - t0
    table = [dict(r.__dict__, acceptable=r.acceptable) for r in rows]
    columns = (
        "case", "controller", "compensation", "diverged", "acceptable", "rms_change", "peak_change",
        "rms_body_acceleration", "peak_body_acceleration", "peak_suspension_travel",
        "reference_rms", "reference_peak",
    )
    write_csv(table, columns, out / "compensation.csv")
    command = (
        f"./rig compensation-study --out {args.out} --rate-hz {args.rate_hz:g}"
        f" --delay-steps {args.delay_steps} --substeps {args.substeps} --gain-set {args.gain_set}"
        f" --duration {args.duration:g}"
    )
    command += "".join(f" --case {c}" for c in args.case)
    command += "".join(f" --compensation '{c}'" for c in args.compensation)
    summary = []
    for variant in sorted({r.compensation for r in rows}, key=studies.COMPENSATION_VARIANTS.index):
        mine = [r for r in rows if r.compensation == variant]
        summary.append({
            "compensation": variant,
            "acceptable": f"{sum(r.acceptable for r in mine)}/{len(mine)}",
            "worst_abs_rms_change": max(abs(r.rms_change) for r in mine),
            "worst_abs_peak_change": max(abs(r.peak_change) for r in mine),
            "max_travel_m": max(r.peak_suspension_travel for r in mine),
        })
    summary_columns = ("compensation", "acceptable", "worst_abs_rms_change", "worst_abs_peak_change",
                       "max_travel_m")
    text = [
        f"# Delay compensation at {args.rate_hz:g} Hz with {args.delay_steps} sample(s) of delay "
        f"(gains '{args.gain_set}')",
        "",
        f"Generated by `{command}` ({wall:.0f} s wall). Each law of each paper case runs the paper's "
        f"bump ({args.duration:g} s) with the controller at {args.rate_hz:g} Hz, the plant at "
        f"{args.substeps} RK4 substeps per period and {args.delay_steps} whole period(s) between a state and "
        "the step its command is applied in, for each compensation "
        "(suspension_controllers.delay_compensation, docs/controllers.md \"Delay compensation\"). "
        "*rms_change* and *peak_change* compare RMS and peak body acceleration with the same law and case "
        "at 20 kHz without delay (the offline stand-in for continuous time). *acceptable*: RMS within "
        f"{studies.RMS_TOLERANCE:.0%}, peak within {studies.PEAK_TOLERANCE:.0%}, travel within 8 cm. "
        "*predictor* and *profile* estimate the road from the wheel's one-period prediction error "
        "(the default road_estimate, suspension_controllers.road_estimate); *..., r = 0* assume a flat "
        "road over the horizon instead. *profile, known road* is a diagnostic, not a mode: the "
        "compensator is handed the bump itself, which shows how much of the gap the unknown road "
        "accounts for.",
        "",
        "## Summary",
        "",
        markdown_table(summary, summary_columns),
        "## All runs",
        "",
        markdown_table(table, columns),
    ]
    (out / "compensation.md").write_text("\n".join(text) + "\n", encoding="utf-8")
    print(markdown_table(summary, summary_columns), end="")
    print(f"wrote {out / 'compensation.md'} and {out / 'compensation.csv'}")
    return 0


def cmd_rate_study(args: argparse.Namespace) -> int:
    from suspension_sim import studies
    from suspension_sim.figures import plot_xy_table

    out = _check_out_dir(args.out)
    try:
        rows = studies.rate_study(
            controllers=args.controllers,
            rates_hz=args.rates or studies.DEFAULT_RATES_HZ,
            gain_set=args.gain_set,
            duration=args.duration,
            progress=progress,
            delays=args.delays,
            compensations=("none", *(c for c in args.compensation if c != "none")),
        )
    except ValueError as exc:
        raise RigError(str(exc)) from None
    table = [dict(r.__dict__, acceptable=r.acceptable) for r in rows]
    columns = (
        "controller",
        "rate_hz",
        "delay_steps",
        "compensation",
        "diverged",
        "acceptable",
        "rms_change",
        "peak_change",
        "deviation",
        "rms_body_acceleration",
        "peak_body_acceleration",
        "peak_suspension_travel",
        "spool_saturation_time",
    )
    write_csv(table, columns, out / "rate_study.csv")
    needed = studies.required_rates(rows)
    need_rows = [{"controller": c, "delay_steps": d, "compensation": comp, "required_rate_hz": v}
                 for (c, d, comp), v in needed.items()]
    figures = []
    for delay, compensation in sorted({(r.delay_steps, r.compensation) for r in rows}):
        series = {}
        for name in args.controllers:
            ladder = sorted(
                (r for r in rows if r.controller == name and r.delay_steps == delay
                 and r.compensation == compensation), key=lambda r: r.rate_hz
            )
            series[name] = np.array([min(r.deviation, 10.0) for r in ladder])
        rates = np.array(sorted({r.rate_hz for r in rows}))
        suffix = "" if compensation == "none" else f"_{compensation}"
        name = f"rate_study_delay{delay}{suffix}.png"
        how = "" if compensation == "none" else f", {compensation} compensation"
        plot_xy_table(
            rates,
            series,
            "control rate [Hz]",
            "relative RMS deviation of x2' from 20 kHz (capped at 10)",
            f"Rate study, gains '{args.gain_set}', {delay} extra sample(s) of delay{how}",
            out / name,
            logy=True,
        )
        figures.append(f"![rate study, {delay} sample(s) of delay{how}]({name})")
    options = "".join(f" --compensation {c}" for c in args.compensation)
    if list(args.delays) != [0, 1]:
        options += " --delays " + " ".join(str(d) for d in args.delays)
    text = [
        f"# Sample-rate and delay study (gains '{args.gain_set}')",
        "",
        f"Generated by `./rig rate-study --out {args.out} --gain-set {args.gain_set}{options}`. "
        "Each law runs the paper's bump with the plant integrated at a 50 us RK4 step and the "
        "controller sampled at the rate shown (zero-order hold), with 0 or 1 extra sample of command "
        "delay and, with a delay, each compensation asked for (`predictor`, `profile`: the law run at "
        "the time its command acts, the road estimated from the wheel; docs/controllers.md). "
        "*deviation* is the RMS of (x2' - x2'_ref) over the RMS of x2'_ref on a common 500 Hz "
        "grid, the reference being the same law at 20 kHz without delay; *rms_change* and "
        "*peak_change* compare RMS and peak body acceleration with the reference's. A rate is "
        f"*acceptable* when the run does not diverge, RMS within {studies.RMS_TOLERANCE:.0%}, "
        f"peak within {studies.PEAK_TOLERANCE:.0%} and the suspension travel within 8 cm "
        "(metrics rather than "
        "the pointwise deviation, because backstepping slides on the valve's sign switch and the timing of "
        "its sharp spikes shifts with the rate); *required rate* is the lowest studied rate "
        "from which every faster one is acceptable (- if none).",
        "",
        "## Required rate",
        "",
        markdown_table(need_rows, ("controller", "delay_steps", "compensation", "required_rate_hz")),
        "## All runs",
        "",
        markdown_table(table, columns),
        *figures,
    ]
    (out / "rate_study.md").write_text("\n".join(text) + "\n", encoding="utf-8")
    need_columns = ("controller", "delay_steps", "compensation", "required_rate_hz")
    print(markdown_table(need_rows, need_columns), end="")
    print(f"wrote {out / 'rate_study.md'}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from suspension_sim import studies
    from suspension_sim.figures import plot_xy_table

    out = _check_out_dir(args.out)
    if args.min_scale > args.max_scale:
        raise RigError(f"--min-scale {args.min_scale:g} is above --max-scale {args.max_scale:g}")
    try:
        from suspension_sim.simulator import check_run_memory

        # the batch holds points + 1 plants (the nominal one is added); before linspace allocates
        check_run_memory(args.duration, args.rate_hz, args.points + 1, what="the sweep's batch")
    except ValueError as exc:
        raise RigError(str(exc)) from None
    scales = np.round(np.linspace(args.min_scale, args.max_scale, args.points), 6)
    try:
        sweeps = studies.alpha_sweep(
            controllers=args.controllers,
            scales=tuple(scales),
            rate_hz=args.rate_hz,
            gain_set=args.gain_set,
            duration=args.duration,
            progress=progress,
        )
    except ValueError as exc:
        raise RigError(str(exc)) from None
    rows = []
    for s in sweeps:
        change = s.relative_rms_change()
        for j, scale in enumerate(s.alpha_scales):
            rows.append(
                {
                    "controller": s.controller,
                    "alpha_scale": float(scale),
                    "rms_body_acceleration": float(s.rms_body_acceleration[j]),
                    "rms_change_vs_nominal": float(change[j]),
                    "peak_body_acceleration": float(s.peak_body_acceleration[j]),
                    "peak_suspension_travel": float(s.peak_suspension_travel[j]),
                    "diverged": bool(s.diverged[j]),
                }
            )
    columns = (
        "controller",
        "alpha_scale",
        "rms_body_acceleration",
        "rms_change_vs_nominal",
        "peak_body_acceleration",
        "peak_suspension_travel",
        "diverged",
    )
    write_csv(rows, columns, out / "alpha_sweep.csv")
    x = sweeps[0].alpha_scales
    plot_xy_table(
        x,
        {s.controller: s.rms_body_acceleration for s in sweeps},
        "plant alpha / nominal alpha",
        "RMS body acceleration [m/s²]",
        f"Robustness to alpha ({args.rate_hz:g} Hz, gains '{args.gain_set}')",
        out / "alpha_sweep_rms.png",
    )
    plot_xy_table(
        x,
        {s.controller: s.peak_suspension_travel * 100 for s in sweeps},
        "plant alpha / nominal alpha",
        "peak suspension travel [cm]",
        "Peak suspension travel vs alpha",
        out / "alpha_sweep_travel.png",
    )
    text = [
        f"# Robustness sweep over plant alpha (gains '{args.gain_set}')",
        "",
        f"Generated by `./rig sweep --out {args.out} --rate-hz {args.rate_hz:g}`: every controller keeps the "
        f"nominal alpha while the true plant's alpha runs from {args.min_scale:g} to "
        f"{args.max_scale:g} times "
        "nominal, all plants of one controller in one vectorised batch run, paper's bump road.",
        "",
        markdown_table(rows, columns),
        "![RMS body acceleration vs alpha](alpha_sweep_rms.png)",
        "![peak suspension travel vs alpha](alpha_sweep_travel.png)",
    ]
    (out / "alpha_sweep.md").write_text("\n".join(text) + "\n", encoding="utf-8")
    print(f"wrote {out / 'alpha_sweep.md'}")
    return 0


# The plant node's own ceiling (plant_node_parameters: substeps <= 10000): more RK4 steps per
# sample cost time without changing the result (the RK4 step is already under a microsecond).
MAX_SUBSTEPS = 10000




def register(sub: Any) -> None:
    from suspension_controllers.delay_compensation import COMPENSATIONS
    from suspension_controllers.law_kernel import DEFAULT_LAW_KERNEL, LAW_KERNELS
    from suspension_controllers.registry import CONTROLLERS, gain_sets
    from suspension_controllers.road_estimate import DEFAULT_ROAD_ESTIMATE, ROAD_ESTIMATES
    from suspension_sim.studies import COMPENSATION_VARIANTS, STUDY_CONTROLLERS

    names = list(CONTROLLERS)
    p = sub.add_parser("simulate", help="run one scenario offline (no ROS) and print its metrics")
    p.add_argument("--controller", default="ii", choices=names)
    p.add_argument("--gain-set", default="paper", choices=list(gain_sets()))
    p.add_argument(
        "--gain", action="append", default=[], metavar="NAME=VALUE", help="override one gain, e.g. p1=800"
    )
    p.add_argument("--road", default="bump", help="road profile (bump, step, sine, iso8608, flat)")
    p.add_argument("--road-param", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--rate-hz", type=positive, default=1000.0, help="control rate [Hz] (default 1000)")
    p.add_argument("--substeps", type=count(1, MAX_SUBSTEPS), default=10,
                   help=f"plant RK4 steps per control period (1-{MAX_SUBSTEPS})")
    p.add_argument("--delay", type=count(0), default=0, help="extra samples of command delay")
    p.add_argument("--duration", type=positive, default=3.0, help="[s]")
    p.add_argument("--alpha-scale", type=positive, default=1.0, help="true plant alpha / nominal")
    p.add_argument("--model", action="append", default=[], metavar="FIELD=VALUE",
                   help="a field of the true plant (PlantParameters, SI), e.g. m_b=320.0; repeatable; the "
                   "controller keeps the nominal")
    p.add_argument("--compensation", default="none", choices=list(COMPENSATIONS),
                   help="delay compensation of the law (with --delay; docs/controllers.md; default none)")
    p.add_argument("--road-estimate", default=DEFAULT_ROAD_ESTIMATE, choices=list(ROAD_ESTIMATES),
                   help="what the compensation assumes of the road: wheel (default) or none (flat)")
    p.add_argument("--law-kernel", default=DEFAULT_LAW_KERNEL, choices=list(LAW_KERNELS),
                   help="how the law runs: python (default), compiled (numba, the same commands bit for "
                        "bit), auto (compiled where numba is installed); controller_node's law_kernel")
    p.add_argument(
        "--theta-hat-scale", type=positive, default=None, help="adaptive laws: theta_hat(0) / theta*"
    )
    p.add_argument("--plot", default=None,
                   help="write the paper's panels to this file (.png, .pdf, .svg: matplotlib's formats)")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("paper", help="the paper's five cases offline: figures, metrics table, claims")
    p.add_argument("--out", default="docs/results/offline")
    p.add_argument(
        "--rate-hz", type=positive, default=20000.0, help="controller rate (default 20 kHz: 'continuous')"
    )
    p.add_argument("--substeps", type=count(1, MAX_SUBSTEPS), default=None,
                   help="plant RK4 steps per control period (default: a step of at most 50 us, "
                        "1 at 20 kHz, 20 at 1 kHz); with --compensation profile also the "
                        "sub-commands per period")
    p.add_argument("--gain-set", default="paper", choices=list(gain_sets()))
    p.add_argument("--case", action="append", default=[], help="only this case (key or 1-5); repeatable")
    p.add_argument("--delay-steps", type=count(0), default=0,
                   help="whole periods between a state and the step its command is applied in (default 0)")
    p.add_argument("--compensation", default="none", choices=list(COMPENSATIONS),
                   help="delay compensation of the laws (docs/controllers.md; default none)")
    p.add_argument("--road-estimate", default=DEFAULT_ROAD_ESTIMATE, choices=list(ROAD_ESTIMATES),
                   help="what the compensation assumes of the road: wheel = estimated from the wheel's "
                   "prediction error (default), none = r = 0")
    p.add_argument("--law-kernel", default=DEFAULT_LAW_KERNEL, choices=list(LAW_KERNELS),
                   help="how the laws run: python (default), compiled (numba, the same commands bit for "
                        "bit), auto (compiled where numba is installed); controller_node's law_kernel")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser(
        "compensation-study",
        help="the paper's cases at a slow link with delay: each delay compensation against 20 kHz",
    )
    p.add_argument("--out", default="docs/results/compensation")
    p.add_argument("--rate-hz", type=positive, default=1000.0, help="controller rate (default 1000)")
    p.add_argument("--delay-steps", type=count(0), default=1, help="periods of command delay (default 1)")
    p.add_argument("--substeps", type=count(1, MAX_SUBSTEPS), default=10,
                   help="plant RK4 substeps = sub-commands of a profile (default 10)")
    p.add_argument("--gain-set", default="paper", choices=list(gain_sets()))
    p.add_argument("--case", action="append", default=[], help="only this case (key or 1-5); repeatable")
    p.add_argument("--compensation", action="append", default=[], choices=list(COMPENSATION_VARIANTS),
                   help="only this compensation; repeatable (default all, and the known-road diagnostic)")
    p.add_argument("--duration", type=positive, default=3.0, help="[s] (default 3)")
    p.set_defaults(func=cmd_compensation_study)

    p = sub.add_parser(
        "rate-study", help="which control rate each law needs, with and without one sample of delay"
    )
    p.add_argument("--out", default="docs/results/rate_study")
    p.add_argument("--gain-set", default="paper", choices=list(gain_sets()))
    p.add_argument("--controllers", nargs="+", default=list(STUDY_CONTROLLERS), choices=names)
    p.add_argument(
        "--rates",
        nargs="+",
        type=positive,
        default=None,
        help="rates [Hz] dividing 20000 (default 500 1000 2000 4000 5000 10000)",
    )
    p.add_argument("--delays", nargs="+", type=count(0), default=[0, 1], metavar="D",
                   help="extra samples of command delay (default 0 1)")
    p.add_argument("--compensation", action="append", default=[], choices=list(COMPENSATIONS),
                   help="also with this delay compensation (repeatable; runs with a delay only; "
                   "default none)")
    p.add_argument("--duration", type=positive, default=3.0)
    p.set_defaults(func=cmd_rate_study)

    p = sub.add_parser(
        "sweep", help="robustness sweep over the plant's alpha for all controllers (batch mode)"
    )
    p.add_argument("--out", default="docs/results/alpha_sweep")
    p.add_argument("--gain-set", default="paper", choices=list(gain_sets()))
    p.add_argument("--controllers", nargs="+", default=["passive", *STUDY_CONTROLLERS], choices=names)
    p.add_argument("--min-scale", type=positive, default=0.8)
    p.add_argument("--max-scale", type=positive, default=1.2)
    p.add_argument("--points", type=count(1), default=9)
    p.add_argument("--rate-hz", type=positive, default=20000.0)
    p.add_argument("--duration", type=positive, default=3.0)
    p.set_defaults(func=cmd_sweep)
