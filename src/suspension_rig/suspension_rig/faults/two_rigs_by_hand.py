"""Two rigs started by hand on one domain: foreign traffic seen, no success reported."""

from __future__ import annotations

import json
import math
import subprocess
import time

from rig_runtime.run_identity import new_run_id
from suspension_rig.faults.processes import log_lines, ros_environment, stop_process
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session
from suspension_rig.faults.settings import HAND_RIG_TIMEOUT, Fault, FaultSettings
from suspension_rig.faults.shared_checks import verdict_text
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE


def fault_two_rigs_by_hand(settings: FaultSettings) -> FaultRow:
    from suspension_rig.domain_claim import DomainLock, claim_domain
    from suspension_rig.run_plan import with_run_id

    with Session(TWO_RIGS_BY_HAND, settings) as s:
        # the launcher's lock is held by this fault while its hand-started rigs run, so that no
        # launcher starts a third rig there; the rigs themselves bypass every launcher check
        if settings.domain_id == "auto":
            domain_id, lock = claim_domain("auto", lambda _m: None)
        else:
            domain_id, lock = int(settings.domain_id), DomainLock(int(settings.domain_id))
            if not lock.acquire():
                s.check("fault injected: a domain for two rigs", False,
                        f"ROS_DOMAIN_ID {domain_id} is held by a launcher (pid {lock.holder()})")
                return s.row
        s.figure("domain", domain_id)
        try:
            env = ros_environment(domain_id, s.dir / "ros_log")
            procs: dict[str, subprocess.Popen] = {}
            run_ids = {}
            t0 = time.monotonic()
            for rig in ("A", "B"):
                run_ids[rig] = new_run_id()
                sc = with_run_id(s.scenario(tag=f"_{rig}"), run_ids[rig])
                params_file = sc.write_params_file(s.dir / f"rig{rig}.params.yaml")
                for node in (ROAD_NODE, CONTROLLER_NODE, PLANT_NODE):
                    procs[f"{rig} {node}"] = s.start_process(
                        f"{rig} {node}", s.node_command(node, params_file), env,
                        s.dir / f"rig{rig}" / f"{node}.log")
            plants = [f"{rig} {PLANT_NODE}" for rig in run_ids]
            first_exit: dict[str, float] = {}
            give_up = t0 + HAND_RIG_TIMEOUT
            while time.monotonic() < give_up and any(procs[p].poll() is None for p in plants):
                for name, proc in procs.items():
                    if name not in first_exit and proc.poll() is not None:
                        first_exit[name] = time.monotonic() - t0
                time.sleep(0.05)
            codes = {}
            for name, proc in procs.items():
                codes[name] = proc.poll() if proc.poll() is not None else stop_process(proc)
        finally:
            lock.release()
        said_foreign = [n for n in codes if any(
            "foreign traffic" in message for _t, _sev, message in
            log_lines(s.dir / f"rig{n[0]}" / f"{n[2:]}.log"))]
        foreign = [n for n in said_foreign if codes[n] == 5]
        summaries = {}
        for rig in run_ids:
            text = (s.dir / f"rig{rig}" / f"{PLANT_NODE}.log").read_text(errors="replace")
            lines = [line for line in text.splitlines() if line.startswith("RIG summary ")]
            try:
                summaries[rig] = json.loads(lines[-1][len("RIG summary "):]) if lines else {}
            except json.JSONDecodeError:
                summaries[rig] = {}
        valid = [rig for rig, summ in summaries.items() if (summ.get("verdict") or {}).get("valid")]
        s.figure("exit codes", ", ".join(f"{n} {c}" for n, c in codes.items()))
        s.value(exit_codes=codes, foreign=foreign, said_foreign=said_foreign, valid_rigs=valid)
        earliest = min((first_exit[n] for n in foreign if n in first_exit), default=math.nan)
        s.figure("first foreign-traffic exit", f"{earliest:.2f} s after start")
        s.check("a node sees foreign traffic and fails (exit 5)", bool(foreign),
                f"exit 5 with 'foreign traffic': {', '.join(foreign) or 'none'}")
        mislabelled = [f"{n} exit {codes[n]}" for n in said_foreign if codes[n] != 5]
        s.check("every node that saw foreign traffic says so in its exit code (5)", not mislabelled,
                "logged foreign traffic but exited otherwise: " + ", ".join(mislabelled) if mislabelled
                else f"{len(said_foreign)} nodes logged foreign traffic, all exit 5")
        # A rig whose nodes all kept to their own run (its partner's nodes died of the foreign
        # traffic before sending any) may still finish: honest only if none of its nodes met a
        # foreign message and its plant exits 0 with a valid verdict; any other success is a lie.
        dishonest = []
        for rig in run_ids:
            succeeded = codes[f"{rig} {PLANT_NODE}"] == 0 or rig in valid
            touched = [n for n in said_foreign if n.startswith(f"{rig} ")]
            if succeeded and (touched or rig not in valid or codes[f"{rig} {PLANT_NODE}"] != 0):
                why = ", ".join(touched) or "its verdict disagrees"
                dishonest.append(f"rig {rig} reports success though {why}")
        s.check("no rig that met the other's traffic reports success", not dishonest,
                "; ".join(dishonest) if dishonest else
                "plants: " + ", ".join(
                    f"{p} {codes[p]} ({verdict_text(summaries[p[0]].get('verdict') or {})})"
                    for p in plants))
        s.check("at most one rig reports success", len(valid) <= 1,
                f"valid verdicts: {', '.join(valid) or 'none'}")
        s.row.did = (f"two rigs by hand on ROS_DOMAIN_ID {domain_id}: "
                     + ", ".join(f"{n} exit {c}" for n, c in codes.items()))
    return s.row


TWO_RIGS_BY_HAND = Fault(
    "two_rigs_by_hand", "two rigs started by hand on one domain",
    "a node sees foreign traffic and fails (exit 5); no rig that met the other's traffic reports "
    "success (one whose nodes all kept to their own run may finish: its data is its own)",
    "road, controller, plant twice (two run ids) started directly on one domain, no launcher",
    fault_two_rigs_by_hand)

MODULE_FAULTS = (TWO_RIGS_BY_HAND,)  # in the matrix's order
