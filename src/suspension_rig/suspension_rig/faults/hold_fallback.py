"""The hold fallback with a dead controller: the last command held, then 0 V."""

from __future__ import annotations

import math

from suspension_rig.faults.bag_reading import physical_state, read_bag, samples_figure
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import BUMP_END, BUMP_START, HOLD_KILL_AT, Fault, FaultSettings
from suspension_rig.faults.shared_checks import check_injected, state_by_step, verdict_text
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE


def fault_hold_fallback(settings: FaultSettings) -> FaultRow:
    with Session(HOLD_FALLBACK, settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "hold"})
        steps = sc.steps
        hold_timeout = float(sc.effective(PLANT_NODE)["hold_timeout"])
        hold_steps = int(math.floor(hold_timeout * sc.rate_hz + 1e-9))
        watch = Watch(s)
        watch.kill_at(HOLD_KILL_AT, CONTROLLER_NODE)
        run = s.run_graph(sc, watch, record=True)
        if not check_injected(s, watch, CONTROLLER_NODE, BUMP_START, BUMP_END):
            return s.row
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        states = state_by_step(contents)
        flagged = sorted(k - 1 for k, m in states.items() if m.command_fallback)
        first = flagged[0] if flagged else None
        held = [k for k in flagged if states[k + 1].applied_command != 0.0]
        last_valid = states[first].applied_command if first is not None and first in states else math.nan
        zero_after = [k for k in flagged if k not in held]
        s.figure("hold", f"{len(held)} steps ({len(held) / sc.rate_hz * 1e3:.1f} ms) of {last_valid:.4g} V, "
                         f"then 0 V for {len(zero_after)} steps (hold_timeout {hold_timeout * 1e3:g} ms)")
        consecutive = first is not None and held == list(range(first, first + len(held)))
        s.value(held_steps=len(held), hold_steps=hold_steps, last_valid=last_valid, first_fallback_step=first,
                zero_steps=len(zero_after))
        s.check(f"the hold lasts at most hold_timeout ({hold_steps} steps), then 0 V",
                first is not None and 0 < len(held) <= hold_steps and consecutive
                and flagged == list(range(first, steps))
                and all(states[k + 1].applied_command == last_valid for k in held),
                f"held steps {held[:3]}..{held[-3:] if held else []} ({len(held)}), fallback steps "
                f"{first}..{flagged[-1] if flagged else None}, last valid command {last_valid!r} V")
        ok, text = physical_state(list(states.values()))
        s.check("travel stays physical", ok, text)
        s.figure("exit", f"plant_node {run.exit_code(PLANT_NODE)}")
        s.figure("verdict", verdict_text(run.result.verdict if run.result is not None else {}))
        s.row.did = (f"controller SIGKILLed at t = {watch.killed[CONTROLLER_NODE][1]:.3f} s with hold: "
                     f"{last_valid:.4g} V held {len(held)} steps from step {first}, then 0 V")
    return s.row


HOLD_FALLBACK = Fault(
    "hold_fallback", "hold fallback with a dead controller",
    "the last command is held at most hold_timeout, then 0 V; travel stays physical",
    "lockstep 1 kHz, fallback hold, recorded; SIGKILL to controller_node at t >= 0.55 s (mid-bump); "
    "applied commands read from the bag", fault_hold_fallback)

MODULE_FAULTS = (HOLD_FALLBACK,)  # in the matrix's order
