"""Benchmark of the node graph: lockstep speed beside a bare rclpy ping-pong, and the realtime loop.

One command, prints every figure (the machine is shared: rerun when the load average is high):

    .venv/bin/python benchmarks/bench_graph.py              # full: about 2.5 minutes
    .venv/bin/python benchmarks/bench_graph.py --quick      # shorter runs, about 40 s

Measured in the same run, on their own ROS domains:
1. ping-pong: two bare rclpy processes (EventsExecutor), one publishes a PlantState, the other
   answers each with a ValveCommand: the floor for one lockstep step (one round trip).
2. lockstep graph: road + plant + controller processes at 1 kHz (and at the paper cases' 10 kHz):
   steps per second of the whole closed loop, and the factor over real time at that rate.
3. realtime graph: 60 s at 1 kHz (realtime_1khz_demo): share of late commands, p50 / p99 / max
   of the period and of the command latency (the plant's own statistics, in its summary line; a
   subscriber here would be a fourth process competing for the 2 cores), and CPU time and peak
   memory of each node (from /proc while they run). The nodes run with the launcher's
   ``process_tuning`` preset ``--tuning`` (default ``realtime``: plant and controller on
   SCHED_FIFO where the OS allows it, docs/nodes.md "Realtime tuning"); ``--only realtime`` runs
   this section alone, ``--set``/``--tune`` change its parameters and tuning.

Every section also prints the hypervisor's steal time over its run: when other VMs on the host
take the CPUs (steal of several %), latencies grow whatever runs inside this VM.
ROS domains: ``--domain-base`` and the next three (default 201-204).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

DOMAIN_OFFSETS = {"pingpong": 0, "lockstep": 1, "lockstep10k": 2, "realtime": 3}  # one each
DOMAINS = {name: 201 + offset for name, offset in DOMAIN_OFFSETS.items()}  # --domain-base moves them

PING_PONG_PEER = r"""
import os, sys
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from suspension_interfaces.msg import PlantState, ValveCommand
rclpy.init()
node = rclpy.create_node("pong")
qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
pub = node.create_publisher(ValveCommand, "/pong", qos)
def answer(msg):
    out = ValveCommand()
    out.header.stamp = msg.header.stamp
    out.state_step = msg.step
    out.voltage = msg.body_position
    pub.publish(out)
node.create_subscription(PlantState, "/ping", answer, qos)
ex = EventsExecutor()
ex.add_node(node)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except BaseException:  # SIGINT ends the peer
    pass
"""


def percentile(values: list[float], q: float) -> float:
    if not values:
        return math.nan
    ordered = sorted(values)
    index = min(len(ordered) - 1, max(0, round(q / 100.0 * (len(ordered) - 1))))
    return ordered[index]


def ping_pong(steps: int) -> dict[str, float]:
    """Round trips per second between this process and a bare peer process."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from suspension_interfaces.msg import PlantState, ValveCommand

    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAINS["pingpong"]))
    peer = subprocess.Popen([sys.executable, "-c", PING_PONG_PEER], env=env, start_new_session=True)
    context = Context()
    rclpy.init(context=context, domain_id=DOMAINS["pingpong"])
    try:
        node = rclpy.create_node("ping", context=context)
        qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(PlantState, "/ping", qos)
        got: list[int] = []
        sub = node.create_subscription(ValveCommand, "/pong", lambda m: got.append(m.state_step), qos)
        ex = EventsExecutor(context=context)
        ex.add_node(node)
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
            if time.monotonic() > deadline:
                raise RuntimeError("ping-pong peer not found")
            ex.spin_once(timeout_sec=0.05)
        latencies = []
        t_start = time.perf_counter()
        for k in range(steps):
            msg = PlantState()
            msg.step = k
            msg.body_position = float(k)
            sent = time.perf_counter()
            pub.publish(msg)
            while not got or got[-1] != k:
                ex.spin_once(timeout_sec=0.5)
                if time.perf_counter() - sent > 1.0:  # not expected with reliable QoS; do not hang
                    pub.publish(msg)
                    sent = time.perf_counter()
            latencies.append(time.perf_counter() - sent)
        wall = time.perf_counter() - t_start
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        peer.send_signal(2)
        try:
            peer.wait(timeout=5)
        except subprocess.TimeoutExpired:
            peer.kill()
    return {"round_trips_per_second": steps / wall, "p50_round_trip": percentile(latencies, 50),
            "p99_round_trip": percentile(latencies, 99)}


