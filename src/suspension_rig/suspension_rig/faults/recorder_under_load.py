"""A tuned realtime recorded run beside a busy loop: the bag holds what was sent, or says not."""

from __future__ import annotations

import os
import sys

from suspension_rig.faults.bag_reading import BagContents, read_bag, samples_figure
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import GraphRun, Session, Watch
from suspension_rig.faults.settings import TOPIC_LABELS, VERDICT_TOPIC, Fault, FaultSettings
from suspension_rig.faults.shared_checks import verdict_text

# the tuned realtime run of the probe that lost a bag's tail: every other criterion relaxed, so
# that only the bag can make it invalid
LOADED_REALTIME_OVERRIDES = {"plant_node.verdict.max_late_share": 1.0, "plant_node.trip.late_share": 1.0,
                             "plant_node.verdict.max_fallback_steps": 100000, "plant_node.road_timeout": 10.0}
BUSY_LOOP = "while True: pass"  # one CPU's worth of load beside the rig (killed by pid at the end)


def _sent_vs_recorded(run: GraphRun, contents: BagContents
                      ) -> tuple[dict[str, tuple[int, int]], list[str]]:
    """topic -> (sent, in the bag by rosbags), and the topics the bag holds fewer of."""
    from suspension_rig.recorder_stop import sent_by_nodes

    sent = sent_by_nodes(run.result) if run.result is not None else {}
    pairs = {topic: (entry.count, contents.count(topic)) for topic, entry in sorted(sent.items())}
    return pairs, [topic for topic, (n, held) in pairs.items() if held < n]


def fault_recorder_under_load(settings: FaultSettings) -> FaultRow:
    with Session(RECORDER_UNDER_LOAD, settings) as s:
        sc = s.scenario(LOADED_REALTIME_OVERRIDES, mode="realtime")
        busy = s.start_process("busy_loop", [sys.executable, "-c", BUSY_LOOP], os.environ,
                               s.dir / "busy_loop.log", watchdog=False)
        try:
            run = s.run_graph(sc, Watch(s), record=True, process_tuning="realtime")
            loaded = busy.poll() is None
        finally:
            busy.kill()
            busy.wait()
        s.check("fault injected: a busy loop ran beside the whole run", loaded,
                f"busy loop exit {busy.returncode}")
        contents = read_bag(s.bag())
        pairs, short = _sent_vs_recorded(run, contents)
        verdict = run.result.verdict if run.result is not None else {}
        s.figure("samples", samples_figure(contents, sc.steps))
        s.figure("sent/in bag", ", ".join(f"{TOPIC_LABELS.get(t, t)} {n}/{h}" for t, (n, h) in pairs.items()))
        s.figure("verdict", verdict_text(verdict))
        s.value(sent_and_recorded=pairs, short_topics=short, valid=verdict.get("valid"))
        reasons = " ".join(verdict.get("reasons") or [])
        s.check("the publishers said what they sent", bool(pairs) and "/plant/state" in pairs,
                f"{len(pairs)} topics counted")
        if short:
            s.check("the bag lacks messages and the run is invalid, naming each topic",
                    bool(verdict) and not verdict["valid"] and all(t in reasons for t in short),
                    f"short: {', '.join(short)}; {verdict_text(verdict)}")
        else:
            s.check("the bag (rosbags) holds every message the publishers sent", contents.readable,
                    contents.error or "every topic complete")
        bag_verdict = contents.custom_data.get("rig.verdict", "")
        said_valid = bool(verdict.get("valid"))
        recorded = contents.messages.get(VERDICT_TOPIC, [])
        topic_verdict = bool(recorded[-1].valid) if recorded else None
        s.figure("exit / metadata / /rig/verdict",
                 f"launcher {'success' if run.error is None else 'GraphRunError'}, rig.verdict "
                 f"{bag_verdict or 'none'}, /rig/verdict "
                 f"{'none' if topic_verdict is None else 'valid' if topic_verdict else 'invalid'}")
        # a /rig/verdict missing from the bag is one of the messages the verdict names as missing
        topic_agrees = topic_verdict == said_valid if topic_verdict is not None else VERDICT_TOPIC in short
        s.check("exit code, metadata.yaml and /rig/verdict agree",
                (run.error is None) == said_valid and bag_verdict == ("valid" if said_valid else "invalid")
                and topic_agrees,
                f"launcher {'ok' if run.error is None else 'failed'}, verdict valid {said_valid}, "
                f"rig.verdict {bag_verdict or 'missing'}, /rig/verdict {topic_verdict}")
        s.row.did = (f"tuned realtime {sc.duration:g} s beside a busy loop: "
                     + (f"bag short on {', '.join(short)}: " if short else "bag complete; ")
                     + verdict_text(verdict)[:120])
    return s.row


RECORDER_UNDER_LOAD = Fault(
    "recorder_under_load", "tuned realtime recorded run beside a busy loop",
    "the bag holds every message the publishers sent, or the run is invalid naming the topics and "
    "steps missing; exit code, metadata.yaml and /rig/verdict agree",
    "realtime 1 kHz, --tuning realtime, every other criterion relaxed, recorded, with "
    "`python3 -c 'while True: pass'` running; the publishers' counts against the bag read with rosbags",
    fault_recorder_under_load)

MODULE_FAULTS = (RECORDER_UNDER_LOAD,)  # in the matrix's order
