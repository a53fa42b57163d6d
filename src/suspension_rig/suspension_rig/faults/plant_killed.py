"""The plant killed: the launcher reports it, the other nodes stop, the bag is readable."""

from __future__ import annotations

from rig_runtime.rig_topics import PLANT_STATE
from suspension_rig.faults.bag_reading import contiguous_from_zero, read_bag, samples_figure
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import KILL_AT, RECORDER, Fault, FaultSettings
from suspension_rig.faults.shared_checks import check_bag_verdict, check_injected
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE


def fault_plant_killed(settings: FaultSettings) -> FaultRow:
    from suspension_bags.errors import BagFormatError
    from suspension_bags.repair import repair_bag

    with Session(PLANT_KILLED, settings) as s:
        sc = s.scenario()
        steps = sc.steps
        watch = Watch(s)
        watch.kill_at(KILL_AT, PLANT_NODE)
        run = s.run_graph(sc, watch, record=True)
        if not check_injected(s, watch, PLANT_NODE, 0.0, sc.duration):
            return s.row
        left = s.running([ROAD_NODE, CONTROLLER_NODE, RECORDER])
        s.value(left_after_return=left, message=run.first_line)
        s.check("the other nodes stopped when the launcher returned", not left,
                "still running: " + ", ".join(left) if left else "road, controller, recorder gone")
        codes = run.result.returncodes if run.result is not None else {}
        s.figure("exit", ", ".join(f"{n} {c}" for n, c in codes.items())
                 + (", launcher GraphRunError" if run.error else ", launcher success"))
        s.check("the launcher reports the failure naming plant_node",
                run.error is not None and "plant_node exited with code -9" in run.first_line,
                run.first_line or "the launcher reported success")
        contents = read_bag(s.bag())
        repaired = ""
        if not contents.readable:
            try:
                report = repair_bag(s.bag())
                repaired = f"repaired ({report.messages_recovered} messages)"
            except BagFormatError as exc:
                repaired = f"repair failed: {exc}"
            contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        s.figure("bag", "readable as recorded" if not repaired else repaired)
        s.value(repaired=bool(repaired))
        complete, last = contiguous_from_zero(contents.steps(PLANT_STATE))
        s.value(bag_readable=contents.readable, bag_last_state=last, bag_states_contiguous=complete)
        s.check(f"the bag is readable (rosbags), {PLANT_STATE} contiguous from step 0",
                contents.readable and complete and last >= 0,
                contents.error or f"{PLANT_STATE} 0..{last}, contiguous {complete}")
        if contents.metadata_present:
            check_bag_verdict(s, contents, "plant_node")
        s.row.did = (f"plant_node SIGKILLed at t = {watch.killed[PLANT_NODE][1]:.3f} s; launcher stopped the "
                     f"others, bag {'readable' if not repaired else repaired} up to step {last}; "
                     f"launcher: {run.first_line[:110]}")
    return s.row


PLANT_KILLED = Fault(
    "plant_killed", "plant_node killed",
    "the launcher reports the failure, the other nodes stop, the bag is readable (or repairable)",
    "lockstep 1 kHz, recorded; SIGKILL to plant_node at t >= 0.51 s; pids checked, bag read with "
    "rosbags", fault_plant_killed)

MODULE_FAULTS = (PLANT_KILLED,)  # in the matrix's order
