"""``rig setup`` and ``rig test``: verbs the repository's ``./rig`` script runs itself.

They need no Python environment of their own (setup builds it, test runs ruff, mypy and pytest
from it), so ``./rig`` handles them before Python starts. They are registered here so that
``rig --help`` lists them, and so that the ``rig`` executable of the venv hands them to the
repository's script instead of answering "invalid choice".
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from suspension_rig.errors import RigError

# src/suspension_rig/suspension_rig/cli/wrapper_verbs.py -> the repository (an editable install)
REPOSITORY = Path(__file__).resolve().parents[4]
WRAPPER = REPOSITORY / "rig"


def cmd_wrapper_verb(args: argparse.Namespace) -> int:
    """Hand the verb and its arguments to ``./rig`` (replacing this process)."""
    if not (WRAPPER.is_file() and os.access(WRAPPER, os.X_OK)):
        raise RigError(f"rig {args.verb}: needs the repository's ./rig script (not found at {WRAPPER}); "
                       "in a ROS install use colcon build and pytest instead")
    os.execv(str(WRAPPER), [str(WRAPPER), args.verb, *args.args])
    return 1  # not reached: execv replaces the process or raises OSError


def register(subparsers: Any) -> None:
    for verb, text in (
        ("setup", "build .venv from nothing (ROS 2 wheels, messages, packages); --force redoes every step"),
        ("test", "ruff + mypy + pytest over tests/ on the machine's cores (RIG_TEST_JOBS=N: N workers, "
                 "1: serial); extra arguments go to pytest"),
    ):
        # '+' as the only prefix: every '-x', '--force' is passed on untouched, --help included
        p = subparsers.add_parser(verb, help=text, description=text, add_help=False, prefix_chars="+")
        p.add_argument("args", nargs=argparse.REMAINDER)
        p.set_defaults(func=cmd_wrapper_verb)
