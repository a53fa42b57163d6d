"""A second commander or a second road publishing mid-run: none of it reaches the integrator."""

from __future__ import annotations

import subprocess
from typing import Any, Sequence

from rig_runtime.rig_topics import CONTROLLER_COMMAND, PLANT_STATE, ROAD, RUN_VERDICT
from suspension_rig.faults.bag_reading import physical_state, read_bag, samples_figure
from suspension_rig.faults.processes import probe_command, probe_report, ros_environment, stop_process
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import GraphRun, Session, Watch
from suspension_rig.faults.settings import (
    INTRUDER_AT,
    INTRUDER_ROAD_VALUES,
    INTRUDER_RUN_DURATION,
    INTRUDER_VALUES,
    Fault,
    FaultSettings,
)
from suspension_rig.faults.shared_checks import check_bag_verdict, state_by_step, verdict_text
from suspension_rig.scenario import PLANT_NODE, Scenario


def _run_with_intruder(s: Session, sc: Scenario, topic: str,
                       values: Sequence[float]) -> tuple[GraphRun, int]:
    """Run ``sc`` recorded while an outside process publishes ``values`` on ``topic`` from
    ``INTRUDER_AT``; the run and how many messages it sent (after checking that it did, mid-run,
    with the run's run_id)."""
    domain = s.concrete_domain()
    env = ros_environment(domain, s.dir / "logs_probe")
    log = s.dir / "logs_probe" / "intruder.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    # an outsider: its own process, only DDS shared; it listens (passive, as the launcher's
    # probe allows) until told to publish
    with log.open("w") as stream:
        intruder = subprocess.Popen(
            probe_command("commander", "--topic", topic, "--values", ",".join(repr(v) for v in values)),
            stdin=subprocess.PIPE, stdout=stream, stderr=subprocess.STDOUT, env=env, text=True,
            start_new_session=True)
    s.track("intruder", intruder.pid)
    go: dict[str, Any] = {}

    def start_publishing(w: Watch) -> None:
        go["t"] = w.t
        assert intruder.stdin is not None
        intruder.stdin.write("go\n")
        intruder.stdin.flush()
        s.say(f"injected: the intruder publishes on {topic} from t = {w.t} s")

    watch = Watch(s)
    watch.when(lambda w: w.t is not None and w.t >= INTRUDER_AT, start_publishing)
    run = s.run_graph(sc, watch, record=True, domain_id=domain)
    assert intruder.stdin is not None
    intruder.stdin.close()  # the run is over: it stops and reports
    try:
        intruder.wait(timeout=20.0)
    except subprocess.TimeoutExpired:
        stop_process(intruder)
    probe = probe_report(log.read_text(errors="replace"))
    sent = int(probe.get("sent") or 0)
    s.figure("intruder", f"started at t {go.get('t')} s, sent {sent} messages for steps "
                         f"{probe.get('first_step')}..{probe.get('last_step')} with run_id of the run "
                         f"{probe.get('run_id') == run.summary.get('run_id')}")
    s.check(f"fault injected: a second process published on {topic} with this run's id mid-run",
            sent > 0 and go.get("t") is not None and probe.get("run_id") == run.summary.get("run_id"),
            f"sent {sent}, run id {probe.get('run_id')!r} vs {run.summary.get('run_id')!r}, "
            f"go at {go.get('t')}")
    s.value(sent=sent)
    return run, sent


def _check_intrusion_verdict(s: Session, run: GraphRun, topic: str, counter: str) -> int:
    """The run is invalid naming the second publisher on ``topic``, exit 5, its messages counted
    (``counter`` in the summary), the bag's metadata says so; returns that count."""
    summary = run.summary
    verdict = run.result.verdict if run.result is not None else {}
    reasons = " ".join(verdict.get("reasons") or [])
    code = run.exit_code(PLANT_NODE)
    refused = int(summary.get(counter) or 0)
    s.value(refused=refused, plant_exit=code, valid=verdict.get("valid"))
    s.figure("verdict", verdict_text(verdict))
    s.figure("exit", f"plant_node {code}, launcher " + ("GraphRunError" if run.error else "success"))
    s.figure("refused", f"{refused} messages counted and never applied")
    s.check("the run is invalid, naming the second publisher, exit 5 (foreign traffic)",
            bool(verdict) and not verdict.get("valid") and f"second publisher on {topic}" in reasons
            and code == 5 and run.error is not None,
            f"{verdict_text(verdict)}, plant exit {code}")
    s.check("its messages are counted", refused > 0, f"{counter} {refused}")
    return refused


