"""The controller killed mid-run: the 0 V fallback within command_timeout."""

from __future__ import annotations

import math

from rig_runtime.rig_topics import CONTROLLER_COMMAND
from suspension_rig.faults.bag_reading import physical_state, read_bag, samples_figure
from suspension_rig.faults.processes import first_log
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import KILL_AT, LATENCY_SLACK, Fault, FaultSettings
from suspension_rig.faults.shared_checks import (
    check_bag_complete,
    check_bag_verdict,
    check_injected,
    state_by_step,
    verdict_text,
)
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE


def fault_controller_killed(settings: FaultSettings) -> FaultRow:
    with Session(CONTROLLER_KILLED, settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "zero"})
        steps = sc.steps
        timeout = float(sc.effective(PLANT_NODE)["command_timeout"])
        watch = Watch(s)
        watch.kill_at(KILL_AT, CONTROLLER_NODE)
        run = s.run_graph(sc, watch, record=True)
        if not check_injected(s, watch, CONTROLLER_NODE, 0.0, sc.duration):
            return s.row
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        states = state_by_step(contents)
        flagged = sorted(k - 1 for k, m in states.items() if m.command_fallback)  # state k+1: step k
        first = flagged[0] if flagged else None
        commands = contents.steps(CONTROLLER_COMMAND)
        last_command = max(commands) if commands else -1
        tail_ok = first is not None and flagged == list(range(first, steps)) and all(
            states[k + 1].applied_command == 0.0 for k in flagged)
        s.check("after the controller died every step is on the zero fallback (0 V)", tail_ok,
                f"fallback steps {first}..{flagged[-1] if flagged else None} ({len(flagged)}), "
                f"last command received for step {last_command}")
        lost = first_log(s.log(PLANT_NODE), "controller lost")
        latency = lost[0] - watch.killed[CONTROLLER_NODE][0] if lost else math.nan
        s.value(first_fallback_step=first, last_command_step=last_command, latency_s=latency,
                command_timeout=timeout, fallback_steps=len(flagged))
        s.figure("fallback latency", f"{latency:.3f} s (kill -> 'controller lost'; command_timeout "
                                     f"{timeout:g} s), step {first}")
        s.check(f"the fallback starts within command_timeout {timeout:g} s (+{LATENCY_SLACK:g} s)",
                lost is not None and 0.0 <= latency <= timeout + LATENCY_SLACK,
                f"kill -> first fallback {latency:.3f} s" if lost
                else "no 'controller lost' in the plant log")
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        verdict = run.result.verdict if run.result is not None else {}
        s.figure("exit", f"plant_node {run.exit_code(PLANT_NODE)}, controller_node "
                         f"{run.exit_code(CONTROLLER_NODE)}, launcher "
                         + ("GraphRunError (rig graph run exits 1)" if run.error else "success"))
        s.figure("verdict", verdict_text(verdict))
        s.value(plant_exit=run.exit_code(PLANT_NODE), launcher_failed=run.error is not None,
                message=run.first_line)
        s.check("the launcher fails with a clear message naming controller_node",
                run.error is not None and "controller_node exited with code -9" in run.first_line,
                run.first_line or "the launcher reported success")
        check_bag_complete(s, contents, steps)
        check_bag_verdict(s, contents, "fallback")
        s.row.did = (f"controller_node SIGKILLed at t = {watch.killed[CONTROLLER_NODE][1]:.3f} s; plant on "
                     f"0 V from step {first} ({latency:.2f} s after the kill); launcher: "
                     f"{run.first_line[:110]}")
    return s.row


CONTROLLER_KILLED = Fault(
    "controller_killed", "controller_node killed mid-run",
    "0 V fallback within command_timeout, exit non-zero with a clear message, complete bag",
    "lockstep 1 kHz, fallback zero, recorded; SIGKILL to controller_node at t >= 0.51 s; latency "
    "from the kill to the plant's 'controller lost' log line", fault_controller_killed)

MODULE_FAULTS = (CONTROLLER_KILLED,)  # in the matrix's order
