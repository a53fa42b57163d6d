"""`rig` verbs for bags: record, play, info, repair, compare (the main job, `rig report`, is `cli.report`).

Bags are rosbag2 MCAP bags (``bag_format``); ``record`` and ``play`` run the recorder and player
nodes in this process, the other verbs need no ROS at all. Every user error (missing or corrupt
bag, unknown topic, a bag without the needed topics) is a ``RigError``: one line, exit 2.
"""

from __future__ import annotations

import argparse
import datetime as _dt
from pathlib import Path
from typing import Any, Mapping, Sequence

from parameter_schema.spec import ParamSpec
from rig_runtime.node_parameters import check_values, ros_arguments, spec_table
from rig_runtime.rig_topics import CLOCK, PLANT_STATE, ROAD
from suspension_bags.errors import BagFormatError
from suspension_bags.metadata import REPAIRED_KEY, parse_custom_data
from suspension_bags.reader import BagReader
from suspension_bags.repair import RepairReport, repair_bag
from suspension_rig.cli.value_types import non_negative, positive
from suspension_rig.errors import RigError


def _domain_id(text: str) -> int | str:
    from suspension_rig.cli.graph import _domain_id as parse

    return parse(text)

def register(subparsers: Any) -> None:
    _register_record(subparsers)
    _register_play(subparsers)
    _register_info(subparsers)
    _register_repair(subparsers)
    _register_compare(subparsers)


def _node_argv(node: str, specs: Sequence[ParamSpec], params: Mapping[str, Any]) -> list[str]:
    """The argv that runs a bag node in this process with ``params``: checked against (and typed
    by) the node's table first, so a bad value is one line here, then spelled as rcl reads them
    back (``ros_arguments``). An empty list is left out (rcl has no type for one): every list these
    verbs pass has an empty default."""
    try:
        checked = check_values(spec_table(specs), params, node)
    except ValueError as exc:
        raise RigError(str(exc)) from None
    given = {name: value for name, value in checked.items() if value != ()}
    return ["rig", "--ros-args", *ros_arguments(given)]


def _open(bag: str, *, verify: bool = False) -> BagReader:
    """Open a bag for a verb; with ``verify`` every chunk is decompressed and CRC-checked first,
    so a damaged chunk is one line here rather than a failure halfway through."""
    try:
        reader = BagReader(bag)
    except BagFormatError as exc:
        raise RigError(str(exc)) from None
    if verify:
        try:
            reader.verify()
        except BagFormatError as exc:
            reader.close()
            raise RigError(str(exc)) from None
    return reader


# ---------------------------------------------------------------------------------------------
# record


def _register_record(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "record",
        help="record ROS topics into a rosbag2 MCAP bag",
        description="Record topics (all discovered ones by default) into a rosbag2 MCAP bag until Ctrl-C. "
        f"With --sim-time the bag's timeline is the simulation's ({CLOCK}, header stamps).",
    )
    p.add_argument("-o", "--output", help="bag directory to create (default rosbag2_<date>-<time>)")
    p.add_argument("topics", nargs="*", help="topics to record (default: every discovered topic)")
    p.add_argument("--sim-time", action="store_true",
                   help=f"use {CLOCK} (use_sim_time) for the bag's timeline")
    p.add_argument(
        "--stamp-source",
        choices=("auto", "header", "receipt"),
        default="auto",
        help="log time: header stamp or receipt time (auto: header stamps under sim time)",
    )
    p.add_argument("--chunk-size", type=int, default=None, help="chunk size [bytes] (default 262144)")
    p.add_argument(
        "--flush-period",
        type=float,
        default=0.5,
        help="close the open chunk at least this often [s]: what a crash can lose",
    )
    p.add_argument(
        "--custom-data",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="entries for metadata.yaml custom_data (e.g. theta_true=1.5e10)",
    )
    p.add_argument("--status-period", type=float, default=0.0, help="log the message counts every S seconds")
    p.set_defaults(func=_run_record)


def _run_record(args: argparse.Namespace) -> int:
    import math

    from suspension_rig.assignments import split_assignment
    from suspension_rig.destinations import bag_destination_problem

    try:
        # the values stay text (metadata.yaml's custom_data is string to string)
        keys = [split_assignment(item, "--custom-data", "key=value")[0] for item in args.custom_data]
        parse_custom_data(args.custom_data)
    except ValueError as exc:  # AssignmentError is one
        raise RigError(str(exc)) from None
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise RigError(f"--custom-data {twice[0]} is given twice")
    problem = bag_destination_problem(args.output, "--output") if args.output else None
    if problem:
        raise RigError(problem)
    if args.chunk_size is not None and args.chunk_size < 1024:
        raise RigError(f"--chunk-size must be at least 1024 bytes, got {args.chunk_size}")
    for name in ("flush_period", "status_period"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0.0):
            raise RigError(f"--{name.replace('_', '-')} must be a finite time >= 0 [s], got {value!r}")
    params: dict[str, Any] = {
        "output": args.output or "",
        "topics": list(args.topics),
        "use_sim_time": bool(args.sim_time),
        "stamp_source": args.stamp_source,
        "flush_period": float(args.flush_period),
        "custom_data": list(args.custom_data),
        "status_period": float(args.status_period),
    }
    if args.chunk_size is not None:
        params["chunk_size"] = int(args.chunk_size)
    from suspension_bags import recorder_node
    from suspension_bags.recorder_node_parameters import RECORDER_NODE, RECORDER_NODE_PARAMETERS

    return recorder_node.main(_node_argv(RECORDER_NODE, RECORDER_NODE_PARAMETERS, params))


