"""Checks more than one fault makes: the injection happened, the bag is complete, its verdict."""

from __future__ import annotations

import json
from typing import Any, Mapping

from rig_runtime.rig_topics import PLANT_STATE
from suspension_rig.faults.bag_reading import BagContents, contiguous_from_zero
from suspension_rig.faults.session import GraphRun, Session, Watch


def verdict_text(verdict: Mapping[str, Any]) -> str:
    """``invalid (first reason, shortened; +N more)``."""
    if not verdict:
        return "none"
    reasons = list(verdict.get("reasons") or [])
    text = "valid" if verdict.get("valid") else "invalid"
    if reasons:
        first = reasons[0] if len(reasons[0]) <= 110 else reasons[0][:107] + "..."
        text += f" ({first}" + (f"; +{len(reasons) - 1} more" if len(reasons) > 1 else "") + ")"
    return text


def plant_verdict(run: GraphRun) -> dict[str, Any]:
    return dict(run.summary.get("verdict") or {})


def check_injected(s: Session, watch: Watch, victim: str, start: float, end: float) -> bool:
    hit = watch.killed.get(victim)
    t = hit[1] if hit else None
    s.value(kill_t=t)
    s.figure("killed at t", "never" if t is None else f"{t:.3f} s")
    return s.check(f"fault injected: {victim} killed at {start:g} <= t < {end:g} s",
                   t is not None and start <= t < end,
                   "never killed (the plant's progress did not reach the kill time)" if t is None
                   else f"killed at t = {t:.3f} s")


def check_bag_complete(s: Session, contents: BagContents, steps: int, what: str = "complete bag") -> None:
    complete, last = contiguous_from_zero(contents.steps(PLANT_STATE))
    s.value(bag_readable=contents.readable, bag_last_state=last, bag_states_contiguous=complete)
    s.check(f"{what}: rosbags reads every message, {PLANT_STATE} steps 0..{steps}",
            contents.readable and complete and last == steps,
            contents.error if not contents.readable else
            f"{PLANT_STATE} steps 0..{last}, contiguous {complete}")


def check_bag_verdict(s: Session, contents: BagContents, needle: str = "") -> None:
    verdict = contents.custom_data.get("rig.verdict", "")
    reasons = contents.custom_data.get("rig.verdict_reasons", "")
    try:
        count = len(json.loads(reasons)) if reasons else 0
    except json.JSONDecodeError:
        count = -1
    s.figure("verdict in bag", f"{verdict or 'none'} ({count} reasons)" if verdict else "none")
    s.value(bag_verdict=verdict, bag_verdict_reasons=reasons)
    s.check("the bag's metadata says invalid" + (f" ({needle})" if needle else ""),
            verdict == "invalid" and needle.lower() in reasons.lower(),
            f"rig.verdict {verdict or 'missing'}, reasons {reasons or 'missing'}")


def state_by_step(contents: BagContents) -> dict[int, Any]:
    return {int(m.step): m for m in contents.messages.get(PLANT_STATE, [])}


