"""Offline verbs of `rig`: simulate one scenario, the paper's five cases, the rate study and
the alpha sweep. No ROS: these run the core directly; the study reports (figures, CSV, Markdown)
are written by ``suspension_sim.study_reports``."""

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
from suspension_sim.study_reports import METRIC_COLUMNS, METRIC_HEADERS
from suspension_sim.tables import markdown_table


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
    from suspension_sim.rate_requirements import under_rated_warning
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
    # after the run: bad input is one line and nothing else (the run checks it)
    warning = under_rated_warning(args.controller, args.gain_set, rate, args.delay, args.compensation)
    if warning:
        print(f"rig simulate: {warning}", file=sys.stderr, flush=True)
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


def cmd_paper(args: argparse.Namespace) -> int:
    from suspension_sim import study_reports
    from suspension_sim.cases import PAPER_CASES, case_by_key, run_case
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
        fig = study_reports.write_case_figure(case, runs, out, rate_hz=args.rate_hz, gain_set=args.gain_set)
        print(f"  wrote {fig}", file=sys.stderr)
    report = study_reports.write_paper_report(
        out, cases, results, out_arg=args.out, rate_hz=args.rate_hz, substeps=args.substeps,
        gain_set=args.gain_set, delay_steps=args.delay_steps, compensation=args.compensation,
        road_estimate=args.road_estimate, law_kernel=args.law_kernel, wall=time.perf_counter() - t0,
    )
    print(f"wrote {report.markdown} and {report.csv}")
    return 0


def default_substeps(rate_hz: float) -> int:
    """--substeps by default: a plant RK4 step of at most 50 us (1 at 20 kHz, 20 at 1 kHz)."""
    return max(1, math.ceil(20000.0 / rate_hz - 1e-9))


def cmd_compensation_study(args: argparse.Namespace) -> int:
    from suspension_sim import studies, study_reports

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
    report = study_reports.write_compensation_report(
        out, rows, out_arg=args.out, rate_hz=args.rate_hz, delay_steps=args.delay_steps,
        substeps=args.substeps, gain_set=args.gain_set, duration=args.duration, case_args=args.case,
        compensation_args=args.compensation, wall=wall,
    )
    print(report.summary, end="")
    print(f"wrote {report.markdown} and {report.csv}")
    return 0


def cmd_rate_study(args: argparse.Namespace) -> int:
    from suspension_sim import studies, study_reports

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
    report = study_reports.write_rate_study_report(
        out, rows, out_arg=args.out, controllers=args.controllers, gain_set=args.gain_set,
        delays=args.delays, compensation_args=args.compensation, rates_arg=args.rates,
        duration=args.duration,
    )
    print(report.summary, end="")
    print(f"wrote {report.markdown}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from suspension_sim import studies, study_reports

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
    report = study_reports.write_sweep_report(
        out, sweeps, out_arg=args.out, rate_hz=args.rate_hz, gain_set=args.gain_set,
        min_scale=args.min_scale, max_scale=args.max_scale,
    )
    print(f"wrote {report.markdown}")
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
