"""A launcher on a domain where a rig node was started by hand: refused."""

from __future__ import annotations

import time

from rig_runtime.run_identity import new_run_id
from suspension_rig.faults.processes import PREPARED_LINE, alive, ros_environment, stop_process
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import Fault, FaultSettings
from suspension_rig.scenario import PLANT_NODE


def fault_busy_domain(settings: FaultSettings) -> FaultRow:
    from suspension_rig.run_plan import with_run_id

    with Session(BUSY_DOMAIN, settings) as s:
        # a rig node on the domain that no launcher of this machine holds (started by hand):
        # only the launcher's discovery probe can see it
        domain_id = s.concrete_domain()
        s.figure("domain", domain_id)
        run_id = new_run_id()
        params = with_run_id(s.scenario({"plant_node.startup_timeout": 20.0}), run_id)
        params_file = params.write_params_file(s.dir / "hand.params.yaml")
        hand_log = s.dir / "hand" / "plant_node.log"
        env = ros_environment(domain_id, s.dir / "ros_log")
        hand = s.start_process("hand plant_node", s.node_command(PLANT_NODE, params_file), env, hand_log)
        ready = time.monotonic() + 30.0
        while time.monotonic() < ready and hand.poll() is None and f"run {run_id}" not in \
                hand_log.read_text(errors="replace"):
            time.sleep(0.05)
        waiting = hand.poll() is None
        time.sleep(0.3)  # its publishers exist; discovery on loopback is the probe's business
        watch = Watch(s)
        started = time.monotonic()
        probed = s.run_graph(s.scenario(tag="_launched"), watch, record=False, tag="_launched",
                             domain_id=domain_id)
        took = time.monotonic() - started
        hand_code = stop_process(hand)
        s.check("fault injected: a plant_node started by hand waits on the domain", waiting,
                f"the hand-started plant_node exited early ({hand.returncode})")
        refused = probed.error is not None and probed.result is None and "in use" in str(probed.error)
        line = str(probed.error).splitlines()[0] if probed.error else "not refused: it ran"
        s.figure("launcher", f"{'refused' if refused else 'NOT refused'} after {took:.1f} s, started "
                             f"{len(watch.pids)} nodes; hand plant_node exit {hand_code}")
        s.value(refused=refused, started_nodes=len(watch.pids), message=line)
        # its nodes import meanwhile, held at the launcher's start gate: refused, they are killed
        # having joined no domain ("prepared", never "started")
        prepared = [int(m.group(1)) for m in (PREPARED_LINE.search(x) for x in watch.lines) if m]
        still = [pid for pid in prepared if alive(pid, None)]
        s.check("the launcher is refused before any of its nodes joins the domain (discovery probe)",
                refused and not watch.pids and not still,
                f"{line[:300]}; started (released) {len(watch.pids)} nodes, {len(prepared)} held at the gate "
                f"and killed, {len(still)} of them still alive")
        s.row.did = f"launcher on ROS_DOMAIN_ID {domain_id} with a hand-started plant_node: {line[:200]}"
    return s.row


BUSY_DOMAIN = Fault(
    "busy_domain", "a launcher on a domain where a rig node was started by hand",
    "refused before any of its nodes joins the domain (the discovery probe sees the other rig's "
    "nodes; its own wait at the start gate, importing only)",
    "a plant_node started by hand (no launcher, no lock) waits on a domain; a launcher is then "
    "started there", fault_busy_domain)

MODULE_FAULTS = (BUSY_DOMAIN,)  # in the matrix's order
