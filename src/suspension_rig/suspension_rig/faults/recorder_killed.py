"""The recorder killed: the run is failed, ``rig repair`` makes the bag readable."""

from __future__ import annotations

import subprocess

from rig_runtime.rig_topics import PLANT_STATE
from suspension_rig.faults.bag_reading import contiguous_from_zero, read_bag, samples_figure, summary_physical
from suspension_rig.faults.processes import rig_cli, ros_environment
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import KILL_AT, RECORDER, SUBPROCESS_TIMEOUT, Fault, FaultSettings
from suspension_rig.faults.shared_checks import check_injected
from suspension_rig.scenario import PLANT_NODE


def fault_recorder_killed(settings: FaultSettings) -> FaultRow:
    with Session(RECORDER_KILLED, settings) as s:
        sc = s.scenario()
        steps = sc.steps
        watch = Watch(s)
        watch.kill_at(KILL_AT, RECORDER)
        run = s.run_graph(sc, watch, record=True)
        if not check_injected(s, watch, RECORDER, 0.0, sc.duration):
            return s.row
        s.check("the run is reported failed, naming the recorder",
                run.error is not None and "recorder exited with code -9" in run.first_line,
                run.first_line or "the launcher reported success")
        had_metadata = (s.bag() / "metadata.yaml").is_file()
        s.figure("metadata.yaml before repair", "present" if had_metadata else "missing")
        s.value(metadata_before_repair=had_metadata, message=run.first_line)
        env = ros_environment(0, s.dir / "ros_log")
        done = subprocess.run(rig_cli("repair", str(s.bag())), capture_output=True, text=True, env=env,
                              timeout=SUBPROCESS_TIMEOUT, check=False)
        said = (done.stdout.strip() or done.stderr.strip()).splitlines()
        first_clause = (said[-1] if said else "").split(";")[0]
        s.figure("rig repair", f"exit {done.returncode}: {first_clause}")
        s.check("rig repair succeeds", done.returncode == 0,
                f"exit {done.returncode}: {' '.join(said)[:300]}")
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        complete, last = contiguous_from_zero(contents.steps(PLANT_STATE))
        s.value(repair_exit=done.returncode, bag_readable=contents.readable, bag_last_state=last,
                bag_states_contiguous=complete, plant_steps=run.summary.get("step"))
        s.check(f"rosbags reads the repaired bag, {PLANT_STATE} contiguous from step 0",
                contents.readable and complete and last >= 0,
                contents.error or f"{PLANT_STATE} 0..{last}, contiguous {complete}")
        summary = run.summary
        s.figure("exit", f"plant_node {run.exit_code(PLANT_NODE)}, recorder {run.exit_code(RECORDER)}, "
                         + ("launcher GraphRunError" if run.error else "launcher success"))
        ok, text = summary_physical(summary)
        s.check("the plant ran on to the end, physical", ok and summary.get("step") == steps,
                f"step {summary.get('step')} of {steps}; {text}")
        s.row.did = (f"recorder SIGKILLed at t = {watch.killed[RECORDER][1]:.3f} s; plant ran on; "
                     f"`rig repair` recovered {PLANT_STATE} 0..{last}; launcher: {run.first_line[:110]}")
    return s.row


RECORDER_KILLED = Fault(
    "recorder_killed", "recorder killed (SIGKILL)",
    "the run is reported failed; `rig repair` makes the bag readable (rosbags)",
    "lockstep 1 kHz, recorded; SIGKILL to the recorder at t >= 0.51 s; `rig repair BAG`, then "
    "rosbags", fault_recorder_killed)

MODULE_FAULTS = (RECORDER_KILLED,)  # in the matrix's order