# ---------------------------------------------------------------------------------------------
# play


def _register_play(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "play",
        help="replay a bag with its original timing",
        description="Republish a rosbag2 MCAP bag with its original timing (like `ros2 bag play`), or with "
        "--road-from-bag answer the plant's states with the bag's recorded road (lockstep road replay).",
    )
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("-r", "--rate", type=float, default=1.0, help="playback speed factor (default 1.0)")
    p.add_argument("-l", "--loop", action="store_true", help="start again at the end")
    p.add_argument("--start-offset", type=float, default=0.0, help="skip this much of the bag's start [s]")
    p.add_argument("--topics", nargs="+", default=[], help="topics to play (default all)")
    p.add_argument(
        "--remap", nargs="+", default=[], metavar="FROM:=TO", help="publish a topic under another name"
    )
    p.add_argument("--clock", action="store_true", help=f"publish {CLOCK} with the bag's time")
    p.add_argument(
        "--clock-rate",
        type=float,
        default=0.0,
        help=f"{CLOCK} ticks per wall second; 0 = one before every message with a new time",
    )
    p.add_argument(
        "--wait-for-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="start only when every played topic has N subscribers",
    )
    p.add_argument(
        "--road-from-bag",
        action="store_true",
        help=f"act as the road node: answer {PLANT_STATE} with the bag's {ROAD}, step by step",
    )
    p.set_defaults(func=_run_play)


def _run_play(args: argparse.Namespace) -> int:
    from suspension_bags.playback import PlaybackPlan, parse_remaps

    with _open(args.bag, verify=True) as reader:
        try:
            if args.road_from_bag:
                reader.require_topics([ROAD])
            else:
                PlaybackPlan.create(
                    reader,
                    topics=args.topics,
                    remaps=parse_remaps(args.remap),
                    rate=args.rate,
                    start_offset=args.start_offset,
                    drop_bag_clock=args.clock,
                )
        except (BagFormatError, ValueError) as exc:
            raise RigError(str(exc)) from None
    params = {
        "bag": str(args.bag),
        "rate": float(args.rate),
        "loop": bool(args.loop),
        "start_offset": float(args.start_offset),
        "topics": list(args.topics),
        "remap": list(args.remap),
        "clock": bool(args.clock),
        "clock_rate": float(args.clock_rate),
        "wait_for_subscribers": int(args.wait_for_subscribers),
        "road_from_bag": bool(args.road_from_bag),
    }
    from suspension_bags import player_node
    from suspension_bags.player_node_parameters import PLAYER_NODE, PLAYER_NODE_PARAMETERS

    return player_node.main(_node_argv(PLAYER_NODE, PLAYER_NODE_PARAMETERS, params))


# ---------------------------------------------------------------------------------------------
# info


def _register_info(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "info", help="summarise a bag", description="Print a bag's files, times and topics."
    )
    p.add_argument("bag", help="bag directory or .mcap file")
    p.set_defaults(func=_run_info)


def _time_text(ns: int) -> str:
    stamp = ns * 1e-9
    if ns > 10**18 // 2:  # a wall-clock epoch time, not a sim time near 0
        return (
            f"{_dt.datetime.fromtimestamp(stamp).isoformat(sep=' ', timespec='milliseconds')} ({stamp:.9f})"
        )
    return f"{stamp:.9f} s"


def bag_info_text(reader: BagReader) -> str:
    size = reader.path.stat().st_size
    lines = [
        f"Files:             {reader.path.name}",
        f"Bag size:          {size / 1024:.1f} KiB",
        "Storage id:        mcap",
        f"Duration:          {reader.duration * 1e-9:.9f} s",
        f"Start:             {_time_text(reader.start_time)}",
        f"End:               {_time_text(reader.end_time)}",
        f"Messages:          {reader.message_count}",
        "Topic information:",
    ]
    width = max((len(n) for n in reader.topics), default=0)
    for name in sorted(reader.topics):
        topic = reader.topics[name]
        lines.append(
            f"  Topic: {name:<{width}} | Type: {topic.info.type} | Count: {topic.message_count} | "
            f"Serialization Format: {topic.info.serialization_format}"
        )
    if reader.custom_data:
        lines.append(
            "Custom data:       " + ", ".join(f"{k}={v}" for k, v in sorted(reader.custom_data.items()))
        )
    return "\n".join(lines)


