"""The `rig` command line: one verb per job, each registered by the module that owns it.

Verb modules expose ``register(subparsers)``; each verb sets ``func`` to a callable taking the
parsed namespace and returning an exit code. Errors meant for users are ``RigError`` and are
printed without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import NoReturn, Sequence

from suspension_rig.errors import RigError

__all__ = ["RigError", "main"]

# Modules that add verbs; a module that is not written yet is skipped so the CLI still starts.
VERB_MODULES = (
    "suspension_rig.cli.wrapper_verbs",  # setup and test, which ./rig runs itself
    "suspension_rig.cli.offline",  # offline simulator, paper cases, studies
    "suspension_rig.cli.graph",  # run the ROS node graph for a scenario
    "suspension_rig.cli.bags",  # record / play / info / repair / compare
    "suspension_rig.cli.report",  # the main job: paper cases through the graph, compared
    "suspension_rig.cli.faults",  # the fault matrix, the installation's self-test
    "suspension_rig.cli.campaign",  # robustness campaigns on Dask
    "suspension_rig.cli.view",  # the Foxglove live view of a running graph or a bag
    "suspension_rig.cli.check_controller",  # the controller contract's conformance check
    "suspension_rig.cli.score",  # the laws found (plugins too) and the ranking benchmark
)


class RigArgumentParser(argparse.ArgumentParser):
    """argparse with the rig's error form: one line and exit 2, the usage left to --help (a
    subparser made by add_parser is of its parent's class, so every verb has it)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = RigArgumentParser(
        prog="rig",
        description="Active-suspension HIL rig on ROS 2 Jazzy: simulate, run the node graph, record, "
        "compare.",
    )
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for name in VERB_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)  # --help writes to stdout too
        if not getattr(args, "func", None):
            parser.print_help()
            sys.stdout.flush()
            return 2
    except BrokenPipeError:
        return _reader_went_away()
    # "rig graph run", not "rig graph": the line names the verb the user typed
    name = " ".join(str(v) for v in (args.verb, getattr(args, "graph_verb", None)) if v)
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler, not at interpreter exit
        return code
    except BrokenPipeError:
        return _reader_went_away()
    except RigError as exc:
        print(f"rig {name}: error: {exc}", file=sys.stderr)
        return exc.code
    except MemoryError:
        # the memory guards (simulator.check_run_memory) refuse what they can foresee; this is
        # the rest, still one line
        print(f"rig {name}: error: out of memory (lower the rate, duration or batch size)",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # the launcher's says where the run's logs were kept
        print(f"rig {name}: interrupted" + (f": {exc}" if str(exc) else ""), file=sys.stderr)
        return 130



# what a process killed by SIGPIPE exits with in a shell (128 + 13)
SIGPIPE_EXIT = 141


def _reader_went_away() -> int:
    """stdout's reader closed the pipe (``rig info BAG | head -3``): the reader has all it wanted,
    so no traceback; stdout goes to /dev/null so the interpreter's final flush does not raise
    again. Python ignores SIGPIPE (the launcher must outlive a closed pipe to stop its nodes), so
    the error arrives as an exception, and the exit code is the one a shell knows for it."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout replaced by something without a descriptor
        pass
    finally:
        os.close(devnull)
    return SIGPIPE_EXIT
