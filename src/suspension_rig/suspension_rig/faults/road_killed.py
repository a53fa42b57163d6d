"""The road node killed mid-bump: the plant holds the road, the run is invalid."""

from __future__ import annotations

import math
import re

from rig_runtime.rig_topics import ROAD
from suspension_rig.faults.bag_reading import physical_state, read_bag, samples_figure
from suspension_rig.faults.processes import first_log
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import BUMP_END, BUMP_START, KILL_AT, Fault, FaultSettings
from suspension_rig.faults.shared_checks import (
    check_bag_complete,
    check_bag_verdict,
    check_injected,
    state_by_step,
    verdict_text,
)
from suspension_rig.scenario import PLANT_NODE, ROAD_NODE


def fault_road_killed(settings: FaultSettings) -> FaultRow:
    with Session(ROAD_KILLED, settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "zero"})
        steps = sc.steps
        watch = Watch(s)
        watch.kill_at(KILL_AT, ROAD_NODE)
        run = s.run_graph(sc, watch, record=True)
        if not check_injected(s, watch, ROAD_NODE, BUMP_START, BUMP_END):
            return s.row
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        road_steps = contents.steps(ROAD)
        last_road = max(road_steps) if road_steps else -1
        states = state_by_step(contents)
        lost = first_log(s.log(PLANT_NODE), "road lost")
        # the plant names the first step it had no sample for; the bag may end earlier, since DDS
        # cannot re-send to the recorder what a killed writer still had queued (the controller-kill
        # fault sees the same for commands), so the plant's own account says where holding began
        match = re.search(r"no road sample for step (\d+)", lost[1]) if lost else None
        first_missing = int(match.group(1)) if match else last_road + 1
        last_had = first_missing - 1
        # state k carries the road height the plant held over step k-1: from state j + 1 on, past the
        # last sample j, every state must show the same height r_j + r'_j dt (held, rate 0), never a ramp
        held = [states[k].road_height for k in sorted(states) if k >= last_had + 1]
        by_step = {int(m.step): m for m in contents.messages.get(ROAD, [])}
        last_sample = by_step.get(last_had)
        expected = (last_sample.height + last_sample.height_rate / sc.rate_hz) if last_sample else math.nan
        spread = (max(held) - min(held)) if held else math.nan
        s.value(last_road_step=last_road, plant_last_road_step=last_had, held_road=expected,
                held_spread=spread, held_states=len(held))
        s.figure("road held", f"{held[0] if held else math.nan:.5f} m from step {last_had + 1} "
                              f"({len(held)} steps, spread {spread:.1e} m); the bag's road ends at step "
                              f"{last_road}")
        s.check("the plant holds the last road height with zero rate (never extrapolates)",
                bool(held) and spread == 0.0
                and (last_sample is None or abs(held[0] - expected) <= 1e-12),
                f"{len(held)} states after the plant's last road sample (step {last_had}); heights "
                f"{min(held) if held else math.nan:.6f}..{max(held) if held else math.nan:.6f} m"
                + (f", that sample gives {expected:.6f} m" if last_sample else
                   f" (the bag ends at road step {last_road})"))
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        killed_wall = watch.killed[ROAD_NODE][0]
        if lost:
            s.figure("fallback latency", f"{lost[0] - killed_wall:.3f} s (kill -> 'road lost')")
            s.value(latency_s=lost[0] - killed_wall)
        verdict = run.result.verdict if run.result is not None else {}
        s.value(plant_exit=run.exit_code(PLANT_NODE), launcher_failed=run.error is not None,
                valid=verdict.get("valid"))
        s.figure("exit", f"plant_node {run.exit_code(PLANT_NODE)}, launcher "
                         + ("GraphRunError (rig graph run exits 1)" if run.error else "success"))
        s.figure("verdict", verdict_text(verdict))
        s.check("the run is reported INVALID: road lost",
                bool(verdict) and not verdict["valid"] and any("road" in r for r in verdict["reasons"]),
                verdict_text(verdict))
        s.check("the launcher reports failure (non-zero exit)", run.error is not None
                and run.exit_code(PLANT_NODE) not in (0, None),
                run.first_line or "the launcher reported success")
        check_bag_complete(s, contents, steps)
        check_bag_verdict(s, contents, "road")
        s.row.did = (f"road_node SIGKILLed at t = {watch.killed[ROAD_NODE][1]:.3f} s; the plant used its "
                     f"lookahead up to step {last_had}, then held the road at "
                     f"{held[0] if held else math.nan:.4f} m with rate 0"
                     + (f"; '{lost[1][:60]}'" if lost else "") + f"; launcher: {run.first_line[:110]}")
    return s.row


ROAD_KILLED = Fault(
    "road_killed", "road_node killed mid-bump",
    "the plant holds the road (never extrapolates), the state stays physical, the run is INVALID "
    "(road lost), the launcher fails, the bag is complete with the verdict",
    "lockstep 1 kHz, recorded; SIGKILL to road_node once the plant reports t >= 0.51 s; bag read "
    "with rosbags", fault_road_killed)

MODULE_FAULTS = (ROAD_KILLED,)  # in the matrix's order
