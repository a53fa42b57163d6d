"""`rig faults`: the rig's self-test of an installation, like `ros2 doctor`.

    rig faults                               every fault of the matrix (docs/reliability.md)
    rig faults --only road_killed --only nan_command
    rig faults --json faults.json            the rows as JSON too
    rig faults --list                        the faults and their promises, nothing run

Each fault runs the real node graph (short lockstep or realtime runs at 1 kHz, every process
separate, over Fast DDS on this machine), injects its fault and checks what the rig promises:
a safe state, a complete or repairable bag, an honest verdict and exit code, no process left.
Progress goes to stderr, the table (fault | promise | what the rig did | figures | result) to
stdout. Exit 0 only if every row passes, 1 if one fails, 2 for bad input.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

from suspension_rig.errors import RigError


def _domain(text: str) -> int | str:
    if text == "auto":
        return "auto"
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be 'auto' or an integer in 0..232, got {text!r}") from None
    if not 0 <= value <= 232:
        raise argparse.ArgumentTypeError(f"must be 'auto' or an integer in 0..232, got {value}")
    return value


def _duration(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None


def cmd_faults(args: argparse.Namespace) -> int:
    from suspension_rig.faults import FAULTS, FaultSettings, markdown, run_matrix

    if args.list:
        for fault in FAULTS.values():
            print(f"{fault.name:18s} {fault.title}: {fault.promise}")
        return 0
    if importlib.util.find_spec("rosbags") is None:  # the independent reader every bag check uses
        raise RigError("rig faults reads the bags with the rosbags package, which is not installed "
                       "(pip install rosbags)")
    unknown = [name for name in args.only if name not in FAULTS]
    if unknown:
        raise RigError(f"unknown fault {', '.join(map(repr, unknown))}; the faults are {', '.join(FAULTS)}")
    json_path = Path(args.json) if args.json else None
    if json_path is not None and (json_path.is_dir() or not json_path.parent.exists()):
        raise RigError(f"--json {json_path}: not a file in an existing directory")
    keep = Path(args.keep) if args.keep else None
    if keep is not None and keep.exists() and not keep.is_dir():
        raise RigError(f"--keep {keep} exists and is not a directory")
    settings = FaultSettings(duration=args.duration, domain_id=args.domain_id, keep_dir=keep,
                             progress=lambda message: print(f"  {message}", file=sys.stderr, flush=True))
    rows = run_matrix(args.only or None, settings)
    print(markdown(rows), end="")
    passed = sum(row.passed for row in rows)
    print(f"\n{passed} of {len(rows)} faults PASS"
          + ("" if passed == len(rows) else ": " + ", ".join(r.fault for r in rows if not r.passed)))
    if json_path is not None:
        json_path.write_text(json.dumps({"duration": args.duration, "domain_id": args.domain_id,
                                         "rows": [row.as_dict() for row in rows]}, indent=2) + "\n")
    return 0 if passed == len(rows) else 1


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "faults", help="self-test: inject every fault into the real graph and check the rig's promises",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--only", action="append", default=[], metavar="NAME",
                   help="run only this fault (repeatable; --list names them)")
    p.add_argument("--duration", type=_duration, default=1.0, metavar="S",
                   help="sim time of each run [s], 0.8-10 (default 1.0; the faults strike at 0.51 s)")
    p.add_argument("--json", metavar="PATH", help="also write the rows (figures, every check) as JSON")
    p.add_argument("--domain-id", type=_domain, default="auto", metavar="ID",
                   help="ROS_DOMAIN_ID for every run, one fault at a time, or 'auto' (default: the "
                        "launcher picks a free one per run)")
    p.add_argument("--keep", metavar="DIR",
                   help="keep every fault's logs and bags in DIR/<fault> (default: temporary, removed)")
    p.add_argument("--list", action="store_true", help="list the faults and their promises; run nothing")
    p.set_defaults(func=cmd_faults)
