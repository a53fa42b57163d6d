"""`rig laws` (every law the registry found, plugins included, and the plugins it left out) and
`rig score LAW...` (the versioned benchmark of suspension_sim.score)."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from suspension_rig.errors import RigError


def cmd_laws(args: argparse.Namespace) -> int:
    from suspension_controllers.registry import CONTROLLERS
    from suspension_sim.tables import markdown_table

    sources = CONTROLLERS.sources()
    rows = [
        {
            "law": name,
            "origin": sources[name].origin,
            "package": sources[name].distribution,
            "class": sources[name].target,
            "adaptive": cls.adaptive,
            "compiled step": "yes" if sources[name].compiled_step else "no (Python code)",
            "gains": ", ".join(f"{f.name} [{f.unit}]" for f in cls.gains_type.fields()) or "-",
        }
        for name, cls in CONTROLLERS.items()
    ]
    print(markdown_table(rows, tuple(rows[0])), end="")
    problems = CONTROLLERS.problems()
    for problem in problems:  # the registry logged them too; here they are the verb's result
        print(problem.line())
    return 1 if problems else 0


def cmd_score(args: argparse.Namespace) -> int:
    from suspension_controllers.registry import BUILTIN_LAWS, CONTROLLERS
    from suspension_sim.campaign_file import CampaignError
    from suspension_sim.cases import PAPER_CASES, case_by_key
    from suspension_sim.score import PARTS, ROBUSTNESS_DRAWS, run_score
    from suspension_sim.score_report import write_score

    laws = list(args.laws) if args.laws else list(CONTROLLERS)
    if not args.no_builtins:
        laws = list(dict.fromkeys([*BUILTIN_LAWS, *laws]))
    try:
        cases = [case_by_key(k) for k in args.case] if args.case else list(PAPER_CASES)
        if args.draws < 1:
            raise ValueError(f"--draws: draws must be a whole number >= 1, got {args.draws}")
        for law in laws:
            if law not in CONTROLLERS:
                from suspension_controllers.registry import controller_class

                controller_class(law)  # the ValueError that names it and the valid laws
    except ValueError as exc:
        raise RigError(str(exc)) from None
    out = Path(args.out)
    t0 = time.perf_counter()

    def progress(message: str) -> None:
        print(f"  [{time.perf_counter() - t0:6.1f} s] {message}", file=sys.stderr, flush=True)

    progress(f"rig score: {len(laws)} laws ({', '.join(laws)}), {len(cases)} paper cases x 2 timings, "
             f"{args.draws} robustness draws")
    try:
        report = run_score(laws, out, cases=cases, draws=args.draws, parts=args.part or PARTS,
                           scheduler=args.scheduler, workers=args.workers, progress=progress)
    except (ValueError, CampaignError) as exc:
        raise RigError(str(exc)) from None
    options = [*args.laws, *(["--no-builtins"] if args.no_builtins else []),
               *(f"--case={c}" for c in args.case), *(f"--part={p}" for p in args.part),
               *([f"--draws={args.draws}"] if args.draws != ROBUSTNESS_DRAWS else [])]
    command = " ".join(["rig score", *(shlex.quote(o) for o in options)])
    paths = write_score(report, out, command)
    for r in report.ranking:
        print(f"{r.rank}. {r.law}: RMS accel / best {r.relative_rms_acceleration:.3g}, "
              f"{r.travel_violations} runs > 8 cm, {r.divergences} diverged")
    print(f"wrote {paths['markdown']}, {paths['ranking_csv']}, {paths['cases_csv']}, {paths['figure']} "
          f"({report.wall_s:.0f} s)")
    return 0


def register(sub: Any) -> None:
    from suspension_sim.score import BENCHMARK_VERSION, PARTS, ROBUSTNESS_DRAWS, ROBUSTNESS_SEED

    p = sub.add_parser("laws", help="the control laws: built-ins and plugins, compiled step or not, "
                                    "and the plugins that failed to load (exit 1 if any)")
    p.set_defaults(func=cmd_laws)

    p = sub.add_parser(
        "score",
        help=f"rank laws on the fixed benchmark v{BENCHMARK_VERSION}: the paper cases at 20 kHz and at 1 kHz "
             "with delay, and a seeded robustness set",
        description=f"Benchmark v{BENCHMARK_VERSION} (suspension_sim/score.py): the five paper cases at "
                    "20 kHz and at 1 kHz with one period of delay, and ISO 8608 roads with plant spread "
                    f"(seed {ROBUSTNESS_SEED}) on the campaign runner. Writes score.md, ranking.csv, "
                    "cases.csv, score.png, score.json.",
    )
    p.add_argument("laws", nargs="*", metavar="LAW",
                   help="laws to rank (registry names, plugins included; default: every law found)")
    p.add_argument("--no-builtins", action="store_true",
                   help="rank only the LAWs given (default: they are ranked against the built-ins)")
    p.add_argument("--out", default="score", metavar="DIR", help="output directory (default ./score)")
    p.add_argument("--case", action="append", default=[], metavar="KEY",
                   help="only this paper case (key or 1-5; repeatable): a partial, non-standard score")
    p.add_argument("--part", action="append", default=[], choices=list(PARTS),
                   help="only this part of the benchmark (repeatable): a partial score")
    p.add_argument("--draws", type=int, default=ROBUSTNESS_DRAWS, metavar="N",
                   help=f"robustness draws (default {ROBUSTNESS_DRAWS}, the standard; another number: a "
                        "partial score)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler for the robustness set "
                   "(default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="LocalCluster worker processes (default: the cores)")
    p.set_defaults(func=cmd_score)
