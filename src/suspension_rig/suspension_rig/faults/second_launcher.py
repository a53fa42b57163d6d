"""A second launcher on a busy domain: refused before it starts anything."""

from __future__ import annotations

import subprocess
import time
from typing import Any

from suspension_rig.faults.processes import STARTED_LINE, rig_cli, ros_environment
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session, Watch
from suspension_rig.faults.settings import SUBPROCESS_TIMEOUT, Fault, FaultSettings
from suspension_rig.faults.shared_checks import verdict_text
from suspension_rig.scenario import PLANT_NODE


def fault_second_launcher(settings: FaultSettings) -> FaultRow:
    with Session(SECOND_LAUNCHER, settings) as s:
        sc = s.scenario()
        scenario_file = s.scenario_file(sc)
        second: dict[str, Any] = {}

        def start_second(w: Watch) -> None:
            # while the first launcher is blocked here its rig stays on the domain: the second
            # launcher's attempt always meets a live rig
            domain_id = w.domain_id
            argv = rig_cli("graph", "run", str(scenario_file), "--domain-id", str(domain_id),
                            "--log-dir", str(s.dir / "logs_second"))
            s.say(f"second launcher on ROS_DOMAIN_ID {domain_id} while the first runs")
            started = time.monotonic()
            done = subprocess.run(argv, capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT,
                                  env=ros_environment(int(domain_id or 0), s.dir / "ros_log"), check=False)
            second.update(code=done.returncode, stderr=done.stderr, stdout=done.stdout,
                          wall=time.monotonic() - started)

        watch = Watch(s)
        watch.when(lambda w: w.domain_id is not None and PLANT_NODE in w.pids and w.t is not None,
                   start_second)
        first = s.run_graph(sc, watch, record=False)
        domain_id = watch.domain_id
        if not second:
            s.check("fault injected: a second launcher while the first runs", False,
                    f"the first run never reached its progress lines: {first.first_line}")
            return s.row
        errors = [line for line in second["stderr"].splitlines() if "error" in line]
        started = [line for line in second["stderr"].splitlines() if STARTED_LINE.search(line)]
        for line in started:  # a launcher that was not refused: its nodes are ours to check
            m = STARTED_LINE.search(line)
            if m:
                s.track(f"second {m.group(1)}", int(m.group(2)))
        s.figure("second launcher", f"exit {second['code']} after {second['wall']:.1f} s")
        s.value(second_exit=second["code"], second_errors=errors, second_started=len(started))
        s.check("the second launcher is refused before starting anything: one error line, non-zero",
                second["code"] != 0 and len(errors) == 1 and "in use" in errors[0] and not started,
                f"exit {second['code']}, error lines {errors}, started {len(started)} nodes")
        s.row.did = f"second launcher: '{errors[0] if errors else second['stderr'].strip()[-200:]}'"
        s.figure("domain", domain_id)
        verdict = first.result.verdict if first.result is not None else {}
        s.figure("first rig", f"{verdict_text(verdict)}, plant exit {first.exit_code(PLANT_NODE)}")
        s.value(first_valid=verdict.get("valid"), first_plant_exit=first.exit_code(PLANT_NODE))
        s.check("the first rig is undisturbed (valid)", first.error is None and verdict.get("valid") is True,
                first.first_line or verdict_text(verdict))
    return s.row


SECOND_LAUNCHER = Fault(
    "second_launcher", "a second launcher on a busy domain",
    "refused before starting anything with one clear line and a non-zero exit; the first rig "
    "is undisturbed",
    "a second `rig graph run` on the first's domain while the first launcher runs",
    fault_second_launcher)

MODULE_FAULTS = (SECOND_LAUNCHER,)  # in the matrix's order
