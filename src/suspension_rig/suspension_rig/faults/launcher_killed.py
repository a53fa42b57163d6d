"""The launcher killed with SIGKILL (its nodes stop on their own) or SIGTERM (an orderly stop)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time

from rig_runtime.rig_topics import PLANT_STATE
from suspension_rig.faults.bag_reading import contiguous_from_zero, read_bag, samples_figure
from suspension_rig.faults.processes import rig_cli, ros_environment, stop_process
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import (
    GRAPH_NODES,
    KILL_AT,
    ORDERLY_STOP_WITHIN,
    SUBPROCESS_TIMEOUT,
    Fault,
    FaultSettings,
)
from suspension_rig.faults.shared_checks import check_bag_verdict


def _launcher_killed(settings: FaultSettings, fault: Fault, sig: int) -> FaultRow:
    with Session(fault, settings) as s:
        sc = s.scenario()
        steps = sc.steps
        domain_id = s.concrete_domain()
        scenario_file = s.scenario_file(sc)
        record = s.dir / "record"
        stderr_path = s.dir / "launcher.stderr"
        argv = rig_cli("graph", "run", str(scenario_file), "--domain-id", str(domain_id), "--record",
                        str(record), "--log-dir", str(s.dir / "logs"))
        launcher = s.start_process("launcher", argv, ros_environment(domain_id, s.dir / "ros_log"),
                                   stderr_path, watchdog=False)
        watch = Watch(s, echo=False)
        offset, partial, killed_at = 0, "", None
        give_up = time.monotonic() + SUBPROCESS_TIMEOUT
        while launcher.poll() is None and time.monotonic() < give_up:
            with stderr_path.open(errors="replace") as stream:
                stream.seek(offset)
                chunk = stream.read()
                offset = stream.tell()
            lines = (partial + chunk).split("\n")
            partial = lines.pop()
            for line in lines:
                watch(line.strip())
            if watch.t is not None and watch.t >= KILL_AT and all(n in watch.pids for n in GRAPH_NODES):
                os.kill(launcher.pid, sig)
                killed_at = time.monotonic()
                watch.killed["launcher"] = (time.time(), watch.t)
                s.say(f"injected: {signal.Signals(sig).name} to the launcher (pid {launcher.pid}) at "
                      f"t = {watch.t} s")
                break
            time.sleep(0.02)
        if killed_at is None:
            s.check("fault injected: the launcher killed mid-run", False,
                    f"the launcher exited ({launcher.poll()}) or never got past t = {watch.t}")
            stop_process(launcher)
            return s.row
        s.figure("killed at t", f"{watch.t:.3f} s")
        gone_after: dict[str, float] = {}
        deadline = killed_at + 10.0
        while len(gone_after) < len(GRAPH_NODES) and time.monotonic() < deadline:
            for node in GRAPH_NODES:
                if node not in gone_after and not s.running([node]):
                    gone_after[node] = time.monotonic() - killed_at
            time.sleep(0.01)
        try:
            code = launcher.wait(timeout=30)
        except subprocess.TimeoutExpired:
            code = stop_process(launcher)
        slowest = max(gone_after.values()) if len(gone_after) == len(GRAPH_NODES) else math.inf
        s.figure("nodes gone after", ", ".join(f"{n} {gone_after.get(n, math.inf):.2f} s"
                                               for n in GRAPH_NODES))
        # SIGKILL: the orphans must stop on their own within 2 s. SIGTERM: the launcher lives on
        # to stop them in order (recorder last, each flushing what its readers have not acked)
        bound = settings.orphans_gone_within if sig == signal.SIGKILL else ORDERLY_STOP_WITHIN
        s.check(f"all its nodes gone within {bound:g} s (by pid)", slowest <= bound,
                f"slowest {slowest:.2f} s; " + ", ".join(f"{n} {gone_after.get(n, math.inf):.2f} s"
                                                         for n in GRAPH_NODES))
        s.figure("exit", f"launcher {code}")
        s.value(gone_after=gone_after, launcher_exit=code)
        if sig != signal.SIGKILL:
            s.check("the launcher exits non-zero", code not in (0, None), f"exit {code}")
        bags = sorted(p.parent for p in record.rglob("*.mcap"))
        bag = bags[0] if bags else record
        contents = read_bag(bag)
        s.figure("samples", samples_figure(contents, steps))
        complete, last = contiguous_from_zero(contents.steps(PLANT_STATE))
        s.value(metadata_present=contents.metadata_present, bag_readable=contents.readable,
                bag_last_state=last, bag_states_contiguous=complete)
        s.check("the recorder finalised the bag: metadata.yaml present, rosbags reads it",
                contents.metadata_present and contents.readable and complete and last >= 0,
                (contents.error or "")
                + f" metadata.yaml {'present' if contents.metadata_present else 'missing'}"
                f", {PLANT_STATE} 0..{last}, contiguous {complete}")
        if sig != signal.SIGKILL:
            check_bag_verdict(s, contents, "interrupted")
        else:
            s.figure("verdict in bag",
                     contents.custom_data.get("rig.verdict", "none (the launcher was gone)"))
        tail = [line for line in stderr_path.read_text(errors="replace").splitlines() if line.strip()]
        s.row.did = (f"launcher {signal.Signals(sig).name} at t = {watch.t:.3f} s; nodes gone after "
                     f"{slowest:.2f} s at most; bag "
                     f"{'finalised' if contents.metadata_present else 'NOT finalised'} "
                     f"(state 0..{last}); launcher exit {code}" + (f", said '{tail[-1].strip()[:100]}'"
                                                                  if tail and sig != signal.SIGKILL else ""))
    return s.row


def fault_launcher_sigkill(settings: FaultSettings) -> FaultRow:
    return _launcher_killed(settings, LAUNCHER_SIGKILL, signal.SIGKILL)


def fault_launcher_sigterm(settings: FaultSettings) -> FaultRow:
    return _launcher_killed(settings, LAUNCHER_SIGTERM, signal.SIGTERM)


LAUNCHER_SIGKILL = Fault(
    "launcher_sigkill", "launcher killed with SIGKILL",
    "every node gone within 2 s, the recorder finalises the bag",
    "`rig graph run --record` as a subprocess; SIGKILL at t >= 0.51 s; node pids polled; bag read "
    "with rosbags", fault_launcher_sigkill)


LAUNCHER_SIGTERM = Fault(
    "launcher_sigterm", "launcher killed with SIGTERM",
    "the rig stopped in order (recorder last) within 10 s, the bag finalised with an invalid verdict, "
    "launcher exit non-zero",
    "`rig graph run --record` as a subprocess; SIGTERM at t >= 0.51 s; node pids polled; bag read "
    "with rosbags", fault_launcher_sigterm)

MODULE_FAULTS = (LAUNCHER_SIGKILL, LAUNCHER_SIGTERM)  # in the matrix's order
