"""A NaN command injected: the fallback for that step, the verdict as the scenario allows."""

from __future__ import annotations

from dataclasses import replace

from suspension_rig.faults.bag_reading import physical_state, read_bag, samples_figure
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import NAN_AT, NAN_RUN_DURATION, Fault, FaultSettings
from suspension_rig.faults.shared_checks import check_bag_verdict, state_by_step, verdict_text
from suspension_rig.scenario import PLANT_NODE


def fault_nan_command(settings: FaultSettings) -> FaultRow:
    with Session(NAN_COMMAND, settings) as s:
        # two runs: each only as long as the NaN needs, so the fault stays as short as the others
        base = s.scenario({"plant_node.fallback_command": "zero",
                           "duration": min(float(settings.duration), NAN_RUN_DURATION)})
        nan_step = round(NAN_AT * base.rate_hz)
        steps = base.steps
        sc = base.with_overrides({"controller_node.test_nan_command_step": nan_step})
        run = s.run_graph(sc, Watch(s), record=True)
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, steps))
        states = state_by_step(contents)
        flagged = sorted(k - 1 for k, m in states.items() if m.command_fallback)
        after = states.get(nan_step + 1)
        s.check(f"the plant applies the fallback (0 V) for step {nan_step} only",
                flagged == [nan_step] and after is not None and after.applied_command == 0.0,
                f"fallback steps {flagged}, applied at step {nan_step}: "
                f"{after.applied_command if after is not None else 'no state'}")
        summary = run.summary
        s.figure("rejected", summary.get("rejected_commands"))
        verdict = run.result.verdict if run.result is not None else {}
        s.value(nan_step=nan_step, fallback_steps=flagged, rejected=summary.get("rejected_commands"),
                strict_exit=run.exit_code(PLANT_NODE), strict_valid=verdict.get("valid"))
        code = run.exit_code(PLANT_NODE)
        s.figure("exit", f"plant_node {code} (strict), " + ("GraphRunError" if run.error else "success"))
        s.figure("verdict", verdict_text(verdict))
        s.check("the run is invalid by default (max_fallback_steps 0), exit non-zero",
                bool(verdict) and not verdict["valid"] and run.error is not None and code not in (0, None),
                f"{verdict_text(verdict)}, plant exit {code}")
        check_bag_verdict(s, contents, "fallback")
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        allowed = sc.with_overrides({"plant_node.verdict.max_fallback_steps": 1})
        run2 = s.run_graph(replace(allowed, name=allowed.name + "_allowed"), Watch(s), record=False,
                           tag="_allowed")
        verdict2 = run2.result.verdict if run2.result is not None else {}
        code2 = run2.exit_code(PLANT_NODE)
        s.figure("allowed", f"max_fallback_steps 1: {verdict_text(verdict2)}, plant exit {code2}")
        s.value(allowed_exit=code2, allowed_valid=verdict2.get("valid"))
        s.check("valid when the scenario allows one fallback step (max_fallback_steps 1)",
                run2.error is None and verdict2.get("valid") is True and code2 == 0
                and run2.summary.get("fallback_steps") == 1,
                run2.first_line
                or f"{verdict_text(verdict2)}, fallback steps {run2.summary.get('fallback_steps')}")
        s.row.did = (f"NaN for step {nan_step}: rejected, 0 V for that step; strict run "
                     f"{'invalid' if not verdict.get('valid') else 'VALID'} (exit {code}), "
                     f"allowed run {'valid' if verdict2.get('valid') else 'INVALID'} (exit {code2})")
    return s.row


NAN_COMMAND = Fault(
    "nan_command", "NaN command injected",
    "the plant applies the fallback for that step; the run is invalid unless the scenario allows it "
    "(verdict.max_fallback_steps)",
    "controller_node test_nan_command_step 300, lockstep 1 kHz for 0.6 s, recorded; again with "
    "plant_node.verdict.max_fallback_steps 1", fault_nan_command)

MODULE_FAULTS = (NAN_COMMAND,)  # in the matrix's order
