"""`rig graph ...`: run the ROS node graph of a scenario, list and inspect scenarios and parameters.

    rig graph list                                   the scenarios and what they are
    rig graph run paper_case1_nominal                every law the case compares, one run each
    rig graph run realtime_1khz_demo --set duration=60.0 --domain-id 42
    rig graph run paper_case2_alpha_plus5 --controller ii --record bags/
    rig graph run paper_case1_nominal --controller external --domain-id 42   a controller of your own
    rig graph run realtime_1khz_demo --dry-run       the run plan: nodes, parameters, counts, tuning
    rig graph show paper_case1_nominal --set plant_node.alpha_scale=1.1   the params file it would use
    rig graph params controller_node                 parameter table (name, default, unit, meaning)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from suspension_rig.errors import RigError

if TYPE_CHECKING:
    from suspension_rig.run_plan import RunPlan

EPILOG = """\
--set takes node.parameter=value (value in YAML: 2000.0, true, [0.0, 0.0]); a name without a node
(rate_hz=2000.0, duration=0.5) goes to the /** section all nodes read. Integers given for float
parameters are widened, so --set plant_node.alpha_scale=1 is 1.0.
"""


def _progress(quiet: bool) -> Any:
    if quiet:
        return None
    return lambda message: print(f"  {message}", file=sys.stderr, flush=True)


def _scenario(name: str, overrides: list[str]) -> Any:
    from suspension_rig.scenario import ScenarioError, resolve

    try:
        return resolve(name).with_overrides(overrides)
    except ScenarioError as exc:
        raise RigError(str(exc)) from None


def _domain_id(text: str) -> int | str:
    """argparse type of --domain-id: 0..232 or auto (the launcher picks a free domain)."""
    from rig_runtime.ros_environment import parse_domain_id

    if text.strip() == "auto":
        return "auto"
    try:
        return parse_domain_id(text, alternative="auto")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _view_endpoint(text: str) -> dict[str, Any]:
    """argparse type of --view PORT or HOST:PORT -> the view node's parameters (alone: {})."""
    from suspension_view.live_view import ViewError, parse_endpoint, port_problem

    try:
        host, port = parse_endpoint(text)
    except ViewError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    problem = port_problem(host, port) if port else ""
    if problem:  # before anything starts (the launcher checks again for callers of run_scenario)
        raise argparse.ArgumentTypeError(problem)
    return {"host": host, "port": port}


def _default_domain_id() -> int:
    from rig_runtime.ros_environment import environment_domain_id

    try:
        return environment_domain_id()
    except ValueError as exc:
        raise RigError(str(exc)) from None


def _sets_controller(overrides: list[str]) -> bool:
    """Whether --set names the law (then it is the one run, not the case's list)."""
    from suspension_rig.assignments import AssignmentError, split_assignment
    from suspension_rig.scenario import ALL_NODES, CONTROLLER_NODE

    keys = set()
    for text in overrides:
        try:
            keys.add(split_assignment(text)[0])
        except AssignmentError:
            continue  # already reported by the scenario's validation
    return bool(keys & {f"{CONTROLLER_NODE}.controller", "controller", f"{ALL_NODES}.controller",
                        "all.controller"})


def plan_runs(args: argparse.Namespace) -> list[tuple[RunPlan, Path | None]]:
    """Every run of `graph run` planned before the first starts (``run_plan.plan_run``): (plan,
    log dir). A bad law, parameter or destination is a RigError here, with nothing started."""
    from rig_runtime.controller_contract import EXTERNAL_CONTROLLER
    from suspension_rig.destinations import bag_destination_problem, output_dir_problem
    from suspension_rig.run_plan import SCENARIO_TUNING, InvalidScenarioError, plan_run
    from suspension_rig.scenario import CONTROLLER_NODE

    sc = _scenario(args.scenario, args.set)
    compared = list(sc.rig.controllers or (sc.controller,))
    laws = list(args.controller) or ([sc.controller] if _sets_controller(args.set) else compared)
    twice = sorted({law for law in laws if laws.count(law) > 1})
    if twice and args.record:
        raise RigError(f"--controller {twice[0]} is given twice: both runs would record into one bag")
    if args.record:
        problem = output_dir_problem(args.record, "--record")
        if problem:
            raise RigError(problem)
    if args.log_dir:
        problem = output_dir_problem(args.log_dir, "--log-dir")
        if problem:
            raise RigError(problem)
    domain_id = args.domain_id if args.domain_id is not None else _default_domain_id()
    runs = []
    for law in laws:
        record_dir = Path(args.record) / sc.name / law if args.record else None
        log_dir = Path(args.log_dir) / sc.name / law if args.log_dir else None
        if record_dir is not None:
            problem = bag_destination_problem(record_dir)
            if problem:
                raise RigError(problem)
        if log_dir is not None:
            problem = output_dir_problem(log_dir, "log directory")
            if problem:
                raise RigError(problem)
        external = law == EXTERNAL_CONTROLLER
        try:
            # external: the device under test is not the rig's node, its law is not the rig's to set
            plan = plan_run(sc, domain_id=domain_id, record_dir=record_dir, view=args.view,
                            overrides=None if external else {f"{CONTROLLER_NODE}.controller": law},
                            tuning=args.tuning or SCENARIO_TUNING, external_controller=external)
        except InvalidScenarioError as exc:  # --set was valid alone: the law is not
            raise RigError(f"--controller {law}: {exc}") from None
        runs.append((plan, log_dir))
    if args.dry_run:
        return runs  # nothing is created
    # the checks above look at permissions; making the parent folders (which the runs would make
    # anyway) proves them, before any node starts (/proc, a read-only or full disk)
    for folder, option in ((args.record, "--record"), (args.log_dir, "--log-dir")):
        if folder:
            try:
                (Path(folder) / sc.name).mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise RigError(f"{option} {folder}: cannot create {Path(folder) / sc.name}: "
                               f"{exc.strerror or exc}") from None
    return runs


def cmd_run(args: argparse.Namespace) -> int:
    from rig_runtime.controller_contract import EXTERNAL_CONTROLLER
    from suspension_rig.launcher import GraphRunError, run

    runs = plan_runs(args)
    if args.dry_run:
        for index, (plan, _log_dir) in enumerate(runs, start=1):
            print(f"[{index}/{len(runs)}] " + plan.describe())
        return 0
    say = _progress(args.quiet)
    failed: list[str] = []
    invalid: list[str] = []
    for index, (plan, log_dir) in enumerate(runs, start=1):
        run_sc, law, record_dir = plan.scenario, plan.controller, plan.bag.directory if plan.bag else None
        print(f"[{index}/{len(runs)}] {run_sc.name}: {law}", file=sys.stderr, flush=True)
        try:
            result = run(plan, progress=say, log_dir=log_dir)
        except GraphRunError as exc:
            print(f"rig graph run: {law}: {str(exc).splitlines()[0]}", file=sys.stderr, flush=True)
            # the logs' tails say where a node failed; an invalid run's reason is in the line above
            # (and its logs are kept, and named)
            if not args.quiet and not exc.result.invalid_only and len(str(exc).splitlines()) > 1:
                print("\n".join(str(exc).splitlines()[1:]), file=sys.stderr, flush=True)
            if exc.result.invalid_only:
                invalid.append(f"{law} (logs in {exc.result.log_dir})")
            else:
                failed.append(f"{law} (logs in {exc.result.log_dir})")
            continue
        s = result.summary
        line = (f"{run_sc.name} {law}: {s.get('step')} steps ({run_sc.mode} at {run_sc.rate_hz:g} Hz) in "
                f"{result.wall_time:.1f} s, {s.get('steps_per_second', 0.0):.0f} steps/s, "
                f"late {s.get('late_commands')}, rejected {s.get('rejected_commands')}, "
                f"fallback steps {s.get('fallback_steps')}")
        if law == EXTERNAL_CONTROLLER:
            line += f", controller {result.controller} (node {result.controller_node or 'unknown'})"
        if record_dir:
            line += f", bag {record_dir}"
        print(line, flush=True)
    # a run that ran to its end but broke the verdict's rules is invalid, not failed: the words
    # tell the user whether to look at the machine (late commands) or at the rig (a crash)
    problems = [f"{len(failed)} of {len(runs)} runs failed: {', '.join(failed)}"] if failed else []
    if invalid:
        problems.append(f"{len(invalid)} of {len(runs)} runs invalid: {', '.join(invalid)}")
    if problems:
        raise RigError("; ".join(problems), code=1)
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from suspension_rig.scenario import ScenarioError, available, load

    found = available()
    if not found:
        raise RigError("no scenarios found (ros2_ws/scenarios, or directories in RIG_SCENARIO_PATH)")
    for name, path in found.items():
        try:
            sc = load(path)
        except ScenarioError as exc:
            print(f"{name:28s} INVALID: {exc}")
            continue
        laws = ", ".join(sc.rig.controllers or (sc.controller,))
        timing = f"{sc.mode:8s} {sc.rate_hz:7g} Hz {sc.duration:5g} s"
        print(f"{name:28s} {timing}  [{laws}]  {sc.rig.description}")
        if args.verbose:
            print(f"{'':28s} {path}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    sc = _scenario(args.scenario, args.set)
    print(f"# {sc.name}: {sc.rig.description}")
    print(f"# laws: {', '.join(sc.rig.controllers or (sc.controller,))}; {sc.steps} steps")
    print(yaml.safe_dump(sc.params_document(), sort_keys=False), end="")
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    from suspension_rig.parameter_docs import node_table, parameter_reference, reference_nodes
    from suspension_rig.scenario import ScenarioError

    nodes = [args.node] if args.node else list(reference_nodes())
    try:
        if args.write:
            if not args.all or args.node:
                raise RigError("--write writes the whole reference: use it with --all and no node")
            Path(args.write).write_text(parameter_reference(nodes, args.gain_set))
            print(f"wrote {args.write}")
            return 0
        for node in nodes:
            print(node_table(node, args.gain_set, every_row=args.all))
    except (ScenarioError, ValueError, OSError) as exc:
        raise RigError(str(exc)) from None
    return 0


def register(subparsers: Any) -> None:
    graph = subparsers.add_parser(
        "graph", help="run the ROS 2 node graph (road, plant, controller) for a scenario",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    verbs = graph.add_subparsers(dest="graph_verb", metavar="VERB")
    graph.set_defaults(func=lambda _args: (graph.print_help(), 2)[1])

    run = verbs.add_parser(
        "run", help="run a scenario's graph until the plant finishes (one run per compared law)",
        description="Start road_node, plant_node and controller_node as separate processes on one "
                    "ROS domain (discovery LOCALHOST), follow the plant, stop every node cleanly. "
                    "A case that compares several laws (rig.controllers) runs each in turn.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("scenario", metavar="SCENARIO", help="scenario name (rig graph list) or YAML file")
    run.add_argument("--domain-id", type=_domain_id, default=None,
                     help="ROS_DOMAIN_ID for the nodes, 0-232, or auto for a free one "
                          "(default: $ROS_DOMAIN_ID or 0)")
    run.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                     help="override a parameter (repeatable)")
    run.add_argument("--controller", action="append", default=[], metavar="LAW",
                     help="run this law instead of the case's list (repeatable); external: start no "
                          "controller and run against the one on the domain (docs/controller_contract.md)")
    run.add_argument("--record", metavar="DIR",
                     help="record each run with the recorder node into DIR/SCENARIO/LAW (rosbag2 MCAP)")
    run.add_argument("--log-dir", metavar="DIR",
                     help="node logs, params file and ROS logs (ros/) in DIR/SCENARIO/LAW, always kept; "
                          "default: /tmp/rig-SCENARIO-xxxx, removed after a valid run, kept and named "
                          "after a failed or interrupted one (docs/nodes.md, Logs)")
    run.add_argument("--quiet", action="store_true", help="only the result line of each run")
    run.add_argument("--dry-run", action="store_true",
                     help="print each run's plan (nodes, their parameters and tuning, startup counts, "
                          "pipeline, domain, bag, the params file) and start nothing")
    run.add_argument("--tuning", choices=("none", "realtime"), default=None,
                     help="process tuning preset: realtime = plant and controller on SCHED_FIFO where the "
                          "OS allows it with gc frozen, road at SCHED_FIFO 10, recorder at nice 10 "
                          "(docs/nodes.md, Realtime tuning); default: the scenario's rig.tuning, else none")
    run.add_argument("--view", nargs="?", const={}, default=None, type=_view_endpoint, metavar="[HOST:]PORT",
                     help="also serve the run live to Foxglove (view_node, ws://127.0.0.1:8765 unless given; "
                          "layout docs/foxglove/rig_layout.json, see docs/live_view.md)")
    run.set_defaults(func=cmd_run)

    listing = verbs.add_parser("list", help="list the scenarios", description="List the scenarios found.")
    listing.add_argument("-v", "--verbose", action="store_true", help="also print each file's path")
    listing.set_defaults(func=cmd_list)

    show = verbs.add_parser(
        "show", help="print the ROS params file a scenario (with overrides) gives the nodes",
        description="Validate a scenario with its overrides and print the params file.", epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    show.add_argument("scenario", metavar="SCENARIO", help="scenario name or YAML file")
    show.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                      help="override a parameter (repeatable)")
    show.set_defaults(func=cmd_show)

    params = verbs.add_parser(
        "params", help="print a node's parameter table (markdown)",
        description="Parameters of the rig's nodes: name, default, unit, description, range.",
    )
    params.add_argument("node", nargs="?",
                        choices=("road_node", "plant_node", "controller_node", "recorder", "player"),
                        help="one node (default: all: the graph's three and the bag nodes)")
    params.add_argument("--gain-set", default="paper", help="gain set the gain defaults come from")
    params.add_argument("--all", action="store_true",
                        help="include every per-law gain, per-profile and model parameter")
    params.add_argument("--write", metavar="FILE",
                        help="with --all: write the reference (docs/parameters.md) instead of printing")
    params.set_defaults(func=cmd_params)
