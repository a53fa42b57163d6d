"""`rig report`, the main job: the paper's five cases through the ROS node graph, recorded into bags
and compared (``graph_report``), then the same cases through the 1 kHz realtime rig.

The verb only checks its arguments and prints the outcome; the work is ``graph_report.run_report``.
A failed run, a bad override or an unusable folder is a ``RigError``: one line, a non-zero exit.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Sequence

from suspension_bags.errors import BagFormatError
from suspension_rig.errors import RigError


def _domain_id(text: str) -> int | str:
    from suspension_rig.cli.graph import _domain_id as parse

    return parse(text)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "report",
        help="the main job: the paper's five cases through the ROS graph, recorded and compared",
        description="Run every paper case (ros2_ws/scenarios/paper_case*.yaml) and each of its laws through "
        "the ROS node graph in lockstep, recording into BAGS/<case>/<controller>/, then write the "
        "comparison figures and metrics tables (from the bags) into the report folder. Then the same "
        "cases through the 1 kHz realtime rig (paper gains, profile compensation, one period of delay) "
        "into BAGS/realtime_1khz/ and realtime.md, each run with its late share and verdict.",
    )
    p.add_argument("--out", default="report", help="report folder (default report/)")
    p.add_argument("--bags", default="bags", help="bag folder (default bags/)")
    p.add_argument("--cases", nargs="+", default=[], metavar="CASE", help="case numbers or scenario names")
    p.add_argument(
        "--set",
        nargs="+",
        default=[],
        metavar="NODE.PARAM=VALUE",
        dest="overrides",
        help="scenario overrides for every run, e.g. rate_hz=2000.0 duration=1.0 plant_node.substeps=4",
    )
    p.add_argument(
        "--domain-id",
        type=_domain_id,
        default=None,
        help="ROS_DOMAIN_ID of the runs, 0-232 or auto (default: $ROS_DOMAIN_ID, else 0)",
    )
    p.add_argument(
        "--compare-only", action="store_true", help="do not run the graph: compare the existing bags"
    )
    p.add_argument(
        "--no-realtime",
        action="store_true",
        help="skip the realtime section (the cases again through the 1 kHz realtime rig with the paper's "
        "gains and profile compensation, into BAGS/realtime_1khz/ and realtime.md)",
    )
    p.add_argument(
        "--no-offline-check",
        action="store_true",
        help="skip comparing every run with the offline simulator's run of the same case",
    )
    p.set_defaults(func=_run_report)


def _run_report(args: argparse.Namespace) -> int:
    from suspension_rig.cli.graph import _default_domain_id
    from suspension_rig.destinations import output_dir_problem
    from suspension_rig.graph_report import run_report
    from suspension_rig.scenario import ScenarioError

    domain_id = args.domain_id if args.domain_id is not None else _default_domain_id()
    for path, what in ((args.out, "--out"), (args.bags, "--bags")):
        problem = output_dir_problem(path, what)
        if problem:
            raise RigError(problem)
    overrides = _report_overrides(args.overrides)
    try:
        result = run_report(
            Path(args.out),
            Path(args.bags),
            domain_id=domain_id,
            cases=args.cases,
            overrides=overrides,
            run_graph=not args.compare_only,
            offline_check=not args.no_offline_check,
            realtime=not args.no_realtime,
            progress=lambda m: print(m, flush=True),
        )
    except (ValueError, ScenarioError, BagFormatError) as exc:
        raise RigError(str(exc)) from None
    print(f"wrote {result.index} ({len(result.comparisons)} cases, {len(result.runs)} runs)")
    outcomes = [r.bag_outcome for r in result.runs if r.bag_outcome]
    if outcomes:
        kinds = [o for o in ("unchanged", "replaced", "new") if o in outcomes]
        counts = ", ".join(f"{outcomes.count(o)} {o}" for o in kinds)
        print(f"bags in {args.bags}: {counts} (replaced only when the deterministic content changed)")
    if result.realtime_index is not None:
        judged = sum(r.verdict == "valid" for r in result.realtime)
        valid = sum(r.valid for r in result.realtime)
        sources = sorted({r.tolerance_source for r in result.realtime if r.tolerance_source})
        # measurements of this machine's realtime loop: each verdict is reported, and the exit
        # status stays the paper comparison's (lockstep), which an invalid realtime run cannot spoil
        print(f"realtime 1 kHz section: {valid} of {len(result.realtime)} runs valid ({judged} valid by the "
              f"plant's verdict, {valid} of those also within the fidelity bounds; tolerated late share "
              f"{'; '.join(sources) or 'as each bag records it'}; see {result.realtime_index})")
    if result.failures:
        failed = ", ".join(f"{r.case}/{r.controller}" for r in result.failures)
        raise RigError(f"{len(result.failures)} run(s) failed: {failed} (see {result.index})")
    return 0


def _report_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``--set`` of ``rig report``: the rig's one key=value parser (``assignments``: 1e9 is a number)."""
    from suspension_rig.assignments import AssignmentError, parse_assignments

    try:
        return parse_assignments(items, "override", "NODE.PARAM=VALUE")
    except AssignmentError as exc:
        raise RigError(str(exc)) from None
