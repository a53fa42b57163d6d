"""A/B benchmark of the lockstep graph: candidates interleaved in one run, beside the ping-pong.

    .venv/bin/python benchmarks/bench_lockstep.py \\
        --candidate 'base:src=/tmp/rig-base' --candidate 'now:' --repeats 3 --json ab.json

A candidate is ``NAME:ITEM;ITEM...`` (no items: this checkout as it is, untuned), items:

- ``src=PATH``: a checkout (e.g. ``git archive COMMIT src | tar -x -C PATH``) whose ``src/*``
  packages the nodes import instead of this checkout's (put first on their ``PYTHONPATH``; the
  launcher, messages and venv stay this checkout's);
- ``NODE=TUNING``: that node's ``RIG_PROCESS_TUNING`` (``plant_node=wait=set``);
- ``set:NODE.PARAM=VALUE``: a scenario override (``set:road_node.lookahead_steps=200``).

Each repeat runs a bare rclpy ping-pong (``bench_graph.ping_pong``), then every configuration
(``--configs``: the 1 kHz demo same_period and pipelined d = 1, the paper case at 10 kHz) for
every candidate, in an order that rotates each repeat, so a slow phase of a shared machine hits
all of them. Reported per candidate and configuration: the median steps/s of the repeats, its
ratio to the median ping-pong rate and to real time, each run's figure, the plant's lockstep hop
medians (``hop_breakdown``: state published -> controller took it -> law done -> command sent
-> plant took it) and the CPU share of each node. The header names the machine (CPU model,
cores, load average, steal over each run), the date and the commit.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import signal
import statistics
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_graph as bg  # noqa: E402  (the ping-pong, the graph runs and /proc figures)

REPO = Path(__file__).resolve().parents[1]
STARTUP_TIMEOUT = 120.0  # [s]
CONFIGS = {  # name -> (scenario, rate_hz, substeps, d)
    "1k_same": (bg.REALTIME_SCENARIO, 1000.0, 10, 0),
    "1k_d1": (bg.REALTIME_SCENARIO, 1000.0, 10, 1),
    "10k_paper": (bg.PAPER_SCENARIO, 10000.0, 2, 0),
}


@dataclass
class Candidate:
    name: str
    src: Path | None = None
    tuning: dict[str, str] = field(default_factory=dict)
    overrides: list[str] = field(default_factory=list)

    @classmethod
    def parse(cls, text: str) -> "Candidate":
        name, sep, rest = text.partition(":")
        if not sep or not name:
            raise bg.BenchError(f"--candidate {text!r}: expected NAME:ITEM;ITEM (items may be empty)")
        out = cls(name)
        for item in filter(None, (i.strip() for i in rest.split(";"))):
            if item.startswith("src="):
                src = Path(item[4:]).resolve()
                if not (src / "src").is_dir():
                    raise bg.BenchError(f"--candidate {text!r}: {src} has no src/ directory")
                out.src = src
            elif item.startswith("set:"):
                out.overrides.append(item[4:])
            elif "=" in item:
                node, _, tuning = item.partition("=")
                out.tuning[node.strip()] = tuning.strip()
            else:
                raise bg.BenchError(f"--candidate {text!r}: item {item!r} is not src=, set: or NODE=TUNING")
        return out

    def python_path(self) -> str | None:
        if self.src is None:
            return None
        return os.pathsep.join(str(p) for p in sorted((self.src / "src").iterdir()) if p.is_dir())


def machine() -> dict[str, Any]:
    model = ""
    try:
        model = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                     if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True).stdout.strip())
    return {"cpu_model": model, "cpus": os.cpu_count(), "kernel": platform.release(),
            "python": platform.python_version(), "commit": commit + ("+dirty" if dirty else ""),
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}


def scenario_for(config: str, seconds: float, candidate: Candidate) -> Any:
    from suspension_rig.assignments import parse_assignments

    name, rate, substeps, d = CONFIGS[config]
    # a loaded machine may take longer than the default 30 s to start a node whose compiled
    # kernels are not cached yet (a fresh src= tree): not part of what is measured
    sc = bg.lockstep_scenario(name, seconds, rate, substeps, d).with_overrides(
        {f"{node}.startup_timeout": STARTUP_TIMEOUT for node in ("plant_node", "controller_node",
                                                                 "road_node")})
    return sc.with_overrides(parse_assignments(candidate.overrides)) if candidate.overrides else sc


def run_one(config: str, seconds: float, candidate: Candidate, domain: int) -> dict[str, Any]:
    sc = scenario_for(config, seconds, candidate)
    saved = os.environ.get("PYTHONPATH")
    path = candidate.python_path()
    if path is not None:
        os.environ["PYTHONPATH"] = path + (os.pathsep + saved if saved else "")
    try:
        out = bg.run_graph(sc, domain, dict(candidate.tuning) or None, f"ab-{candidate.name}-{config}")
    finally:
        if path is not None:
            if saved is None:
                os.environ.pop("PYTHONPATH", None)
            else:
                os.environ["PYTHONPATH"] = saved
    s = out.summary
    hops = ((s.get("hop_breakdown") or {}).get("on_time") or {}).get("hops", {})
    return {"steps_per_s": s.get("steps_per_second"), "steps": s.get("step"),
            "valid": bool(out.verdict.get("valid")), "error": out.error, "steal": out.steal,
            "fallback_steps": s.get("fallback_steps"),
            "hop_p50_us": {hop: v.get("p50_us") for hop, v in hops.items() if hop != "wake"},
            "nodes": bg.nodes_figures(out.per_node, out.wall_time), "log_dir": out.log_dir,
            "load_average": os.getloadavg()[0]}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--candidate", action="append", default=[], metavar="NAME:ITEM;ITEM",
                   help="a candidate (repeatable; default one, 'current:', this checkout untuned)")
    p.add_argument("--configs", default="1k_same,1k_d1,10k_paper",
                   help=f"comma-separated, of {', '.join(CONFIGS)} (default all)")
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats; the median is reported (3)")
    p.add_argument("--seconds", type=float, default=5.0, help="sim seconds per lockstep run (5)")
    p.add_argument("--pingpong-steps", type=int, default=5000)
    p.add_argument("--domain-base", type=int, default=170)
    p.add_argument("--json", type=Path, default=None)
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        candidates = [Candidate.parse(t) for t in args.candidate] or [Candidate("current")]
        configs = [c.strip() for c in args.configs.split(",") if c.strip()]
        unknown = [c for c in configs if c not in CONFIGS]
        if unknown or not configs:
            raise bg.BenchError(f"--configs: unknown {unknown}; known: {', '.join(CONFIGS)}")
        if len({c.name for c in candidates}) != len(candidates):
            raise bg.BenchError("--candidate: every candidate needs its own name")
        if not 1 <= args.repeats <= 20:
            raise bg.BenchError(f"--repeats must be in 1..20, got {args.repeats}")
    except bg.BenchError as exc:
        print(f"bench_lockstep: error: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, bg._interrupt)  # SIGTERM stops like Ctrl-C: the rig stopped in order
    info = machine()
    info["load_average_before"] = os.getloadavg()
    print(f"{info['date']}  commit {info['commit']}  {info['cpu_model']}, {info['cpus']} cores, "
          f"kernel {info['kernel']}, Python {info['python']}; "
          f"load average {info['load_average_before'][0]:.2f}")
    pairs = [(c, cand) for c in configs for cand in candidates]
    runs: dict[tuple[str, str], list[dict[str, Any]]] = {(c, cand.name): [] for c, cand in pairs}
    pingpongs: list[dict[str, Any]] = []
    domain = args.domain_base
    for repeat in range(args.repeats):
        ticks = bg.cpu_ticks()
        pp = bg.ping_pong(args.pingpong_steps, domain)
        signal.signal(signal.SIGINT, signal.default_int_handler)  # rclpy.init took Ctrl-C over
        pp["steal"] = bg.steal_share(ticks, bg.cpu_ticks())
        pingpongs.append(pp)
        bg.progress(f"repeat {repeat + 1}: ping-pong {pp['round_trips_per_s']:.0f} round trips/s")
        shift = repeat % len(pairs)
        for config, cand in pairs[shift:] + pairs[:shift]:
            domain = args.domain_base + 1 + (domain - args.domain_base) % 8  # 8 domains in turn
            out = run_one(config, args.seconds, cand, domain)
            runs[(config, cand.name)].append(out)
            bg.progress(f"  {config} {cand.name}: {bg.fnum(out['steps_per_s'])} steps/s"
                        + (f" FAILED {out['error']}" if out["error"] else ""))
    pp_median = statistics.median(p["round_trips_per_s"] for p in pingpongs)
    print(f"ping-pong: median {pp_median:.0f} round trips/s ("
          + ", ".join(f"{p['round_trips_per_s']:.0f}" for p in pingpongs) + ")")
    report: dict[str, Any] = {"machine": info, "settings": vars(args) | {"json": str(args.json)},
                              "pingpong": pingpongs, "pingpong_median": pp_median, "results": []}
    for config in configs:
        rate = CONFIGS[config][1]
        for cand in candidates:
            done = runs[(config, cand.name)]
            values = [r["steps_per_s"] for r in done if r["steps_per_s"]]
            med = statistics.median(values) if values else None
            mid = sorted((r for r in done if r["steps_per_s"]), key=lambda r: r["steps_per_s"])
            mid_run = mid[len(mid) // 2] if mid else done[-1]
            hops = " ".join(f"{h} {bg.fnum(v)}" for h, v in mid_run["hop_p50_us"].items())
            trip = mid_run["hop_p50_us"].get("round_trip")
            if mid_run["steps_per_s"] and trip is not None:  # the plant's own part of a step
                hops += f" rest {bg.fnum(1e6 / mid_run['steps_per_s'] - trip)}"
            steps = mid_run["steps"] or 0
            cpu = " ".join(f"{n.replace('_node', '')} {100 * v['cpu_share_of_core']:.0f}% "
                           f"{bg.fnum(1e6 * v['cpu_s'] / steps if steps else None)} us/step"
                           for n, v in mid_run["nodes"].items())
            ratio = med / pp_median if med else None
            bad = [str(r["error"] or "invalid verdict") for r in done if r["error"] or not r["valid"]]
            print(f"{config:9s} {cand.name:14s} {bg.fnum(med):>5s} steps/s = {bg.fnum(ratio, digits=2)} "
                  f"of ping-pong = {bg.fnum(med / rate if med else None, digits=2)} x real time  ("
                  + ", ".join(bg.fnum(v) for v in values) + f")  hops p50 us: {hops}  CPU: {cpu}"
                  + ("  INVALID/FAILED: " + "; ".join(bad) if bad else ""))
            report["results"].append({"config": config, "candidate": cand.name, "median_steps_per_s": med,
                                      "pingpong_ratio": ratio,
                                      "real_time_factor": med / rate if med else None, "runs": done})
    info["load_average_after"] = os.getloadavg()
    print(f"load average after: {info['load_average_after'][0]:.2f}; steal over the runs: max "
          f"{bg.fnum(max(r['steal'] for v in runs.values() for r in v), 100, 2)} %")
    if args.json:
        bg.write_json(args.json, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