def _run_info(args: argparse.Namespace) -> int:
    with _open(args.bag, verify=True) as reader:
        print(bag_info_text(reader))
    return 0


# ---------------------------------------------------------------------------------------------
# repair


def _register_repair(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "repair",
        help="recover a bag whose recorder died",
        description="Rebuild a bag's MCAP summary and metadata.yaml from every complete chunk (a recorder "
        "killed with SIGKILL or a power cut). The damaged file is kept as <file>.mcap.damaged.",
    )
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--no-backup", action="store_true", help="delete the damaged file instead of keeping it")
    p.add_argument("--out", metavar="DIR", type=Path, default=None,
                   help="write the repaired bag into DIR (new or empty) and leave BAG as it is: for a bag on "
                   "a full disk or a read-only medium")
    p.set_defaults(func=_run_repair)


def _run_repair(args: argparse.Namespace) -> int:
    try:
        report = repair_bag(args.bag, keep_backup=not args.no_backup, out=args.out)
    except BagFormatError as exc:
        raise RigError(str(exc)) from None
    print(repair_summary(report))
    return 0


def repair_summary(report: RepairReport) -> str:
    """What `rig repair` did, in one line."""
    metadata = "metadata.yaml rewritten" if report.metadata_before == "ok" else "metadata.yaml rebuilt"
    if report.metadata_before != "ok":
        metadata += f" (it was {report.metadata_before}; custom_data from {report.custom_data_source})"
    if report.repaired_from is not None:
        metadata += f"; written to {report.bag_dir}, {report.repaired_from} left as it was"
    if report.was_complete:
        return (
            f"{report.mcap_file}: complete, every chunk undamaged ({report.chunks_recovered} chunks, "
            f"{report.messages_recovered} messages); {metadata}"
        )
    backup = f"; damaged file kept as {report.backup.name}" if report.backup else ""
    lost_messages = "an unknown number of" if report.messages_lost is None else str(report.messages_lost)
    return (
        f"{report.mcap_file}: recovered {report.messages_recovered} messages in "
        f"{report.chunks_recovered} complete chunks; lost {report.chunks_lost} damaged or cut "
        f"chunk(s) with {lost_messages} messages, discarded {report.bytes_discarded} bytes; "
        f"{metadata}{backup}"
        + (f"; custom_data {REPAIRED_KEY} records the loss: the run reads as invalid" if report.lost else "")
    )


# ---------------------------------------------------------------------------------------------
# compare


def _register_compare(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "compare",
        help="overlay recorded runs: the paper's panels and a metrics table",
        description="Plot the paper's figure panels of one or more recorded runs overlaid (one bag = one "
        "run, labelled by controller) and write the metrics table as Markdown and CSV.",
    )
    p.add_argument("bags", nargs="+", help="bag directories or .mcap files")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--name", default="comparison", help="file name stem of the outputs (default comparison)")
    p.add_argument("--title", help="figure and table title")
    # theta = alpha A is a positive physical constant; the settling window starts at a sim time
    # (>= 0): nan, inf or a sign error would only show as nonsense metrics in the table
    p.add_argument(
        "--theta-true", type=positive, help="the plant's true theta = alpha A [N/m^3] for theta_hat errors"
    )
    p.add_argument(
        "--settle-reference",
        type=non_negative,
        help="start of the settling-time window [s] (default: custom_data, else the road's end)",
    )
    p.set_defaults(func=_run_compare)


def _run_compare(args: argparse.Namespace) -> int:
    from suspension_rig.comparison import compare_bags
    from suspension_rig.destinations import output_dir_problem

    problem = output_dir_problem(args.out, "--out")
    if problem:
        raise RigError(problem)
    try:
        output = compare_bags(
            args.bags,
            args.out,
            title=args.title,
            name=args.name,
            theta_true=args.theta_true,
            settle_reference=args.settle_reference,
        )
    except BagFormatError as exc:
        raise RigError(str(exc)) from None
    print(output.markdown.read_text(encoding="utf-8"))
    print(f"wrote {output.figure}, {output.markdown}, {output.csv}")
    invalid = output.invalid_runs
    if invalid:
        from suspension_rig.comparison import short_reasons

        which = ", ".join(
            f"{r.bag} ({short_reasons(r.verdict_reasons, 60) or 'no reason given'})" for r in invalid
        )
        raise RigError(f"{len(invalid)} of {len(output.runs)} runs are invalid: {which}", code=1)
    return 0
