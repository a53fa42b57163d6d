"""`rig check-controller`: is the controller on this domain fit for the rig? (docs/controller_contract.md)

    rig check-controller --domain-id 42                     every rule, PASS/FAIL, exit 0 if all pass
    rig check-controller --domain-id 42 --reference passive   and its fidelity against the passive law
    rig check-controller --domain-id 42 --no-baseline       without the rig's own controller alongside

The controller is started by you, on the domain, before the check (any node answering
/plant/state on /controller/command). The check runs the paper bump in lockstep (its own plant,
one state at a time, one state left out) and then in realtime at 1 kHz (the rig's road and
plant, pipelined with d = 1), and prints one line per rule, the command latency and late share
next to the rig's own controller_node in the same conditions, and the fidelity against
``--reference``. Exit 0 only when every rule passes; 1 when one fails or could not be judged.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

from suspension_rig.errors import RigError


def _say(quiet: bool) -> Any:
    if quiet:
        return lambda _message: None
    return lambda message: print(f"  {message}", file=sys.stderr, flush=True)


def _ms(value: Any) -> str:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return "n/a"
    return f"{1e3 * v:.3f} ms" if math.isfinite(v) else "n/a"


def _latency_rows(external: Any, external_summary: dict[str, Any], baseline: dict[str, Any] | None,
                  baseline_law: str) -> list[str]:
    def plant_row(name: str, s: dict[str, Any]) -> str:
        steps = s.get("step") or 0
        late = s.get("late_commands")
        share = f"{100.0 * late / steps:.2f} %" if steps and late is not None else "n/a"
        return (f"  {name:32s} p50 {_ms(s.get('command_latency_p50'))}, "
                f"p99 {_ms(s.get('command_latency_p99'))}, "
                f"max {_ms(s.get('command_latency_max'))}; plant's late share {share}")

    rows = ["command latency (the plant's: state sent -> its command received):",
            plant_row("external controller", external_summary)]
    if baseline is not None:
        rows.append(plant_row(f"rig controller_node ({baseline_law})", baseline))
    rows.append(f"  {'external, by arrival (the check)':32s} p50 {_ms(external.p50)}, "
                f"p99 {_ms(external.p99)}, "
                f"max {_ms(external.max)}; late share {100.0 * external.late_share:.2f} % "
                f"({external.late} of {external.samples})")
    return rows


def cmd_check_controller(args: argparse.Namespace) -> int:
    from rig_runtime.controller_contract import CONTRACT_VERSION
    from suspension_rig import controller_check as check
    from suspension_rig.controller_rules import check_all, fidelity, latency

    if not 0.2 <= args.duration <= 60.0:
        raise RigError(f"--duration must be in 0.2..60 s, got {args.duration:g}")
    if not 0.0 <= args.max_late_share <= 1.0:
        raise RigError(f"--max-late-share must be in 0..1, got {args.max_late_share:g}")
    if args.reference is not None:
        from suspension_controllers.registry import CONTROLLERS

        if args.reference not in CONTROLLERS:
            known = ", ".join(sorted(CONTROLLERS))
            raise RigError(f"--reference {args.reference}: unknown law; known: {known}")
    domain_id = args.domain_id
    if domain_id == "auto":
        raise RigError("--domain-id auto: the check runs against the controller on its own domain; give it")
    if domain_id is None:
        from rig_runtime.ros_environment import environment_domain_id

        try:
            domain_id = environment_domain_id()
        except ValueError as exc:
            raise RigError(str(exc)) from None
    say = _say(args.quiet)
    with tempfile.TemporaryDirectory(prefix="rig-check-controller-") as scratch:
        # the runs' node logs: kept in --log-dir when given, else gone with the check
        log_dir = Path(args.log_dir) if args.log_dir else Path(scratch)
        check.start_ros(domain_id)
        try:
            lockstep = check.run_lockstep(args.duration, args.startup_timeout, say)
            identity = check.controller_identity()
            realtime = check.run_realtime(domain_id, args.duration, args.startup_timeout, say, log_dir)
        except check.CheckError as exc:
            raise RigError(str(exc)) from None
        finally:
            check.stop_ros()
        baseline_law = args.reference or "passive"
        baseline = None if args.no_baseline else check.run_baseline(args.duration, baseline_law, say, log_dir)

    names = sorted({c.controller for p in (lockstep.phase, realtime.phase) for c in p.commands})
    nodes = ", ".join(f"{n} (declares contract version {v!r})" if v else f"{n} (declares no version)"
                      for n, v in identity) or "none found"
    print(f"rig check-controller: contract version {CONTRACT_VERSION}, ROS_DOMAIN_ID {domain_id}")
    print(f"controller: node {nodes}; controller field {', '.join(repr(n) for n in names) or 'none'}")
    for record in (lockstep, realtime):
        p = record.phase
        print(f"{p.name}: run {p.run_id}, {len(p.states)} states at {p.rate_hz:g} Hz "
              f"(d = {p.pipeline_steps}), "
              f"{len(p.commands)} commands" + (f"; {record.note}" if record.note else ""))
    results = check_all((lockstep.phase, realtime.phase), args.max_late_share)
    for r in results:
        print(r.line())
    for row in _latency_rows(latency(realtime.phase), realtime.summary, baseline, baseline_law):
        print(row)
    if args.reference:
        for record in (lockstep, realtime):
            ref = check.reference_acceleration(args.reference, record.phase, args.duration)
            print(f"fidelity ({record.phase.name}): body acceleration RMS error / RMS of {args.reference}'s "
                  f"offline run = {fidelity(record.body_acceleration, ref):.3g}")
    failed = [r for r in results if r.verdict != "PASS"]
    print(f"{len(results) - len(failed)} of {len(results)} rules pass"
          + (f"; failing: {', '.join(r.rule for r in failed)}" if failed else ""))
    return 1 if failed else 0


def register(subparsers: Any) -> None:
    from suspension_rig.cli.graph import _domain_id

    parser = subparsers.add_parser(
        "check-controller", help="check the controller on a domain against the controller contract",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--domain-id", type=_domain_id, default=None,
                        help="the controller's ROS_DOMAIN_ID, 0-232 (default: $ROS_DOMAIN_ID or 0)")
    parser.add_argument("--duration", type=float, default=1.0,
                        help="sim time of each run [s] (the paper bump is at 0.5-0.75 s; default 1.0)")
    parser.add_argument("--reference", metavar="LAW", default=None,
                        help="also the fidelity against this law's offline run (and the baseline runs it)")
    parser.add_argument("--max-late-share", type=float, default=0.02,
                        help="deadline rule: the share of realtime commands allowed later than the "
                             "deadline (default 0.02)")
    parser.add_argument("--startup-timeout", type=float, default=30.0,
                        help="wall time to wait for the controller to appear [s]")
    parser.add_argument("--no-baseline", action="store_true",
                        help="skip the realtime run with the rig's own controller_node")
    parser.add_argument("--log-dir", metavar="DIR",
                        help="keep the realtime runs' node logs in DIR/realtime and DIR/baseline")
    parser.add_argument("--quiet", action="store_true", help="only the result lines")
    parser.set_defaults(func=cmd_check_controller)
