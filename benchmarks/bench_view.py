"""Benchmark of the Foxglove live view: does a connected viewer slow the rig?

    .venv/bin/python benchmarks/bench_view.py                 # about 3 minutes on 2 cores
    .venv/bin/python benchmarks/bench_view.py --quick         # smoke run
    .venv/bin/python benchmarks/bench_view.py --json bench_view.json

In one run, interleaved (A B A B ...) so a slow phase of the machine hits both conditions:
1. lockstep: paper_case1_nominal at 1 kHz (``--lockstep-seconds`` of sim time, substeps 10,
   rig_1khz gains) without the view, and with ``view_node`` plus a WebSocket client speaking the
   Foxglove protocol (tests/helpers/foxglove_client.py) subscribed to every topic the layout plots, at
   the default decimation (100 messages per sim second per topic) or ``--max-rate-hz``. Figure:
   the plant's own steps per second (its summary line, stepping only), median over
   ``--repeats``, and the ratio with / without (issue 13's target: under 5 % slower).
2. realtime: realtime_1khz_demo for ``--realtime-seconds`` without and with a connected viewer:
   the late share (late commands / steps) and command latency p99 from the plant's summary
   (target: unchanged). The deadline trip and the late-share verdict are disabled
   (1.0) so a late run is measured to its end.
Both conditions wait ``plant_node.startup_settle`` = 2 s before step 0 (the viewer subscribes
meanwhile), so the start costs the same. The viewer's message counts are printed: it must
receive something, or the "with" run measured nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "helpers"))

from foxglove_client import FoxgloveClient  # noqa: E402

WATCHED = ["/plant/state", "/plant/timing", "/controller/command", "/controller/status", "/rig/verdict",
           "/view/reference"]


def progress(message: str) -> None:
    print(f"  {message}", file=sys.stderr, flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run(scenario: Any, domain_id: int | str, view: bool, max_rate_hz: float | None) -> dict[str, Any]:
    from suspension_rig.launcher import GraphRunError, run_scenario

    port = free_port()
    settings: dict[str, Any] | None = None
    if view:
        settings = {"port": port}
        if max_rate_hz is not None:
            settings["max_rate_hz"] = max_rate_hz
    log_dir = Path(tempfile.mkdtemp(prefix="bench-view-"))
    client = FoxgloveClient(port, WATCHED) if view else None
    error = ""
    try:
        if client is not None:
            client.__enter__()
        try:
            result = run_scenario(scenario, domain_id=domain_id, log_dir=log_dir, view=settings)
        except GraphRunError as exc:
            result, error = exc.result, str(exc).splitlines()[0]
    finally:
        if client is not None:
            time.sleep(0.3)
            client.close()
    s = result.summary
    steps = s.get("step") or 0
    received = {t: len(m) for t, m in client.received.messages.items()} if client else {}
    return {"view": view, "steps_per_second": s.get("steps_per_second"), "steps": steps,
            "late_commands": s.get("late_commands"),
            "late_share": (s.get("late_commands") or 0) / steps if steps else None,
            "latency_p99": s.get("command_latency_p99"),
            "received": received, "error": error, "domain_id": result.domain_id}


def scenario_for(name: str, seconds: float, lockstep: bool) -> Any:
    from suspension_rig.scenario import resolve

    overrides: dict[str, Any] = {"duration": seconds, "plant_node.startup_settle": 2.0,
                                 "plant_node.verdict.max_late_share": 1.0, "plant_node.trip.late_share": 1.0}
    if lockstep:
        overrides.update({"rate_hz": 1000.0, "plant_node.substeps": 10,
                          "controller_node.gain_set": "rig_1khz"})
    return resolve(name).with_overrides(overrides)


def section(title: str, scenario: Any, repeats: int, domain_id: int | str, max_rate_hz: float | None,
            key: str) -> dict[str, Any]:
    runs: list[dict[str, Any]] = []
    for i in range(repeats):
        for view in (False, True):
            progress(f"{title}: run {i + 1}/{repeats} {'with' if view else 'without'} a viewer")
            outcome = run(scenario, domain_id, view, max_rate_hz)
            progress(f"  {key} {outcome[key]}, received {outcome['received']}"
                     + (f", ERROR {outcome['error']}" if outcome["error"] else ""))
            runs.append(outcome)

    def median(view: bool, field: str) -> float | None:
        # a run the verdict calls invalid (a starved road on a loaded machine) still measured its figure
        values = [r[field] for r in runs if r["view"] == view and r[field] is not None and r["steps"]]
        return statistics.median(values) if values else None

    without, with_view = median(False, key), median(True, key)
    return {"runs": runs, "without": without, "with": with_view,
            "ratio": (with_view / without) if without and with_view is not None else None}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lockstep-seconds", type=float, default=10.0,
                        help="sim time of a lockstep run [s]")
    parser.add_argument("--realtime-seconds", type=float, default=10.0, help="length of a realtime run [s]")
    parser.add_argument("--repeats", type=int, default=3, help="runs per condition (median)")
    parser.add_argument("--max-rate-hz", type=float, default=None,
                        help="the view's decimation (default: its own)")
    parser.add_argument("--domain-id", default="auto", help="ROS_DOMAIN_ID (default: a free one per run)")
    parser.add_argument("--quick", action="store_true", help="2 s runs, one repeat")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    if args.quick:
        args.lockstep_seconds, args.realtime_seconds, args.repeats = 2.0, 2.0, 1
    domain: int | str = args.domain_id if args.domain_id == "auto" else int(args.domain_id)
    started = time.monotonic()
    lockstep = section("lockstep 1 kHz", scenario_for("paper_case1_nominal", args.lockstep_seconds, True),
                       args.repeats, domain, args.max_rate_hz, "steps_per_second")
    realtime = section("realtime 1 kHz", scenario_for("realtime_1khz_demo", args.realtime_seconds, False),
                       args.repeats, domain, args.max_rate_hz, "late_share")
    report = {"lockstep": lockstep, "realtime": realtime, "wall_time": time.monotonic() - started,
              "max_rate_hz": args.max_rate_hz, "cpus": os.cpu_count()}

    def fmt(value: Any, spec: str) -> str:
        return "n/a" if value is None else format(value, spec)

    print(f"bench_view ({os.cpu_count()} CPUs, {args.repeats} runs per condition, decimation "
          f"{'default 100' if args.max_rate_hz is None else f'{args.max_rate_hz:g}'} Hz of sim time)")
    print("| figure | without viewer | with viewer | with / without |")
    print("| --- | --- | --- | --- |")
    print(f"| lockstep 1 kHz, {args.lockstep_seconds:g} s: steps/s (median) | "
          f"{fmt(lockstep['without'], '.0f')} | {fmt(lockstep['with'], '.0f')} | "
          f"{fmt(lockstep['ratio'], '.3f')} |")
    print(f"| realtime 1 kHz, {args.realtime_seconds:g} s: late share (median) | "
          f"{fmt(realtime['without'], '.4f')} | {fmt(realtime['with'], '.4f')} | "
          f"{fmt(realtime['ratio'], '.2f')} |")
    for name, sec in (("lockstep", lockstep), ("realtime", realtime)):
        for r in sec["runs"]:
            print(f"  {name} {'with' if r['view'] else 'without'}: {r['steps']} steps, "
                  f"{fmt(r['steps_per_second'], '.0f')} steps/s, late {r['late_commands']}, "
                  f"viewer received {r['received'] or '-'}" + (f", ERROR {r['error']}" if r["error"] else ""))
    slower = None if lockstep["ratio"] is None else 1 - lockstep["ratio"]
    print(f"lockstep: {fmt(None if slower is None else 100 * slower, '.1f')} % slower with a viewer "
          f"(target < 5 %: {'met' if slower is not None and slower < 0.05 else 'not met'}); "
          f"wall time {report['wall_time']:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
