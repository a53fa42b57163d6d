"""Benchmark of the node graph: ping-pong floor, lockstep speed, and the 1 kHz realtime loop's timing modes.

Longer than 600 lines on purpose: one script a user runs by path, with every figure and target of
the one run in it; the loops it measures are the rig's own (the launcher, the floors' modules).

One command, prints every figure (stdout; progress on stderr) and with ``--json PATH`` writes them:

    .venv/bin/python benchmarks/bench_graph.py --json bench_graph.json   # full: about 16 minutes
    .venv/bin/python benchmarks/bench_graph.py --quick                   # smoke run, 5 s realtime runs

Measured in the same run, each run on its own ROS domain (``--domain-base`` and the next ones):
1. ping-pong: two bare rclpy processes (EventsExecutor), one publishes a PlantState, the other
   answers each with a ValveCommand: the floor for one same-period lockstep step (one round trip).
2. lockstep graph: road + plant + controller processes at 1 kHz (realtime_1khz_demo in lockstep)
   with ``timing`` same_period and pipelined d = 1 (the plant integrates step k with the answer to
   state k - 1, so its integration overlaps the controller's answer), and the paper case at
   10 kHz (same_period): steps per second, the factor over real time and over the ping-pong rate;
   each ``--lockstep-repeats`` (3) times, interleaved, the median reported beside every run (one
   run of a few seconds on a shared VM varies by up to 2x from the next); untuned, as the main
   job runs it, and with the realtime preset (``--lockstep-tunings none,realtime``).
3. realtime graph: ``--seconds`` (60) at 1 kHz (realtime_1khz_demo) for every combination of
   timing (same_period, pipelined d = 1, d = 2: ``--pipeline-steps 0,1,2``), process tuning (the
   launcher's preset ``realtime``, plant and controller on SCHED_FIFO where the OS allows it, and
   ``none``: ``--tunings``) and background load (``--background-loads 0,1``). Per run: late share and
   count, rejected commands, p50 / p99 / max of the period and p50 / p99 of the command latency
   (the plant's own statistics in its summary line: a subscriber here would be one more process
   competing for the 2 cores), diverged and the verdict. ``plant_node.verdict.max_late_share`` is
   1.0, so a late run is measured to its end instead of being cut short by its verdict.

Background load 1 = one core kept busy by a child process of this benchmark, started before the
run's nodes and killed after them: ``python -S -c`` running a pure-Python busy loop (BACKGROUND_LOAD_CODE),
at the default priority, pinned to no CPU (the scheduler moves it), which stops by itself when
this benchmark is gone or after the run's length plus a margin. Its CPU share is reported.

Before the realtime runs, two floors, each ``--floor-seconds`` long (default the realtime runs'):
the machine's (``benchmarks/wakeup_floor.py``: a process that only sleeps to 1 ms deadlines at
SCHED_FIFO 50, no ROS, and how often it wakes late by more than 0.3 / 0.5 / 1 / 2 / 5 ms; JSON
``wakeup_floor``) and the middleware's (``benchmarks/middleware_floor.py``: a bare two-process
rclpy loop paced at 1 kHz with the rig's messages, QoS and each preset's plant tuning, no road,
law or recorder, late at d = 1 and 2 by the plant's own rule; JSON ``middleware_floor`` by
preset). A late share below the OS floor is out of reach whatever the rig does; one below the
middleware floor needs a faster middleware path. The three are printed side by side (JSON
``floors``), with each realtime run's hop breakdown (the plant's hop stamps, which hop the late
commands lost their time in; JSON ``hop_breakdown`` per run).

Every run also reports the hypervisor's steal time over it: when other VMs on the host take the
CPUs (steal of several %), latencies grow whatever runs inside this VM. Every target is printed
(and written) with its figures and met true/false, those this run did not measure as NOT MEASURED
with the options that would; they are conclusive for 60 s realtime runs only, and are ratios to the
floors measured in the same run. A run the deadline trip cut off is also read up to its cut-off
(after it the silent controller makes every step late): its line, the floors table and its targets
show the late share before the cut-off beside the one over the run (JSON
``late_share_before_cut_off``, ``tripped_at``; the targets are judged over the run).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from rig_runtime.wakeup_floor import SLACK_MS  # noqa: E402  (pure: no rclpy)

REALTIME_SCENARIO = "realtime_1khz_demo"
PAPER_SCENARIO = "paper_case1_nominal"
# lockstep untuned (as the main job runs it) and with the realtime preset (the same levers as the
# realtime loop: SCHED_FIFO pair, wait set, gc frozen)
LOCKSTEP_TUNINGS = ("none", "realtime")
TARGET_SECONDS = 60.0  # the targets are for 60 s realtime runs
# the OS floor's share late by more than this [ms] stands for the slack each d leaves a command
# of about 0.5 ms (d = 2 would be 1.5 ms; the floor's 1 ms figure stands in)
FLOOR_THRESHOLD_MS = {d: f"{ms:g}" for d, ms in SLACK_MS.items()}  # {1: "0.5", 2: "1"}
FLOOR_FACTOR = 3.0  # the rig's d = 1, 2 late share: at most 3x the OS floor's ...
MIN_LATE_SHARE = 1e-4  # ... or 0.01 %, whichever is larger
MIDDLEWARE_FACTOR = 1.5  # and within 1.5x the middleware floor's at the same d
LOADED_D2_LIMIT = 0.005  # d = 2 with one core kept busy: under 0.5 %
BACKGROUND_GRACE = 120.0  # [s] the busy loop outlives its run by at most this much (if never killed)
# the documented background load: pure Python, no imports beyond os/time (-S: no site, no ROS
# libraries), checks every ~5 ms of spinning that its parent still lives and its time is not up
BACKGROUND_LOAD_CODE = (
    "import os, sys, time\n"
    "parent, stop = os.getppid(), time.monotonic() + float(sys.argv[1])\n"
    "while os.getppid() == parent and time.monotonic() < stop:\n"
    "    for _ in range(100000):\n"
    "        pass\n"
)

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

# counters of the plant's summary line copied into each run's figures when present
SUMMARY_COUNTERS = ("fallback_steps", "held_steps", "continued_steps", "clipped_commands", "overruns",
                    "road_missing_steps", "rejected_road", "max_abs_travel", "limit_exceeded", "road_lost")


class BenchError(Exception):
    """A user error or a failure that ends the benchmark: one line on stderr."""


def progress(message: str) -> None:
    print(f"[bench_graph {time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def percentile(values: list[float], q: float) -> float:
    if not values:
        return math.nan
    ordered = sorted(values)
    index = min(len(ordered) - 1, max(0, round(q / 100.0 * (len(ordered) - 1))))
    return ordered[index]


def ping_pong(steps: int, domain_id: int) -> dict[str, float]:
    """Round trips per second between this process and a bare peer process."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from suspension_interfaces.msg import PlantState, ValveCommand

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    peer = subprocess.Popen([sys.executable, "-c", PING_PONG_PEER], env=env, start_new_session=True)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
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
                raise BenchError("ping-pong peer not found within 30 s")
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
        peer.send_signal(signal.SIGINT)
        try:
            peer.wait(timeout=5)
        except subprocess.TimeoutExpired:
            peer.kill()
            peer.wait()
    return {"round_trips_per_s": steps / wall, "round_trips": steps,
            "p50_round_trip_s": percentile(latencies, 50), "p99_round_trip_s": percentile(latencies, 99)}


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
                status = Path(f"/proc/{pid}/status").read_text()
            except OSError:
                continue
            name = next((a.decode().split(":=", 1)[1] for a in cmdline if a.startswith(b"__node:=")), None)
            if name is None:  # the background load and the domain probe are not nodes
                continue
            cpu = process_cpu_seconds(pid)
            if cpu is None:
                continue
            self.cmd[pid] = name
            self.cpu[pid] = cpu
            rss = [int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS")]
            self.peak_rss[pid] = max(self.peak_rss.get(pid, 0), rss[0] if rss else 0)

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


def process_cpu_seconds(pid: int) -> float | None:
    """utime + stime of a process [s] (fields 14 and 15 of /proc/PID/stat), None if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    # after the ")" of the command name, utime and stime are at 11 and 12
    return (int(stat[11]) + int(stat[12])) / os.sysconf("SC_CLK_TCK")


class BackgroundLoad:
    """``count`` busy-loop processes (0: none) for the length of one run; their CPU share is kept."""

    def __init__(self, count: int, limit_seconds: float) -> None:
        self.count = count
        self.limit_seconds = limit_seconds
        self._procs: list[subprocess.Popen] = []
        self._started = 0.0
        self.cpu_share: float | None = None  # CPU seconds per wall second, over all of them

    def __enter__(self) -> "BackgroundLoad":
        self._started = time.monotonic()
        for _ in range(self.count):
            self._procs.append(subprocess.Popen(
                [sys.executable, "-S", "-c", BACKGROUND_LOAD_CODE, f"{self.limit_seconds:.0f}"],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            ))
        return self

    def __exit__(self, *exc: Any) -> None:
        wall = time.monotonic() - self._started
        cpu = [process_cpu_seconds(p.pid) for p in self._procs]
        for proc in self._procs:  # only the processes started here, by their handles
            proc.kill()
            proc.wait()
        if self._procs and wall > 0:
            self.cpu_share = sum(c or 0.0 for c in cpu) / wall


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


def before_cut_off(summary: dict[str, Any]) -> dict[str, Any]:
    """The rig's late share over the steps before its deadline trip (the whole run when it never
    tripped): after the trip the controller sends nothing, so every later step counts late and the
    share over the run reads the trip, not the loop (84 % over a run that was about 2 % late until
    a stall tripped it at step 9670). From the plant's summary: ``late_before_cut_off`` /
    ``steps_before_cut_off`` (its DeadlineTrip's count); a summary without them (an older plant)
    gives the exact figure only when it never tripped, else None."""
    tripped_at = summary.get("tripped_at")
    late, steps = summary.get("late_before_cut_off"), summary.get("steps_before_cut_off")
    if late is None or steps is None:
        if tripped_at is not None:
            late = steps = None
        else:
            late, steps = summary.get("late_commands"), summary.get("step")
    share = late / steps if late is not None and steps else None
    return {"tripped_at": tripped_at, "late": late, "steps": steps, "share": share}


@dataclass
class GraphOutcome:
    summary: dict[str, Any]
    verdict: dict[str, Any]
    wall_time: float
    per_node: dict[str, tuple[float, float]]
    steal: float
    domain_id: int
    log_dir: str  # kept for a failed run only ("" otherwise)
    error: str | None  # the first line of the launcher's GraphRunError, if the run failed


def run_graph(scenario: Any, domain_id: int, tuning: str | dict[str, str] | None, label: str) -> GraphOutcome:
    """Run the graph of a resolved scenario. A failed run (an invalid verdict, a node that failed, a
    loop starved into divergence) is reported with what the plant measured up to the failure
    instead of ending the benchmark. A domain another rig uses is swapped for a free one."""
    from suspension_rig.cli import RigError
    from suspension_rig.launcher import DomainBusyError, GraphRunError, run_scenario

    ticks = cpu_ticks()
    log_dir = Path(tempfile.mkdtemp(prefix=f"bench-graph-{label}-"))
    error = None
    with ProcSampler() as sampler:
        try:
            try:
                result = run_scenario(scenario, domain_id=domain_id, log_dir=log_dir, process_tuning=tuning)
            except DomainBusyError as exc:
                progress(f"{exc}; using a free domain instead")
                result = run_scenario(scenario, domain_id="auto", log_dir=log_dir, process_tuning=tuning)
        except GraphRunError as exc:
            result = exc.result
            error = str(exc).splitlines()[0]
        except RigError as exc:
            if "in use" not in str(exc):
                raise BenchError(str(exc).splitlines()[0]) from None
            progress(f"{str(exc).splitlines()[0]}; using a free domain instead")
            try:
                result = run_scenario(scenario, domain_id="auto", log_dir=log_dir, process_tuning=tuning)
            except GraphRunError as again:
                result, error = again.result, str(again).splitlines()[0]
    kept = ""
    if error or not result.verdict.get("valid"):
        kept = str(result.log_dir)  # the logs say why
    else:
        shutil.rmtree(log_dir, ignore_errors=True)
    return GraphOutcome(dict(result.summary), result.verdict, result.wall_time, sampler.per_node(),
                        steal_share(ticks, cpu_ticks()), result.domain_id, kept, error)


def clean_json(value: Any) -> Any:
    """NaN and infinities as null (strict JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): clean_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean_json(v) for v in value]
    return value


