"""A realtime run with most commands late: the deadline trip latches 0 V."""

from __future__ import annotations

import math

from rig_runtime.rig_topics import CONTROLLER_COMMAND
from suspension_rig.faults.bag_reading import read_bag, summary_physical
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import Fault, FaultSettings
from suspension_rig.faults.shared_checks import verdict_text
from suspension_rig.scenario import PLANT_NODE


def fault_late_commands(settings: FaultSettings) -> FaultRow:
    with Session(LATE_COMMANDS, settings) as s:
        fraction = 0.01
        # same-period timing: the command must come within deadline_fraction of the period (10 us:
        # never); pipelined timing has a whole period and would make lateness the machine's load
        sc = s.scenario({"plant_node.deadline_fraction": fraction, "plant_node.timing": "same_period"},
                        mode="realtime")
        watch = Watch(s)
        run = s.run_graph(sc, watch, record=True)
        summary = run.summary
        verdict = run.result.verdict if run.result is not None else {}
        late = int(summary.get("late_commands") or 0)
        steps_done = int(summary.get("step") or 0)
        share = late / steps_done if steps_done else math.nan
        s.figure("late", f"{late} of {steps_done} steps ({100 * share:.1f} %), deadline "
                         f"{fraction * 1e3 / sc.rate_hz:.3f} ms")
        s.value(late_share=share, plant_exit=run.exit_code(PLANT_NODE), valid=verdict.get("valid"),
                max_abs_travel=summary.get("max_abs_travel"), diverged=summary.get("diverged"))
        s.check("fault injected: most commands late", share > 0.5, f"late share {share:.3f}")
        reasons = verdict.get("reasons") or []
        s.figure("verdict", verdict_text(verdict))
        s.check("reported invalid: late share > max_late_share",
                bool(verdict) and not verdict["valid"] and any("late commands" in r for r in reasons),
                verdict_text(verdict))
        tripped_at = summary.get("tripped_at")
        s.figure("trip", f"safe 0 V latched from step {tripped_at} ({summary.get('tripped_steps')} steps)"
                 if tripped_at is not None else "no trip")
        s.check("the deadline trip cut the controller off (safe 0 V latched)",
                tripped_at is not None and any("cut off" in r for r in reasons), f"tripped_at {tripped_at}")
        contents = read_bag(s.bag())
        commands = contents.messages.get(CONTROLLER_COMMAND, [])
        after = [m for m in commands if tripped_at is not None and int(m.state_step) > int(tripped_at)]
        largest = max((abs(m.voltage) for m in after), default=0.0)
        s.figure("after the trip", f"{len(after)} commands from the controller (largest {largest:.3g} V), "
                                   f"{len(commands)} in all")
        s.value(commands_after_trip=len(after))
        s.check("the cut-off controller stops publishing commands",
                contents.readable and tripped_at is not None and bool(commands) and not after,
                contents.error or f"{len(after)} commands for states after step {tripped_at}, "
                                  f"largest {largest:.3g} V")
        code = run.exit_code(PLANT_NODE)
        s.figure("exit", f"plant_node {code}, launcher " + ("GraphRunError" if run.error else "success"))
        s.check("exit non-zero", run.error is not None and code not in (0, None), f"plant_node exit {code}")
        ok, text = summary_physical(summary)
        s.figure("held steps", summary.get("held_steps"))
        s.check("the state stays bounded", ok, text)
        s.row.did = (f"realtime 1 kHz, deadline_fraction {fraction}: {late}/{steps_done} late; "
                     f"{run.first_line[:110]}")
    return s.row


LATE_COMMANDS = Fault(
    "late_commands", "realtime run with most commands late",
    "the deadline trip latches the safe 0 V; reported invalid (late share > max_late_share, cut off), "
    "exit non-zero, state bounded",
    "realtime 1 kHz, same-period timing with plant_node.deadline_fraction 0.01 (10 us to answer)",
    fault_late_commands)

MODULE_FAULTS = (LATE_COMMANDS,)  # in the matrix's order