class ProcSampler:
    """CPU time and peak resident memory of the node processes, sampled from /proc."""

    def __init__(self, period: float = 0.5) -> None:
        self.period = period
        self.peak_rss: dict[int, int] = {}
        self.cpu: dict[int, float] = {}
        self.cmd: dict[int, str] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._ticks = os.sysconf("SC_CLK_TCK")

    def _children(self) -> list[int]:
        me = str(os.getpid())
        pids = []
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            ppid = stat.rsplit(")", 1)[1].split()[1]
            if ppid == me:
                pids.append(int(entry.name))
        return pids

    def _sample(self) -> None:
        for pid in self._children():
            try:
                cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                status = Path(f"/proc/{pid}/status").read_text()
            except OSError:
                continue
            name = next((a.decode().split(":=", 1)[1] for a in cmdline if a.startswith(b"__node:=")), None)
            if name is None:
                continue
            self.cmd[pid] = name
            # utime + stime are fields 14 and 15 of stat; after the ")" they are at 11 and 12
            self.cpu[pid] = (int(stat[11]) + int(stat[12])) / self._ticks
            rss = [int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS")]
            rss_kb = rss[0] if rss else 0
            self.peak_rss[pid] = max(self.peak_rss.get(pid, 0), rss_kb)

    def _run(self) -> None:
        while not self._stop.is_set():
            self._sample()
            self._stop.wait(self.period)

    def __enter__(self) -> "ProcSampler":
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join()

    def per_node(self) -> dict[str, tuple[float, float]]:
        """node -> (CPU seconds, peak RSS MiB)."""
        return {
            self.cmd[pid]: (self.cpu.get(pid, 0.0), self.peak_rss.get(pid, 0) / 1024.0) for pid in self.cmd
        }


def run_graph(
    scenario: str,
    domain: str,
    overrides: dict[str, Any] | list[str],
    tuning: str | dict[str, str] | None = None,
) -> tuple[Any, dict[str, tuple[float, float]], float]:
    """Run the graph: (result, node -> (CPU s, peak RSS MiB), steal share). A failed run (e.g. a
    realtime loop starved into divergence on a loaded
    machine) is reported with what it measured up to the failure instead of ending the benchmark."""
    from suspension_rig.launcher import GraphRunError, run_scenario

    ticks = cpu_ticks()
    with ProcSampler() as sampler:
        try:
            result = run_scenario(scenario, domain_id=DOMAINS[domain], overrides=overrides,
                                  log_dir=Path(tempfile.mkdtemp(prefix=f"bench-{domain}-")),
                                  process_tuning=tuning)
        except GraphRunError as exc:
            result = exc.result
            print(f"    RUN FAILED: {str(exc).splitlines()[0]}")
            if result.summary.get("error"):
                print(f"    ({result.summary['error']})")
    return result, sampler.per_node(), steal_share(ticks, cpu_ticks())


def cpu_ticks() -> list[int]:
    """The machine's CPU time counters (user nice system idle iowait irq softirq steal), /proc/stat."""
    try:
        with open("/proc/stat") as f:
            return [int(v) for v in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return []


def steal_share(before: list[int], after: list[int]) -> float:
    """Share of the CPU time the hypervisor gave to other guests (steal): when it is high, this VM's
    vCPUs were descheduled and no setting inside the VM shortens the latency."""
    if len(before) < 8 or len(after) < 8:
        return math.nan
    total = sum(after) - sum(before)
    return (after[7] - before[7]) / total if total > 0 else math.nan


def report_nodes(per_node: dict[str, tuple[float, float]], wall: float) -> None:
    for name, (cpu, rss) in sorted(per_node.items()):
        share = 100.0 * cpu / wall
        print(f"    {name:16s} CPU {cpu:6.1f} s ({share:5.1f} % of one core), peak RSS {rss:6.1f} MiB")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (about 40 s in all)")
    parser.add_argument("--realtime-seconds", type=float, default=None, help="realtime run length [s] (60)")
    parser.add_argument("--domain-base", type=int, default=201,
                        help="ROS_DOMAIN_ID of the first run; the four runs use it and the next three (201)")
    parser.add_argument("--only", choices=("all", "realtime"), default="all",
                        help="realtime: only section 3 (the realtime graph), to compare settings quickly")
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                        help="override for the realtime run (repeatable): plant_node.deadline_fraction=0.7")
    parser.add_argument("--tuning", default="realtime", metavar="PRESET",
                        help="the launcher's process_tuning preset for the realtime run: realtime "
                             "(SCHED_FIFO for plant and controller where allowed) or none (realtime)")
    parser.add_argument("--tune", action="append", default=[], metavar="NODE=TUNING",
                        help="instead of the preset's entry for NODE (repeatable): "
                             "plant_node=fifo=50,cpus=1; NODE= for none")
    args = parser.parse_args()
    if not 0 <= args.domain_base <= 232 - max(DOMAIN_OFFSETS.values()):
        parser.error(f"--domain-base must leave room for {len(DOMAINS)} domains in 0..232")
    DOMAINS.update({name: args.domain_base + offset for name, offset in DOMAIN_OFFSETS.items()})
    lock_seconds = 2.0 if args.quick else 5.0
    rt_seconds = args.realtime_seconds or (10.0 if args.quick else 60.0)
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores shared; figures vary with load)")

    if args.only == "all":
        lockstep_sections(args.quick, lock_seconds)
    tuning: str | dict[str, str] = args.tuning
    if args.tune:
        from suspension_rig.launcher import resolve_tuning

        tuning = resolve_tuning(args.tuning)
        for item in args.tune:
            node, _, text = item.partition("=")
            tuning[node] = text
    realtime_section(rt_seconds, args.set, tuning)
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


