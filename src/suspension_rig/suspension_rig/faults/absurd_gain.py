"""Absurd gains through the parameter service: refused at set time, the value unchanged."""

from __future__ import annotations

import subprocess
import time

import yaml

from suspension_rig.faults.processes import (
    first_log,
    probe_command,
    probe_report,
    ros_environment,
    stop_process,
)
from suspension_rig.faults.rows import FaultRow
from suspension_rig.faults.session import Session
from suspension_rig.faults.settings import ABSURD_GAINS, SUBPROCESS_TIMEOUT, Fault, FaultSettings
from suspension_rig.scenario import CONTROLLER_NODE


def fault_absurd_gain(settings: FaultSettings) -> FaultRow:
    with Session(ABSURD_GAIN, settings) as s:
        domain = s.concrete_domain()
        env = ros_environment(domain, s.dir / "logs")
        # the controller alone (no plant: it answers nothing), with the fault's gains, so the
        # parameter service is the only thing exercised; it starts at once (no readers awaited)
        sc = s.scenario()
        params = {CONTROLLER_NODE: {"ros__parameters": {**sc.effective(CONTROLLER_NODE),
                                                        "startup_subscribers": 0, "startup_observers": 0,
                                                        "startup_sample_readers": 0}}}
        params_file = s.dir / "controller.yaml"
        params_file.write_text(yaml.safe_dump(params, sort_keys=False))
        controller = s.start_process(CONTROLLER_NODE, s.node_command(CONTROLLER_NODE, params_file), env,
                                     s.log(CONTROLLER_NODE))
        law = str(sc.effective(CONTROLLER_NODE)["controller"])
        # its services answer once it spins: after its set-up, which logs the law it runs
        ready = time.monotonic() + SUBPROCESS_TIMEOUT
        while (first_log(s.log(CONTROLLER_NODE), "law_kernel") is None and controller.poll() is None
               and time.monotonic() < ready):
            time.sleep(0.1)
        assignments = [f"{n}={v!r}" for n, v in ABSURD_GAINS] + [
            f"controller={ABSURD_GAINS[1][0].split('.')[0]}", f"{law}.c1=60.0"]
        try:
            probe_run = subprocess.run(probe_command("set-parameters", f"/{CONTROLLER_NODE}", *assignments),
                                       capture_output=True, text=True, env=env, timeout=SUBPROCESS_TIMEOUT)
            probe = probe_report(probe_run.stdout)
        finally:
            code = stop_process(controller)
        results = {r["name"]: r for r in probe.get("results") or []}
        s.value(results=results, controller_exit=code)
        s.check("the parameter client got an answer for every change",
                len(results) == len(assignments) and not probe.get("error"),
                probe.get("error") or f"{len(results)} of {len(assignments)} answers")
        for name, value in ABSURD_GAINS:
            r = results.get(name, {})
            s.check(f"{name}={value:g} refused at set time with the reason, value unchanged",
                    r.get("successful") is False and "must be <=" in str(r.get("reason"))
                    and r.get("after") != value,
                    f"successful {r.get('successful')}, reason {r.get('reason')!r}, "
                    f"value after {r.get('after')!r}")
        s.figure("refused", "; ".join(f"{n}: {results.get(n, {}).get('reason', 'no answer')}"
                                      for n, _v in ABSURD_GAINS[:1]))
        switch = results.get("controller", {})
        s.check("a switch to a law whose stored gains are its own is accepted",
                switch.get("successful") is True, f"{switch}")
        valid = results.get(f"{law}.c1", {})
        s.check("a gain within its bound is accepted", valid.get("successful") is True
                and valid.get("after") == 60.0, f"{valid}")
        answers = ", ".join(f"{n} {'accepted' if r['successful'] else 'refused'}" for n, r in results.items())
        s.row.did = f"{len(results)} parameter changes through the controller's service: {answers}"
    return s.row


ABSURD_GAIN = Fault(
    "absurd_gain", "absurd gains through the parameter service",
    "a gain beyond its bound (1e308) is refused at set time with the reason and the value unchanged; "
    "gains within bounds and switches are accepted",
    "controller_node alone; a separate rclpy process calls set_parameters for ii.p1, backstepping.c1, "
    "adaptive_backstepping.adaptation_gain, a switch and a gain within its bound (ii.c1 60)",
    fault_absurd_gain)

MODULE_FAULTS = (ABSURD_GAIN,)  # in the matrix's order