def fnum(value: Any, scale: float = 1.0, digits: int = 0) -> str:
    """A figure for the text output ("n/a" when the run did not measure it)."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value * scale:.{digits}f}"


def nodes_figures(per_node: dict[str, tuple[float, float]], wall: float) -> dict[str, dict[str, float]]:
    return {name: {"cpu_s": cpu, "cpu_share_of_core": cpu / wall if wall else math.nan, "peak_rss_mib": rss}
            for name, (cpu, rss) in sorted(per_node.items())}


def print_nodes(nodes: dict[str, dict[str, float]]) -> None:
    for name, n in nodes.items():
        share = fnum(n["cpu_share_of_core"], 100, 1)
        print(f"    {name:16s} CPU {n['cpu_s']:6.1f} s ({share:>5s} % of one core), "
              f"peak RSS {n['peak_rss_mib']:6.1f} MiB")


# --- the runs -------------------------------------------------------------------------------


@dataclass(frozen=True)
class RealtimeCase:
    pipeline_steps: int  # d; 0 = same_period timing
    tuning: str  # the launcher's preset
    background_load: int  # busy-loop processes
    compensation: str | None  # None: the scenario's own
    variant: str = ""  # a candidate of --variant ("": the rig as it is)

    @property
    def timing(self) -> str:
        return "pipelined" if self.pipeline_steps else "same_period"

    def describe(self) -> str:
        timing = f"pipelined d = {self.pipeline_steps}" if self.pipeline_steps else "same_period"
        comp = f", compensation {self.compensation}" if self.compensation else ""
        variant = f", variant {self.variant}" if self.variant else ""
        return f"{timing}, tuning {self.tuning}, background load {self.background_load}{comp}{variant}"


@dataclass(frozen=True)
class Variant:
    """A candidate measured against the rig as it is, in the same benchmark run: node tunings that
    replace the preset's (``--tune`` per run), parameter overrides (``--set`` per run) and/or
    ``/dev/cpu_dma_latency`` held at 0."""

    name: str
    tune: dict[str, str]
    dma_latency_zero: bool = False
    overrides: tuple[str, ...] = ()

    @classmethod
    def parse(cls, text: str) -> "Variant":
        """``NAME:NODE=TUNING;set:NODE.PARAM=VALUE;cpu_dma_latency=0`` (``set:`` as in
        bench_lockstep's candidates)."""
        name, sep, spec = text.partition(":")
        if not sep or not name.strip():
            raise BenchError(f"--variant {text!r}: expected NAME:ITEM;ITEM "
                             "(NODE=TUNING, set:NODE.PARAM=VALUE or cpu_dma_latency=0)")
        tune: dict[str, str] = {}
        overrides: list[str] = []
        dma = False
        for item in (i.strip() for i in spec.split(";") if i.strip()):
            if item.startswith("set:"):
                if "=" not in item or "." not in item.partition("=")[0]:
                    raise BenchError(f"--variant {text!r}: item {item!r} is not set:NODE.PARAM=VALUE")
                overrides.append(item[4:])
                continue
            key, eq, value = item.partition("=")
            if not eq:
                raise BenchError(f"--variant {text!r}: item {item!r} is not NODE=TUNING "
                                 "or set:NODE.PARAM=VALUE")
            if key == "cpu_dma_latency":
                if value != "0":
                    raise BenchError(f"--variant {text!r}: cpu_dma_latency can only be held at 0")
                dma = True
            else:
                tune[key] = value
        return cls(name.strip(), tune, dma, tuple(overrides))


class DmaLatencyZero:
    """``/dev/cpu_dma_latency`` held at 0 us while open (as cyclictest does): the kernel keeps the
    CPUs out of deep idle states. Refused (not root, no file): said, and the run goes on without."""

    def __init__(self, wanted: bool) -> None:
        self.wanted = wanted
        self.held: bool | str = False
        self._fd: int | None = None

    def __enter__(self) -> "DmaLatencyZero":
        if self.wanted:
            try:
                self._fd = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
                os.write(self._fd, (0).to_bytes(4, "little"))
                self.held = True
            except OSError as exc:
                self.held = f"refused ({exc.strerror})"
                progress(f"/dev/cpu_dma_latency: {self.held}")
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._fd is not None:
            os.close(self._fd)


def realtime_scenario(case: RealtimeCase, seconds: float, extra: list[str]) -> Any:
    from suspension_rig.scenario import resolve

    overrides: dict[str, Any] = {
        "duration": seconds,
        "plant_node.mode": "realtime",
        "plant_node.timing": case.timing,
        "plant_node.verdict.max_late_share": 1.0,  # measured to the end, not cut short by its verdict
    }
    if case.pipeline_steps:
        overrides["plant_node.pipeline_steps"] = case.pipeline_steps
    if case.compensation is not None:
        overrides["controller_node.compensation"] = case.compensation
    return resolve(REALTIME_SCENARIO).with_overrides(overrides).with_overrides(extra)


def lockstep_scenario(name: str, seconds: float, rate_hz: float, substeps: int, pipeline_steps: int) -> Any:
    from suspension_rig.scenario import resolve

    overrides: dict[str, Any] = {
        "plant_node.mode": "lockstep", "duration": seconds, "rate_hz": rate_hz,
        "plant_node.substeps": substeps,
        "plant_node.timing": "pipelined" if pipeline_steps else "same_period",
    }
    if pipeline_steps:
        overrides["plant_node.pipeline_steps"] = pipeline_steps
    return resolve(name).with_overrides(overrides)


def controller_settings(sc: Any) -> dict[str, Any]:
    from suspension_rig.scenario import CONTROLLER_NODE

    ctrl = sc.effective(CONTROLLER_NODE)
    return {"controller": ctrl.get("controller"), "gain_set": ctrl.get("gain_set"),
            "compensation": ctrl.get("compensation", "none")}


def lockstep_section(quick: bool, pingpong: dict[str, Any], domains: list[int],
                     repeats: int = 1, tunings: tuple[str, ...] = ("none",)) -> list[dict[str, Any]]:
    """Each lockstep configuration under each tuning preset ``repeats`` times, interleaved (the
    order rotates every repeat, so a slow phase of a shared machine hits every configuration);
    figures of the median run. ``domains``: one per configuration (the tunings share it, in turn)."""
    seconds = 2.0 if quick else 5.0
    configs = (  # (scenario, rate, substeps, d): the 1 kHz demo both ways, the paper case at 10 kHz
        (REALTIME_SCENARIO, 1000.0, 10, 0),
        (REALTIME_SCENARIO, 1000.0, 10, 1),
        (PAPER_SCENARIO, 10000.0, 2, 0),
    )
    plan = [(*config, tuning, domains[c]) for tuning in tunings for c, config in enumerate(configs)]
    runs: dict[int, list[dict[str, Any]]] = {i: [] for i in range(len(plan))}
    for repeat in range(repeats):
        order = [(i + repeat) % len(plan) for i in range(len(plan))]
        for i in order:
            name, rate, substeps, d, tuning, domain = plan[i]
            timing = "pipelined" if d else "same_period"
            progress(f"lockstep {name} at {rate:g} Hz, {timing}" + (f" d = {d}" if d else "")
                     + f", tuning {tuning}, {seconds:g} s sim, repeat {repeat + 1}/{repeats} "
                     f"(domain {domain})")
            sc = lockstep_scenario(name, seconds, rate, substeps, d)
            out = run_graph(sc, domain, None if tuning == "none" else tuning,
                            f"lockstep-{rate:g}-{timing}-{tuning}")
            s = out.summary
            sps = s.get("steps_per_second")
            runs[i].append({
                "rate_hz": rate, "steps_per_s": sps, "timing": timing,
                "pipeline_steps": d, "scenario": name,
                "sim_seconds": seconds, "substeps": substeps, "steps": s.get("step"),
                **controller_settings(sc), "tuning": tuning, "tuning_in_effect": s.get("process_tuning"),
                "fallback_steps": s.get("fallback_steps"),
                "steal": out.steal,
                "verdict_valid": bool(out.verdict.get("valid")), "error": out.error,
                "nodes": nodes_figures(out.per_node, out.wall_time), "domain_id": out.domain_id,
            })
    entries = []
    for i, (name, rate, _substeps, d, tuning, _domain) in enumerate(plan):
        done = runs[i]
        measured = sorted((r for r in done if r["steps_per_s"]), key=lambda r: r["steps_per_s"])
        entry = dict(measured[len(measured) // 2] if measured else done[-1])
        sps = entry["steps_per_s"]
        entry["runs_steps_per_s"] = [r["steps_per_s"] for r in done]
        entry["repeats"] = len(done)
        entry["error"] = next((r["error"] for r in done if r["error"]), None)
        entry["pingpong_ratio"] = sps / pingpong["round_trips_per_s"] if sps and pingpong else None
        entry["real_time_factor"] = sps / rate if sps else None
        entries.append(entry)
        timing = entry["timing"]
        listed = ", ".join(fnum(v) for v in entry["runs_steps_per_s"])
        print(f"lockstep graph at {rate:g} Hz, {timing}" + (f" d = {d}" if d else "")
              + f", tuning {tuning} ({name}, {seconds:g} s sim, {fnum(entry['steps'])} steps; "
              f"median of {len(done)}: "
              f"{listed}): {fnum(sps)} steps/s = {fnum(entry['real_time_factor'], digits=2)} x real time = "
              f"{fnum(entry['pingpong_ratio'], digits=2)} x the ping-pong rate; fallback steps "
              f"{fnum(entry['fallback_steps'])}; steal {fnum(entry['steal'], 100, 1)} %")
        if entry["error"]:
            print(f"    RUN FAILED: {entry['error']}")
        print_nodes(entry["nodes"])
    return entries


def realtime_run(case: RealtimeCase, seconds: float, extra: list[str], tune: dict[str, str],
                 domain: int, variant: Variant | None = None) -> dict[str, Any]:
    from suspension_rig.launcher import resolve_tuning
    from suspension_rig.scenario import PLANT_NODE

    if variant is not None:
        extra = [*extra, *variant.overrides]
    sc = realtime_scenario(case, seconds, extra)
    tuning: str | dict[str, str] = case.tuning
    if variant is not None:
        tune = {**tune, **variant.tune}
    if tune:
        tuning = {**resolve_tuning(case.tuning), **tune}
    load_avg = os.getloadavg()[0]
    with BackgroundLoad(case.background_load, 1.5 * seconds + BACKGROUND_GRACE) as load, \
            DmaLatencyZero(variant is not None and variant.dma_latency_zero) as dma:
        out = run_graph(sc, domain, tuning, f"rt-{case.timing}{case.pipeline_steps}-{case.tuning}-"
                                            f"load{case.background_load}")
    s = out.summary
    steps = s.get("step")
    late = s.get("late_commands")
    diverged = s.get("diverged")
    if out.verdict.get("status") == "diverged":
        diverged = True
    plant = sc.effective(PLANT_NODE)
    cut = before_cut_off(s)
    entry: dict[str, Any] = {
        "timing": case.timing, "pipeline_steps": case.pipeline_steps,
        **controller_settings(sc),
        "tuning": case.tuning, "tune": dict(tune),
        "variant_overrides": list(variant.overrides) if variant is not None else [],
        "tuning_in_effect": s.get("process_tuning"),
        "background_load": case.background_load, "background_cpu_share": load.cpu_share,
        "seconds": seconds, "rate_hz": sc.rate_hz, "steps": steps,
        "late_share": late / steps if steps else None, "late_count": late,
        "tripped_at": cut["tripped_at"], "late_share_before_cut_off": cut["share"],
        "late_before_cut_off": cut["late"], "steps_before_cut_off": cut["steps"],
        "rejected": s.get("rejected_commands"),
        "period_p50_s": s.get("period_p50"), "period_p99_s": s.get("period_p99"),
        "period_max_s": s.get("period_max"),
        "command_latency_p50_s": s.get("command_latency_p50"),
        "command_latency_p99_s": s.get("command_latency_p99"),
        "command_latency_max_s": s.get("command_latency_max"),
        "diverged": diverged, "verdict_valid": bool(out.verdict.get("valid")),
        "verdict_status": out.verdict.get("status"), "verdict_reasons": out.verdict.get("reasons", []),
        "deadline_fraction": plant.get("deadline_fraction"),
        **{name: s.get(name) for name in SUMMARY_COUNTERS if name in s},
        "steal": out.steal, "load_average_before": load_avg, "error": out.error,
        "nodes": nodes_figures(out.per_node, out.wall_time), "domain_id": out.domain_id,
        "log_dir": out.log_dir, "hop_breakdown": s.get("hop_breakdown"),
        "variant": case.variant, "cpu_dma_latency_zero": dma.held,
    }
    print(f"realtime 1 kHz, {seconds:g} s, {case.describe()} ({fnum(steps)} steps): late "
          f"{fnum(entry['late_share'], 100, 3)} % ({fnum(late)}){cut_off_text(entry)}, "
          f"rejected {fnum(entry['rejected'])}, diverged {diverged}, verdict valid {entry['verdict_valid']}")
    print(f"    period p50 {fnum(entry['period_p50_s'], 1e3, 3)} ms, "
          f"p99 {fnum(entry['period_p99_s'], 1e3, 3)} ms, max {fnum(entry['period_max_s'], 1e3, 3)} ms; "
          f"command latency p50 {fnum(entry['command_latency_p50_s'], 1e6)} us, "
          f"p99 {fnum(entry['command_latency_p99_s'], 1e6)} us; "
          f"held {fnum(s.get('held_steps'))}, overruns {fnum(s.get('overruns'))}, "
          f"steps without their road sample {fnum(s.get('road_missing_steps'))}"
          + (" (road lost)" if s.get("road_lost") else ""))
    busy = ""
    if case.background_load:
        busy = f"; background busy loop at {fnum(load.cpu_share, 100)} % of a core"
    print(f"    tuning {tuning} (plant in effect: {entry['tuning_in_effect']}); "
          f"steal {fnum(out.steal, 100, 1)} %; load average before {load_avg:.2f}{busy}")
    if out.error:
        print(f"    RUN FAILED: {out.error}")
        if s.get("error"):
            print(f"    ({s['error']})")
    print_nodes(entry["nodes"])
    if entry["hop_breakdown"]:
        from rig_runtime.hop_trace import breakdown_lines

        print("    hop stamps (rig_runtime.hop_trace; on-time ones sampled):")
        for line in breakdown_lines(entry["hop_breakdown"], indent="      "):
            print(line)
    return entry


def cut_off_text(entry: dict[str, Any]) -> str:
    """``; before the cut-off at step N: x % (a of b)`` for a tripped run, "" otherwise."""
    if entry.get("tripped_at") is None:
        return ""
    return (f"; before the cut-off at step {entry['tripped_at']}: "
            f"{fnum(entry.get('late_share_before_cut_off'), 100, 3)} % "
            f"({fnum(entry.get('late_before_cut_off'))} of {fnum(entry.get('steps_before_cut_off'))})")


def late_causes_text(b: dict[str, Any] | None) -> str:
    """``state 284, wake 230, ...``: the late steps by cause, largest first ("" without any)."""
    causes = (b or {}).get("late_cause") or {}
    return ", ".join(f"{k} {v}" for k, v in sorted(causes.items(), key=lambda kv: -kv[1]) if v)


def middleware_floor_run(seconds: float, tuning: str, domain: int,
                         take: str = "executor") -> dict[str, Any] | None:
    """``middleware_floor.py``'s bare loop with the preset's plant tuning, its figures or None."""
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        import middleware_floor  # type: ignore[import-not-found]

        figures: dict[str, Any] = middleware_floor.measure(seconds, tuning, domain, take=take)
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        progress(f"middleware floor failed: {str(exc)[:300]}")
        return None
    finally:
        sys.path.pop(0)
    figures["line"] = middleware_floor.describe(figures)
    return figures


def floors_table(report: dict[str, Any]) -> list[dict[str, Any]]:
    """OS floor, middleware floor and the rig side by side: one row per realtime run."""
    os_floor = report.get("wakeup_floor") or {}
    rows = []
    for e in report.get("realtime", []):
        d = e["pipeline_steps"]
        mw = (report.get("middleware_floor") or {}).get(e["tuning"]) or {}
        threshold = FLOOR_THRESHOLD_MS.get(d)
        os_share = os_floor.get("late_share_over_ms", {}).get(threshold) if threshold else None
        mw_share = mw.get("late_share", {}).get(str(d)) if d else None
        rig = e.get("late_share")
        before = e.get("late_share_before_cut_off")
        rows.append({
            "pipeline_steps": d, "tuning": e["tuning"], "background_load": e["background_load"],
            "variant": e.get("variant", ""),
            "compensation": e["compensation"], "rig_late_share": rig,
            "os_floor_late_share": os_share, "os_floor_threshold_ms": float(threshold) if threshold else None,
            "middleware_floor_late_share": mw_share,
            "rig_over_os_floor": rig / os_share if rig is not None and os_share else None,
            "rig_over_middleware_floor": rig / mw_share if rig is not None and mw_share else None,
            "tripped_at": e.get("tripped_at"), "rig_late_share_before_cut_off": before,
            "rig_before_cut_off_over_os_floor":
                before / os_share if before is not None and os_share else None,
            "rig_before_cut_off_over_middleware_floor":
                before / mw_share if before is not None and mw_share else None,
            "steal": e.get("steal"), "middleware_floor_steal": mw.get("steal_share"),
            "os_floor_steal": os_floor.get("steal_share"),
        })
    return rows


def print_floors(rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    print("late share at each d's deadline: OS floor (wake-up late by more than the slack) | middleware "
          "floor (bare rclpy loop) | rig (steal of each):")
    for r in rows:
        d = r["pipeline_steps"]
        timing = f"pipelined d={d}" if d else "same_period"
        threshold = f"> {r['os_floor_threshold_ms']:g} ms" if r["os_floor_threshold_ms"] else "n/a"
        variant = f" {r['variant']}" if r["variant"] else ""
        print(f"    {timing:14s} tuning {r['tuning']:8s} load {r['background_load']}{variant}: OS floor "
              f"{fnum(r['os_floor_late_share'], 100, 3)} % ({threshold}, steal "
              f"{fnum(r['os_floor_steal'], 100, 2)} %) | middleware "
              f"{fnum(r['middleware_floor_late_share'], 100, 3)} % "
              f"(steal {fnum(r['middleware_floor_steal'], 100, 2)} %) | rig "
              f"{fnum(r['rig_late_share'], 100, 3)} % "
              f"(steal {fnum(r['steal'], 100, 2)} %) = {fnum(r['rig_over_os_floor'], digits=1)} x OS, "
              f"{fnum(r['rig_over_middleware_floor'], digits=2)} x middleware")
        if r.get("tripped_at") is not None:
            print(f"    {'':14s} before the rig's cut-off at step {r['tripped_at']}: "
                  f"{fnum(r['rig_late_share_before_cut_off'], 100, 3)} % = "
                  f"{fnum(r['rig_before_cut_off_over_os_floor'], digits=1)} x OS, "
                  f"{fnum(r['rig_before_cut_off_over_middleware_floor'], digits=2)} x middleware")


# --- targets ----------------------------------------------------------------------------------


def _target(name: str, description: str, value: Any, limit: float | None, met: bool, run: dict[str, Any],
            conclusive: bool, shown: str, **extra: Any) -> dict[str, Any]:
    return {"name": name, "description": description, "value": value, "limit": limit, "met": bool(met),
            "conclusive": conclusive, "run": run, "shown": shown, "measured": True, **extra}


def _not_measured(name: str, description: str, how: str) -> dict[str, Any]:
    """A target this run did not measure: printed with what would measure it, never met."""
    return {"name": name, "description": description, "value": None, "limit": None, "met": False,
            "conclusive": False, "run": {}, "shown": f"not measured in this run ({how})", "measured": False}


def _share(value: Any) -> str:
    return f"{fnum(value, 100, 3)} % late"


def wakeup_floor_run(seconds: float) -> dict[str, Any] | None:
    """``wakeup_floor.py`` in a child process (it sets its own scheduling), its figures or None."""
    with tempfile.TemporaryDirectory(prefix="bench-floor-") as tmp:
        out = Path(tmp) / "floor.json"
        done = subprocess.run([sys.executable, str(Path(__file__).with_name("wakeup_floor.py")),
                               "--seconds", f"{seconds:g}", "--json", str(out)],
                              capture_output=True, text=True, timeout=seconds + 60, check=False)
        if done.returncode != 0 or not out.exists():
            progress(f"wake-up floor failed (exit {done.returncode}): {done.stderr.strip()[-300:]}")
            return None
        floor: dict[str, Any] = json.loads(out.read_text())
        floor["line"] = done.stdout.strip()
        return floor


def _late_share_target(name: str, description: str, e: dict[str, Any], limit: float | None,
                       floor_text: str, run: dict[str, Any], conclusive: bool) -> dict[str, Any]:
    """A late-share target judged over the run (what the target means), with the share before the
    deadline trip beside it (what the loop did until the trip)."""
    share, before = e.get("late_share"), e.get("late_share_before_cut_off")
    met = share is not None and limit is not None and share <= limit
    shown = f"{_share(share)} against {fnum(limit, 100, 4)} % ({floor_text})"
    if e.get("tripped_at") is not None:
        shown += (f"; before the cut-off at step {e['tripped_at']}: {_share(before)} "
                  f"({'within' if before is not None and limit is not None and before <= limit else 'over'})")
    return _target(name, description, share, limit, met, run, conclusive and limit is not None, shown,
                   value_before_cut_off=before, tripped_at=e.get("tripped_at"),
                   met_before_cut_off=before is not None and limit is not None and before <= limit)


def judge_targets(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The benchmark's targets over the runs it made, the realtime ones as ratios to the floors
    measured in the same run (a run that measured nothing does not meet its target), then every
    target this run did not measure (``measured`` false, with the options that would).
    ``conclusive``: realtime targets need 60 s runs."""
    targets = []
    for e in report.get("lockstep", []):
        if e["rate_hz"] != 1000.0:
            continue
        tuning = e.get("tuning", "none")
        run = {"timing": e["timing"], "pipeline_steps": e["pipeline_steps"], "rate_hz": e["rate_hz"],
               "tuning": tuning}
        label = _lockstep_label(e["timing"], tuning)
        name = _lockstep_target_name(e["timing"], tuning)
        rtf, ratio = e.get("real_time_factor"), e.get("pingpong_ratio")
        targets.append(_target(f"{name}_real_time_factor",
                               f"{label}: at least 3 x real time", rtf, 3.0,
                               rtf is not None and rtf >= 3.0, run, True,
                               f"{fnum(rtf, digits=2)} x real time"))
        targets.append(_target(f"{name}_pingpong_ratio",
                               f"{label}: at least 0.8 of the ping-pong rate", ratio, 0.8,
                               ratio is not None and ratio >= 0.8, run, True,
                               f"{fnum(ratio, digits=2)} of the ping-pong rate"))
    os_floor = report.get("wakeup_floor") or {}
    for e in report.get("realtime", []):
        if e["timing"] != "pipelined" or e["tuning"] != "realtime" or e.get("variant"):
            continue  # the targets are the rig's as it is; a variant is read beside it
        d, loaded = e["pipeline_steps"], e["background_load"] > 0
        run = {key: e[key] for key in
               ("timing", "pipeline_steps", "compensation", "tuning", "background_load", "seconds")}
        conclusive = e["seconds"] >= TARGET_SECONDS
        label = _realtime_label(d, e["compensation"], loaded)
        diverged = e.get("diverged")
        stem = f"realtime_d{d}_{e['compensation']}_{'loaded' if loaded else 'quiet'}"
        targets.append(_target(f"{stem}_no_divergence", f"{label}: nothing diverges", diverged, 0.0,
                               diverged is False, run, conclusive, f"diverged {diverged}"))
        if loaded:
            if d == 2:
                targets.append(_late_share_target(
                    f"{stem}_late_share", f"{label}: under {100 * LOADED_D2_LIMIT:g} % late", e,
                    LOADED_D2_LIMIT, "a fixed limit", run, conclusive))
            continue
        threshold = FLOOR_THRESHOLD_MS.get(d)
        floor_share = os_floor.get("late_share_over_ms", {}).get(threshold) if threshold else None
        if threshold is not None:
            limit = max(FLOOR_FACTOR * floor_share, MIN_LATE_SHARE) if floor_share is not None else None
            targets.append(_late_share_target(
                f"{stem}_late_share_vs_os_floor",
                f"{label}: at most {FLOOR_FACTOR:g}x the OS floor's share late by more than {threshold} ms "
                f"or {100 * MIN_LATE_SHARE:g} %, whichever is larger", e, limit,
                f"OS floor {fnum(floor_share, 100, 4)} %", run, conclusive))
        mw = (report.get("middleware_floor") or {}).get("realtime") or {}
        mw_share = mw.get("late_share", {}).get(str(d))
        steps = e.get("steps") or 0
        if mw_share is not None:
            # one late step is the resolution of a run: a floor of 0 does not ask for less than that
            limit = max(MIDDLEWARE_FACTOR * mw_share, 1.0 / steps if steps else 0.0)
            targets.append(_late_share_target(
                f"{stem}_late_share_vs_middleware_floor",
                f"{label}: within {MIDDLEWARE_FACTOR:g}x the middleware floor's late share at d = {d}", e,
                limit, f"middleware floor {fnum(mw_share, 100, 4)} %", run, conclusive))
    return targets + _unmeasured_targets(report, {t["name"] for t in targets})


def _lockstep_label(timing: str, tuning: str) -> str:
    return (f"lockstep 1 kHz, {timing}" + (" d = 1" if timing == "pipelined" else "")
            + ("" if tuning == "none" else f", tuning {tuning}"))


def _lockstep_target_name(timing: str, tuning: str) -> str:
    """Today's names for the untuned runs; a preset's name appended for the others."""
    return f"lockstep_1khz_{timing}" + ("" if tuning == "none" else f"_{tuning}")


def _realtime_label(d: int, compensation: str, loaded: bool) -> str:
    return (f"realtime 1 kHz, pipelined d = {d}, compensation {compensation}, tuning realtime, "
            + ("one core kept busy" if loaded else "no background load"))


def _unmeasured_targets(report: dict[str, Any], measured: set[str]) -> list[dict[str, Any]]:
    """Every target of the benchmark that ``measured`` (names) lacks, with what would measure it."""
    out = []
    for tuning in LOCKSTEP_TUNINGS:
        for timing in ("same_period", "pipelined"):
            label = _lockstep_label(timing, tuning)
            for key, text in (("real_time_factor", "at least 3 x real time"),
                              ("pingpong_ratio", "at least 0.8 of the ping-pong rate")):
                name = f"{_lockstep_target_name(timing, tuning)}_{key}"
                if name not in measured:
                    out.append(_not_measured(name, f"{label}: {text}",
                                             f"--only all or lockstep --lockstep-tunings {tuning}"))
    compensations = sorted({e["compensation"] for e in report.get("realtime", [])
                            if e["tuning"] == "realtime" and not e.get("variant")}) or [
        (report.get("settings") or {}).get("scenario_compensation") or "profile"]
    has_mw = bool((report.get("middleware_floor") or {}).get("realtime"))
    has_os = bool(report.get("wakeup_floor"))
    for comp in compensations:
        for d, loaded in ((1, False), (2, False), (2, True)):
            stem = f"realtime_d{d}_{comp}_{'loaded' if loaded else 'quiet'}"
            label = _realtime_label(d, comp, loaded)
            how = (f"--tunings realtime --pipeline-steps {d} --background-loads {1 if loaded else 0}")
            wanted = [(f"{stem}_no_divergence", "nothing diverges", how)]
            if loaded:
                wanted.append((f"{stem}_late_share", f"under {100 * LOADED_D2_LIMIT:g} % late", how))
            else:
                wanted.append((f"{stem}_late_share_vs_os_floor",
                               f"at most {FLOOR_FACTOR:g}x the OS floor's share late by more than "
                               f"{FLOOR_THRESHOLD_MS[d]} ms or {100 * MIN_LATE_SHARE:g} %, "
                               "whichever is larger",
                               how if has_os else f"{how}, --floor-seconds > 0"))
                wanted.append((f"{stem}_late_share_vs_middleware_floor",
                               f"within {MIDDLEWARE_FACTOR:g}x the middleware floor's late share at d = {d}",
                               how if has_mw else f"{how}, --floor-seconds > 0 (the middleware floor failed "
                                                  "or was skipped)"))
            out += [_not_measured(name, f"{label}: {text}", why) for name, text, why in wanted
                    if name not in measured]
    out.append(_not_measured("main_job_realtime_valid",
                             "the main job's realtime section: 12 of 12 runs valid on a quiet machine",
                             "`./rig report` measures it: realtime.md, its tolerance beside each run"))
    return out


def print_summary(report: dict[str, Any]) -> None:
    rows = report.get("realtime", [])
    if rows:
        print("realtime runs (late %, late, rejected, period p50/p99/max ms, latency p50/p99 us, "
              "diverged, valid):")
        for e in rows:
            timing = f"pipelined d={e['pipeline_steps']}" if e["pipeline_steps"] else "same_period"
            variant = f" {e['variant']}" if e.get("variant") else ""
            print(f"    {timing:14s} {e['compensation']:9s} tuning {e['tuning']:8s} "
                  f"load {e['background_load']}{variant}: {fnum(e['late_share'], 100, 3):>7s} % "
                  f"{fnum(e['late_count']):>6s} {fnum(e['rejected']):>6s}  "
                  f"{fnum(e['period_p50_s'], 1e3, 3)}/{fnum(e['period_p99_s'], 1e3, 3)}/"
                  f"{fnum(e['period_max_s'], 1e3, 2)}  {fnum(e['command_latency_p50_s'], 1e6)}/"
                  f"{fnum(e['command_latency_p99_s'], 1e6)}  {e['diverged']}  {e['verdict_valid']}  "
                  f"steal {fnum(e['steal'], 100, 1)} %{cut_off_text(e)}")
            causes = late_causes_text(e.get("hop_breakdown"))
            if causes:
                print(f"    {'':14s} late steps by the hop that took their time: {causes}")
    if report.get("targets"):
        print("targets:")
        for t in report["targets"]:
            if not t.get("measured", True):
                print(f"    NOT MEASURED {t['description']}: {t['shown']}")
                continue
            note = "" if t["conclusive"] else f" (indicative: the target is for {TARGET_SECONDS:g} s runs)"
            status = "MET         " if t["met"] else "NOT MET     "
            print(f"    {status} {t['description']}: {t['shown']}{note}")
    floor = report.get("wakeup_floor")
    if floor:
        shares = floor["late_share_over_ms"]
        print(f"machine floor (a loop that only sleeps, {floor['scheduling']}, {floor['seconds']:g} s): woke "
              f"> 0.5 ms late in {100 * shares['0.5']:.3f} % and > 1 ms late in {100 * shares['1']:.3f} % of "
              f"periods; no realtime late share below that is reachable here")
    for preset, mw in (report.get("middleware_floor") or {}).items():
        if mw:
            print(f"middleware floor (bare rclpy loop, preset {preset}): {mw['line']}")
            causes = late_causes_text(mw.get("hop_breakdown"))
            if causes:
                print(f"    late steps by the hop that took their time: {causes}")
    print_floors(report.get("floors") or [])


# --- command line -------------------------------------------------------------------------------


class OneLineParser(argparse.ArgumentParser):
    """Bad input is one line on stderr and exit 2 (argparse would add its usage)."""

    def error(self, message: str) -> NoReturn:
        print(f"bench_graph: error: {message}", file=sys.stderr)
        sys.exit(2)


def int_list(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("expected at least one value")
    return values


def word_list(text: str) -> list[str]:
    values = [v.strip() for v in text.split(",") if v.strip()]
    if not values:
        raise argparse.ArgumentTypeError("expected at least one value")
    return values


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = OneLineParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: short lockstep runs and 5 s realtime runs (unless --seconds)")
    parser.add_argument("--seconds", "--realtime-seconds", dest="seconds", type=float, default=None,
                        help="length of each realtime run [s] (60; 5 with --quick)")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="write every figure as JSON")
    parser.add_argument("--only", choices=("all", "lockstep", "realtime"), default="all",
                        help="lockstep: ping-pong and lockstep only; realtime: the realtime runs only")
    parser.add_argument("--pipeline-steps", type=int_list, default=[0, 1, 2], metavar="D,...",
                        help="realtime timings: 0 = same_period, d >= 1 = pipelined with d (0,1,2)")
    parser.add_argument("--tunings", type=word_list, default=["realtime", "none"], metavar="PRESET,...",
                        help="the launcher's process_tuning presets for the realtime runs (realtime,none)")
    parser.add_argument("--background-loads", type=int_list, default=[0, 1], metavar="N,...",
                        help="busy-loop processes beside each realtime run (0,1)")
    parser.add_argument("--compensation", type=word_list, default=None, metavar="MODE,...",
                        help="controller_node.compensation for the realtime runs (none|predictor|profile; "
                             "default: the scenario's own)")
    parser.add_argument("--lockstep-tunings", type=word_list, default=list(LOCKSTEP_TUNINGS),
                        metavar="PRESET,...",
                        help="the launcher's process_tuning presets for the lockstep runs "
                             f"({','.join(LOCKSTEP_TUNINGS)}; the ping-pong is untuned either way)")
    parser.add_argument("--lockstep-repeats", type=int, default=3,
                        help="runs per lockstep configuration, interleaved; the median is reported (3)")
    parser.add_argument("--floor-seconds", type=float, default=None,
                        help="length of the wake-up floor run before the realtime runs [s] (default: "
                             "--seconds; 0 skips it)")
    parser.add_argument("--domain-base", type=int, default=201,
                        help="ROS_DOMAIN_ID of the first run; the others use the next ones (201)")
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                        help="override for the realtime runs (repeatable): plant_node.deadline_fraction=0.7")
    parser.add_argument("--variant", action="append", default=[], metavar="NAME:ITEM;ITEM",
                        help="a candidate run beside each realtime run, interleaved (repeatable): items "
                             "NODE=TUNING (replaces that node's preset entry), set:NODE.PARAM=VALUE (a "
                             "parameter override) or cpu_dma_latency=0; e.g. "
                             "'gc:plant_node=fifo=50,gc=freeze;controller_node=fifo=50,gc=freeze', "
                             "'road:set:road_node.timing=sampled'")
    parser.add_argument("--tune", action="append", default=[], metavar="NODE=TUNING",
                        help="replaces NODE's entry of each tuning preset (repeatable): "
                             "plant_node=fifo=50,cpus=1; NODE= for none")
    return parser.parse_args(argv)


def realtime_cases(args: argparse.Namespace) -> list[RealtimeCase]:
    compensations: list[str | None] = list(args.compensation) if args.compensation else [None]
    # quiet runs first, then loaded ones; within each, every timing beside the others
    variants = [""] + [Variant.parse(v).name for v in args.variant]
    return [RealtimeCase(d, tuning, load, comp, variant)
            for load in args.background_loads for tuning in args.tunings
            for comp in compensations for d in args.pipeline_steps for variant in variants]


def validate(args: argparse.Namespace) -> tuple[list[RealtimeCase], dict[str, str], float]:
    """Every setting checked before anything runs (a typo must not cost 15 minutes)."""
    from suspension_rig.cli import RigError
    from suspension_rig.launcher import resolve_tuning
    from suspension_rig.scenario import CONTROLLER_NODE, ScenarioError, resolve

    seconds = args.seconds if args.seconds is not None else (5.0 if args.quick else TARGET_SECONDS)
    if not math.isfinite(seconds) or seconds < 1.0:
        raise BenchError(f"--seconds must be at least 1, got {seconds:g}")
    rate = resolve(REALTIME_SCENARIO).rate_hz
    if abs(seconds * rate - round(seconds * rate)) > 1e-6:
        raise BenchError(f"--seconds {seconds:g} is not a whole number of samples at {rate:g} Hz")
    if any(d < 0 for d in args.pipeline_steps):
        raise BenchError("--pipeline-steps: d must be >= 0 (0 = same_period)")
    if any(n < 0 or n > 4 for n in args.background_loads):
        raise BenchError("--background-loads: 0 to 4 busy-loop processes")
    tune: dict[str, str] = {}
    for item in args.tune:
        node, sep, text = item.partition("=")
        if not sep:
            raise BenchError(f"--tune {item!r}: expected NODE=TUNING")
        tune[node] = text
    args.variants = {v.name: v for v in (Variant.parse(text) for text in args.variant)}
    if len(args.variants) != len(args.variant):
        raise BenchError("--variant: every variant needs its own name")
    cases = realtime_cases(args) if args.only != "lockstep" else []
    try:
        for preset in args.lockstep_tunings:
            resolve_tuning(preset)
        args.lockstep_tunings = tuple(args.lockstep_tunings)
        for preset in args.tunings:
            resolve_tuning({**resolve_tuning(preset), **tune})
            for variant in args.variants.values():
                resolve_tuning({**resolve_tuning(preset), **tune, **variant.tune})
        if args.compensation and "compensation" not in resolve(REALTIME_SCENARIO).effective(CONTROLLER_NODE):
            raise BenchError("--compensation: this controller_node has no compensation parameter yet")
        for case in cases:
            realtime_scenario(case, seconds, args.set)
    except (RigError, ScenarioError) as exc:
        raise BenchError(str(exc).splitlines()[0]) from None
    if not 1 <= args.lockstep_repeats <= 20:
        raise BenchError(f"--lockstep-repeats must be in 1..20, got {args.lockstep_repeats}")
    if args.floor_seconds is not None and not (math.isfinite(args.floor_seconds) and args.floor_seconds >= 0):
        raise BenchError(f"--floor-seconds must be >= 0, got {args.floor_seconds:g}")
    count = 4 + len(cases)  # ping-pong, three lockstep runs, one domain per realtime run
    if not 0 <= args.domain_base <= 233 - count:
        raise BenchError(f"--domain-base must leave room for {count} domains in 0..232")
    if args.json is not None:
        parent = args.json.resolve().parent
        if not parent.is_dir() or not os.access(parent, os.W_OK):
            raise BenchError(f"--json {args.json}: directory {parent} does not exist or is not writable")
    return cases, tune, seconds


def machine_facts() -> dict[str, str]:
    """What a figure in the docs names: the CPU model, the kernel, the commit measured."""
    import platform

    model = ""
    try:
        model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                      if line.startswith("model name")), "")
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent,
                                capture_output=True, text=True, timeout=5, check=False).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        commit = ""
    return {"cpu_model": model, "kernel": platform.release(), "commit": commit}


def scenario_compensation() -> str:
    from suspension_rig.scenario import resolve

    return str(controller_settings(resolve(REALTIME_SCENARIO))["compensation"])


def write_json(path: Path, report: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(clean_json(report), indent=2, allow_nan=False) + "\n")
    tmp.replace(path)


def _interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        cases, tune, seconds = validate(args)
    except BenchError as exc:
        print(f"bench_graph: error: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, _interrupt)  # SIGTERM stops like Ctrl-C: runs and load killed
    floor_seconds = seconds if args.floor_seconds is None else args.floor_seconds
    lockstep_estimate = (50 if args.quick else 90) * args.lockstep_repeats * len(args.lockstep_tunings)
    estimate = ((0 if args.only == "realtime" else lockstep_estimate) + len(cases) * (seconds + 9)
                + (floor_seconds if cases else 0))
    progress(f"{len(cases)} realtime runs of {seconds:g} s; about {estimate / 60:.1f} min in all")
    report: dict[str, Any] = {
        "pingpong": None, "lockstep": [], "realtime": [], "wakeup_floor": None, "steal": None, "targets": [],
        "middleware_floor": {}, "floors": [],
        "machine": {"cpus": os.cpu_count(), "load_average_before": os.getloadavg()[0], **machine_facts()},
        "background_load": {"command": ["python", "-S", "-c", BACKGROUND_LOAD_CODE, "<seconds>"],
                            "what": "one pure-Python busy loop per unit of load, default priority, no CPU "
                                    "affinity, started before the run's nodes and killed after them"},
        "settings": {"quick": args.quick, "seconds": seconds, "overrides": args.set, "tune": tune,
                     "scenario": REALTIME_SCENARIO, "domain_base": args.domain_base,
                     "scenario_compensation": scenario_compensation()},
        "complete": False,
    }
    machine = report["machine"]
    print(f"load average before: {os.getloadavg()[0]:.2f} "
          f"({os.cpu_count()} cores, shared: figures vary with load); {machine['cpu_model'] or 'CPU ?'}, "
          f"kernel {machine['kernel']}, commit {machine['commit'] or '?'}")
    ticks = cpu_ticks()
    domain = args.domain_base
    code = 0
    try:
        if args.only != "realtime":
            progress(f"ping-pong (domain {domain})")
            pp_ticks = cpu_ticks()
            pp = ping_pong(2000 if args.quick else 5000, domain)
            pp["steal"] = steal_share(pp_ticks, cpu_ticks())
            report["pingpong"] = pp
            print(f"bare rclpy ping-pong (2 processes, PlantState -> ValveCommand): "
                  f"{pp['round_trips_per_s']:.0f} round trips/s, p50 {pp['p50_round_trip_s'] * 1e6:.0f} us, "
                  f"p99 {pp['p99_round_trip_s'] * 1e6:.0f} us; steal {fnum(pp['steal'], 100, 1)} %")
            report["lockstep"] = lockstep_section(args.quick, pp, [domain + 1, domain + 2, domain + 3],
                                                  args.lockstep_repeats, args.lockstep_tunings)
        domain += 4
        if cases and floor_seconds > 0:
            progress(f"wake-up floor: {floor_seconds:g} s of 1 ms sleeps (benchmarks/wakeup_floor.py)")
            report["wakeup_floor"] = wakeup_floor_run(floor_seconds)
            if report["wakeup_floor"]:
                print(f"wake-up floor: {report['wakeup_floor']['line']}")
        if cases and floor_seconds > 0:
            from suspension_rig.launcher import resolve_tuning

            for preset in dict.fromkeys(case.tuning for case in cases):
                plant_tuning = {**resolve_tuning(preset), **tune}.get("plant_node", "")
                progress(f"middleware floor, preset {preset} ({plant_tuning or 'default'}): "
                         f"{floor_seconds:g} s "
                         f"of a bare 1 kHz rclpy loop (benchmarks/middleware_floor.py, domain {domain - 1})")
                from rig_runtime.node_parameters import ProcessTuning

                # the floor takes its messages as the preset's plant does (wait=set: a reused wait set)
                take = "waitset" if ProcessTuning.parse(plant_tuning).wait_set else "executor"
                mw = middleware_floor_run(floor_seconds, plant_tuning, domain - 1, take)
                report["middleware_floor"][preset] = mw
                if mw:
                    print(f"middleware floor, preset {preset}: {mw['line']}")
                    print("    hop stamps of the bare loop (late decided at d = 1):")
                    from rig_runtime.hop_trace import breakdown_lines

                    for line in breakdown_lines(mw["hop_breakdown"], indent="      "):
                        print(line)
        for index, case in enumerate(cases):
            progress(f"realtime run {index + 1} of {len(cases)}: {case.describe()}, {seconds:g} s "
                     f"(domain {domain + index})")
            report["realtime"].append(realtime_run(case, seconds, args.set, tune, domain + index,
                                                   args.variants.get(case.variant)))
        report["complete"] = True
    except KeyboardInterrupt:
        print("bench_graph: interrupted; the figures so far are kept", file=sys.stderr)
        code = 130
    except BenchError as exc:
        print(f"bench_graph: error: {exc}", file=sys.stderr)
        code = 1
    finally:
        report["steal"] = {"whole_run": steal_share(ticks, cpu_ticks()),
                           "max_of_runs": max((e["steal"] for e in report["lockstep"] + report["realtime"]
                                               if e["steal"] is not None and math.isfinite(e["steal"])),
                                              default=None)}
        report["machine"]["load_average_after"] = os.getloadavg()[0]
        report["floors"] = floors_table(report)
        report["targets"] = judge_targets(report)
        print_summary(report)
        print(f"load average after: {os.getloadavg()[0]:.2f}; steal over the whole benchmark "
              f"{fnum(report['steal']['whole_run'], 100, 1)} %")
        if args.json is not None:
            write_json(args.json, report)
            progress(f"figures written to {args.json}")
    return code


if __name__ == "__main__":
    sys.exit(main())