def lockstep_sections(quick: bool, lock_seconds: float) -> None:
    """Sections 1 and 2: the ping-pong floor and the lockstep graph beside it."""
    pp = ping_pong(2000 if quick else 5000)
    print(f"bare rclpy ping-pong (2 processes, PlantState -> ValveCommand): "
          f"{pp['round_trips_per_second']:.0f} round trips/s, p50 {pp['p50_round_trip'] * 1e6:.0f} us, "
          f"p99 {pp['p99_round_trip'] * 1e6:.0f} us")

    for domain, scenario, rate, gains, substeps in (
        ("lockstep", "realtime_1khz_demo", 1000.0, "rig_1khz", 10),
        ("lockstep10k", "paper_case1_nominal", 10000.0, "paper", 2),
    ):
        overrides = {"plant_node.mode": "lockstep", "duration": lock_seconds, "rate_hz": rate,
                     "controller_node.gain_set": gains, "plant_node.substeps": substeps}
        result, per_node, steal = run_graph(scenario, domain, overrides)
        s = result.summary
        sps = s["steps_per_second"]
        versus_ping_pong = sps / pp["round_trips_per_second"]
        print(f"lockstep graph at {rate:g} Hz ({scenario}, {lock_seconds:g} s sim, {s['step']} steps): "
              f"{sps:.0f} steps/s = {sps / rate:.2f} x real time = {versus_ping_pong:.2f} x "
              f"the ping-pong rate; fallback steps {s['fallback_steps']}; steal {100.0 * steal:.1f} %")
        report_nodes(per_node, result.wall_time)


def realtime_section(rt_seconds: float, extra: list[str], tuning: str | dict[str, str]) -> None:
    """Section 3: the realtime graph at 1 kHz, with the scenario's settings and ``extra`` overrides,
    the nodes tuned with the launcher's preset ``tuning``."""
    from suspension_rig.scenario import PLANT_NODE, resolve

    overrides = [f"duration={rt_seconds!r}", *extra]
    if extra:
        print(f"realtime overrides: {' '.join(extra)}")
    result, per_node, steal = run_graph("realtime_1khz_demo", "realtime", overrides, tuning)
    s = result.summary
    steps = max(1, s["step"])
    scenario = resolve("realtime_1khz_demo").with_overrides(overrides)
    deadline = scenario.effective(PLANT_NODE)["deadline_fraction"]
    print(f"realtime graph at 1 kHz, {rt_seconds:g} s ({s['step']} steps, deadline {deadline:g} x period): "
          f"late commands {s['late_commands']} = {100.0 * s['late_commands'] / steps:.2f} %, "
          f"rejected {s['rejected_commands']}, schedule overruns {s['overruns']}")
    print(f"    process tuning {tuning}: plant in effect {s.get('process_tuning', '?')}; "
          f"steal time {100.0 * steal:.1f} % of the CPU time (other VMs on the host)")
    print(f"    period  p50 {s['period_p50'] * 1e3:.3f} ms, p99 {s['period_p99'] * 1e3:.3f} ms, "
          f"max {s['period_max'] * 1e3:.3f} ms")
    print(f"    command latency (commands in time) p50 {s['command_latency_p50'] * 1e6:.0f} us, "
          f"p99 {s['command_latency_p99'] * 1e6:.0f} us, max {s['command_latency_max'] * 1e6:.0f} us")
    report_nodes(per_node, result.wall_time)


if __name__ == "__main__":
    sys.exit(main())
