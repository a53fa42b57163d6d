"""Can this machine start a run plan now: the recorder installed, its bag destination new or
empty and writable, the live view's port free. Checked before any node starts (by the launcher
and the launch file); the plan itself (``run_plan``) looks at nothing outside the process."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

from suspension_rig.errors import RigError
from suspension_rig.graph_nodes import RECORDER_MODULE
from suspension_rig.run_plan import RunPlan


def check_record_destination(record_dir: Path) -> None:
    """A bag directory must be new or empty, and creatable: checked before any node starts."""
    path = Path(record_dir)
    if path.exists() and not path.is_dir():
        raise RigError(f"record destination {path} exists and is not a directory")
    if path.is_dir() and any(path.iterdir()):
        raise RigError(f"record destination {path} is not empty (a bag is there?): choose a new directory")
    parent = path.parent if not path.exists() else path
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise RigError(f"record destination {path}: {parent} is not writable")


def check_view_port(plan: RunPlan) -> None:
    """The live view's host:port must be one it can listen on now."""
    from suspension_view.live_view import DEFAULT_HOST, DEFAULT_PORT, port_problem

    if plan.view is None:
        return
    host, port = plan.view.get("host", DEFAULT_HOST), plan.view.get("port", DEFAULT_PORT)
    problem = port_problem(host, port) if port else ""
    if problem:
        raise RigError(f"view: {problem} (another viewer or rig running? choose another port)")


def check_can_start(plan: RunPlan) -> None:
    """``RigError`` naming what keeps ``plan`` from starting on this machine now."""
    if plan.bag is not None:
        if importlib.util.find_spec(RECORDER_MODULE) is None:
            raise RigError(f"record_dir needs the recorder node {RECORDER_MODULE}, which is not installed")
        check_record_destination(plan.bag.directory)
    check_view_port(plan)