def fault_second_commander(settings: FaultSettings) -> FaultRow:
    with Session(SECOND_COMMANDER, settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "zero",
                         "duration": max(float(settings.duration), INTRUDER_RUN_DURATION)})
        run, sent = _run_with_intruder(s, sc, CONTROLLER_COMMAND, INTRUDER_VALUES)
        refused = _check_intrusion_verdict(s, run, CONTROLLER_COMMAND, "foreign_commands")
        code = run.exit_code(PLANT_NODE)
        verdict = run.result.verdict if run.result is not None else {}
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, sc.steps))
        check_bag_verdict(s, contents, f"a second publisher on {CONTROLLER_COMMAND}")
        states = state_by_step(contents)
        own: dict[int, float] = {}
        for m in contents.messages.get(CONTROLLER_COMMAND, []):
            if m.controller != "evil":
                own.setdefault(int(m.state_step), float(m.voltage))
        delay = int(sc.effective(PLANT_NODE)["command_delay_steps"])
        limit = float(sc.effective(PLANT_NODE)["command_limit"])
        cut = [k for k, m in sorted(states.items()) if m.controller_cut_off]
        first_cut = cut[0] if cut else None
        wrong = []
        for k, m in sorted(states.items()):
            if k == 0:
                continue
            # state k shows the decision for step j (lockstep, same period, the extra delay): the
            # controller's command before the cut-off, 0 V from it; the cut-off came at step F - 1
            # (a message out of sequence) or F (the graph), F the first state that says so
            j = k - 1 - delay
            mine = max(-limit, min(limit, own[j])) if j in own else 0.0
            if first_cut is None or j < first_cut - 1:
                allowed = {mine}
            elif j == first_cut - 1:
                allowed = {mine, 0.0}
            else:
                allowed = {0.0}
            if m.applied_command not in allowed:
                wrong.append((k, m.applied_command))
        s.value(first_cut_state=first_cut, wrong_states=len(wrong))
        s.figure("cut off", "never" if first_cut is None
                 else f"safe 0 V from state {first_cut} of {sc.steps}")
        s.check("none of its commands reached the integrator: every applied command is the controller's, "
                "then the safe 0 V", bool(states) and first_cut is not None and not wrong,
                f"{len(wrong)} states with another command, first {wrong[:3]}" if wrong
                else f"first cut-off state {first_cut}")
        after = sorted(k for k in own if first_cut is not None and k >= first_cut + 1)
        s.check("the controller stops publishing once cut off", first_cut is not None and not after,
                f"controller commands for states {after[:3]}..{after[-3:]} ({len(after)}) after the cut-off"
                if after else "none after the cut-off")
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        s.row.did = (f"an outside process sent {sent} absurd commands with the run's run_id from t >= "
                     f"{INTRUDER_AT:g} s: {refused} refused, 0 V from state {first_cut}; run "
                     f"{'VALID' if verdict.get('valid') else 'invalid'} (exit {code})")
    return s.row


def fault_second_road(settings: FaultSettings) -> FaultRow:
    with Session(SECOND_ROAD, settings) as s:
        sc = s.scenario({"plant_node.fallback_command": "zero",
                         "duration": max(float(settings.duration), INTRUDER_RUN_DURATION)})
        run, sent = _run_with_intruder(s, sc, ROAD, INTRUDER_ROAD_VALUES)
        refused = _check_intrusion_verdict(s, run, ROAD, "foreign_road_samples")
        contents = read_bag(s.bag())
        s.figure("samples", samples_figure(contents, sc.steps))
        check_bag_verdict(s, contents, f"a second publisher on {ROAD}")
        states = state_by_step(contents)
        heights = [(k, m.road_height) for k, m in sorted(states.items())]
        foreign = [(k, h) for k, h in heights if h in INTRUDER_ROAD_VALUES]
        s.check("none of its samples reached the integrator (no state on its heights)",
                bool(heights) and not foreign, f"{len(foreign)} states on its heights, first {foreign[:3]}")
        cut_at = run.summary.get("road_cut_off_at")
        held = sorted({h for k, h in heights if cut_at is not None and k > int(cut_at) + 1})
        s.value(road_cut_off_at=cut_at, held_heights=len(held))
        s.figure("road held", f"from step {cut_at}: {len(held)} height(s) after it {held[:3]}")
        s.check("the plant holds the road from the cut-off to the end (one height)",
                cut_at is not None and len(held) == 1, f"cut off at {cut_at}, heights after it {held[:5]}")
        ok, text = physical_state(list(states.values()))
        s.check("the state stays physical", ok, text)
        s.row.did = (f"an outside process sent {sent} road samples of "
                     f"{', '.join(map(str, INTRUDER_ROAD_VALUES))} m with the run's run_id: "
                     f"{refused} refused; run "
                     f"{'VALID' if run.summary.get('verdict', {}).get('valid') else 'invalid'} "
                     f"(exit {run.exit_code(PLANT_NODE)})")
    return s.row


SECOND_COMMANDER = Fault(
    "second_commander", "a second commander publishes mid-run",
    "none of its commands reaches the integrator (the plant latches 0 V once a second publisher "
    "appears), they are counted, the controller stops sending, the run is INVALID with the reason "
    f"(metadata, {RUN_VERDICT}, exit 5)",
    f"lockstep 1 kHz for 3 s, recorded; a separate rclpy process reads the run_id from {PLANT_STATE} and "
    "from t >= 0.3 s publishes ValveCommand controller='evil' (1e30, -1e30, 1e308, -5 V); every "
    "applied command in the bag (rosbags) checked against the controller's own",
    fault_second_commander)


SECOND_ROAD = Fault(
    "second_road", "a second road publishes mid-run",
    "none of its samples reaches the integrator (the plant holds the road once a second publisher "
    f"appears), they are counted, the run is INVALID with the reason (metadata, {RUN_VERDICT}, exit 5)",
    "lockstep 1 kHz for 3 s, recorded; a separate rclpy process publishes RoadSample heights of "
    "+-0.5 m for the newest state from t >= 0.3 s; the bag's states read with rosbags",
    fault_second_road)

MODULE_FAULTS = (SECOND_COMMANDER, SECOND_ROAD)  # in the matrix's order
