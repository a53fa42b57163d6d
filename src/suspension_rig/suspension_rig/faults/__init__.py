"""The fault matrix behind ``rig faults``: every promised fault, injected into the real node graph.

Each fault is a function ``fault_<name>(settings) -> FaultRow`` in a module of its own (or beside its
twin: the launcher's SIGKILL and SIGTERM, the bag's two destinations, the two intruders) that runs
the real graph (the launcher ``run_scenario``, or ``rig graph run`` as a subprocess where the
launcher itself is the victim, or nodes started by hand where the launcher must be bypassed),
injects its fault, and checks what the rig promises for it (docs/reliability.md): a safe state, a
complete (or repairable) bag read back with the independent reader ``rosbags``, an honest verdict
and exit code, no process left behind. A row carries what the rig did, the figures measured
(fallback latency, samples recorded vs expected per topic, exit codes, verdict) and one ``Check``
per promise; it passes only if every check does. A fault that does not behave as promised fails
its row: nothing here is relaxed to make a row pass.

Every fault runs in a temporary directory of its own (logs, params files, bags), removed at the
end unless ``FaultSettings.keep_dir`` is given, on a free ROS domain (``domain_id="auto"``: the
launcher's choice, or one fixed id for every fault, one fault at a time). The pids of every rig
process a fault started are checked at its end: one still running fails the row (and is killed,
by pid).

The harness: ``settings`` (constants, ``FaultSettings``, ``Fault``), ``rows`` (``FaultRow``,
``Check``, the markdown table), ``processes``, ``bag_reading``, ``session`` (``Session``, ``Watch``,
``GraphRun``) and ``shared_checks``. Each check module lists its faults in ``MODULE_FAULTS``;
``CHECK_MODULES`` below orders them, and that order is the matrix's (``rig faults``, ``--list``,
and the table of docs/reliability.md follow it). A new fault: a module of its own, added here.

No rclpy here: the graph runs in other processes (the launcher's), so this package is core.
"""

from __future__ import annotations

from typing import Sequence

from suspension_rig.errors import RigError
from suspension_rig.faults import (
    absurd_gain,
    bag_destination,
    busy_domain,
    controller_killed,
    hold_fallback,
    intruders,
    late_commands,
    launcher_killed,
    nan_command,
    plant_killed,
    recorder_killed,
    recorder_under_load,
    road_killed,
    second_launcher,
    two_rigs_by_hand,
)
from suspension_rig.faults.rows import Check, FaultRow, markdown
from suspension_rig.faults.settings import ORDERLY_STOP_WITHIN, Fault, FaultSettings

__all__ = ["CHECK_MODULES", "FAULTS", "ORDERLY_STOP_WITHIN", "Check", "Fault", "FaultRow", "FaultSettings",
           "markdown", "run_matrix"]

# The matrix's order: the nodes killed one by one, then the launcher, the domain's guards, timing,
# the fallbacks, the bag's faults, outsiders on the graph, the parameter service.
CHECK_MODULES = (
    road_killed,  # road_killed
    controller_killed,  # controller_killed
    plant_killed,  # plant_killed
    recorder_killed,  # recorder_killed
    launcher_killed,  # launcher_sigkill, launcher_sigterm
    second_launcher,  # second_launcher
    busy_domain,  # busy_domain
    two_rigs_by_hand,  # two_rigs_by_hand
    late_commands,  # late_commands
    hold_fallback,  # hold_fallback
    nan_command,  # nan_command
    recorder_under_load,  # recorder_under_load
    bag_destination,  # disk_full, read_only_destination
    intruders,  # second_commander, second_road
    absurd_gain,  # absurd_gain
)

FAULTS: dict[str, Fault] = {fault.name: fault for module in CHECK_MODULES for fault in module.MODULE_FAULTS}


def run_matrix(names: Sequence[str] | None = None, settings: FaultSettings | None = None) -> list[FaultRow]:
    """Run the named faults (all by default) one after the other; one row each."""
    settings = settings or FaultSettings()
    chosen = list(names) if names else list(FAULTS)
    unknown = [n for n in chosen if n not in FAULTS]
    if unknown:
        raise RigError(f"unknown fault {', '.join(map(repr, unknown))}; the faults are {', '.join(FAULTS)}")
    rows = []
    for index, name in enumerate(chosen, start=1):
        if settings.progress:
            settings.progress(f"[{index}/{len(chosen)}] {name}: {FAULTS[name].title}")
        row = FAULTS[name].run(settings)
        if settings.progress:
            settings.progress(f"[{index}/{len(chosen)}] {name}: {'PASS' if row.passed else 'FAIL'} "
                              f"({row.wall_time:.1f} s)")
        rows.append(row)
    return rows

