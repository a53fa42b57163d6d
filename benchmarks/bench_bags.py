"""Benchmark of the bag tools: recorder throughput, bag size, player timing accuracy.

    python benchmarks/bench_bags.py [--seconds 5] [--rates 1000,2000,4000]

1. Recorder throughput: a publisher process sends the rig's five stamped topics (RoadSample,
   PlantState, RigTiming, ValveCommand, ControllerStatus) at each step rate under sim time
   (with /clock); the recorder records them; drops = published - recorded.
2. Bag size per simulated minute of the rig's topics (from the 1 kHz run).
3. Player timing accuracy: the 1 kHz bag is replayed into a subscriber in this process; the
   error of every message is (receipt - first receipt) - (log time - first log time).

Every process runs on its own ROS_DOMAIN_ID with LOCALHOST discovery and logs in a temp dir.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
RIG_QOS_DEPTH = 1000  # rig_runtime.ros_runtime.RIG_QOS_DEPTH when this was measured
RIG_TOPICS = "['/clock','/road','/plant/state','/plant/timing','/controller/command','/controller/status']"
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def publish(rate: float, seconds: float, depth: int) -> int:
    """Publisher process: the rig's topics, stamped t_k = k / rate, each step after its /clock."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from suspension_interfaces.msg import ControllerStatus, PlantState, RigTiming, RoadSample, ValveCommand

    rclpy.init()
    node = rclpy.create_node("bench_rig_publisher")
    # The publishers' history is the window in which a recorder that fell behind still gets
    # every sample retransmitted (the rig's nodes use ros_runtime.RIG_QOS_DEPTH).
    qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
    topics = {
        "/road": RoadSample,
        "/plant/state": PlantState,
        "/plant/timing": RigTiming,
        "/controller/command": ValveCommand,
        "/controller/status": ControllerStatus,
    }
    pubs = {name: node.create_publisher(t, name, qos) for name, t in topics.items()}
    clock_pub = node.create_publisher(Clock, "/clock", qos)
    while any(p.get_subscription_count() < 1 for p in pubs.values()):
        time.sleep(0.01)
    time.sleep(0.5)
    steps = int(rate * seconds)
    messages = {name: t() for name, t in topics.items()}
    messages["/controller/status"].controller = "adaptive_ii"
    messages["/controller/status"].error_names = ["z1", "z2", "z3", "z4"]
    messages["/controller/status"].error_coordinates = [0.1, 0.2, 0.3, 0.4]
    messages["/plant/timing"].mode = "lockstep"
    start = time.perf_counter()
    for k in range(steps):
        target = start + k / rate
        while time.perf_counter() < target:
            pass
        ns = round(k * 1e9 / rate)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(ns, 1_000_000_000)
        clock_pub.publish(clock)
        for name, msg in messages.items():
            msg.header.stamp = clock.clock
            if hasattr(msg, "step"):
                msg.step = k
            else:
                msg.state_step = k
            pubs[name].publish(msg)
    elapsed = time.perf_counter() - start
    from rclpy.duration import Duration

    for p in [*pubs.values(), clock_pub]:
        p.wait_for_all_acked(Duration(seconds=10.0))
    print(f"published {steps * 6} in {elapsed:.3f} s", flush=True)
    rclpy.try_shutdown()
    return 0


def env_for(domain: int, log_dir: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(log_dir),
        PYTHONUNBUFFERED="1",
    )
    return env


def wait_for(path: Path, text: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors="replace"):
            return
        time.sleep(0.05)
    raise RuntimeError(f"{path}: no {text!r}:\n{path.read_text(errors='replace') if path.exists() else ''}")


def recorder_run(
    rate: float, seconds: float, domain: int, work: Path, queue_depth: int = 0, publisher_depth: int = 200
) -> dict[str, Any]:
    bag = work / f"bag_{int(rate)}"
    env = env_for(domain, work / "log")
    out = work / f"recorder_{int(rate)}.out"
    recorder = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "suspension_bags.recorder_node",
            "--ros-args",
            "-p",
            f"output:={bag}",
            "-p",
            "use_sim_time:=true",
            "-p",
            f"topics:={RIG_TOPICS}",
            *(["-p", f"queue_depth:={queue_depth}"] if queue_depth else []),
        ],
        env=env,
        stdout=open(out, "w"),
        stderr=subprocess.STDOUT,
    )
    try:
        wait_for(out, "recorder ready")
        cpu_before = _cpu_seconds(recorder.pid)
        t0 = time.monotonic()
        done = subprocess.run(
            [
                sys.executable,
                __file__,
                "publish",
                "--rate",
                str(rate),
                "--seconds",
                str(seconds),
                "--depth",
                str(publisher_depth),
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=seconds * 20 + 60,
        )
        wall = time.monotonic() - t0
        cpu = _cpu_seconds(recorder.pid) - cpu_before
        if done.returncode != 0:
            raise RuntimeError(done.stdout + done.stderr)
        published = int(done.stdout.split()[1])
        publish_seconds = float(done.stdout.split()[3])
    finally:
        stop_at = time.monotonic()
        recorder.send_signal(2)
        recorder.wait(timeout=120)
        drain = time.monotonic() - stop_at
    text = out.read_text()
    recorded = int(text.split("wrote ", 1)[1].split()[0])
    size = sum(f.stat().st_size for f in bag.glob("*.mcap"))
    return {
        "rate": rate,
        "published": published,
        "recorded": recorded,
        "drops": published - recorded,
        "publish_rate": published / publish_seconds,
        "size": size,
        "sim_seconds": seconds,
        "recorder_cpu": cpu / max(wall, 1e-9),
        "bag": str(bag),
        "drain": drain,
    }


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def player_accuracy(bag: str, domain: int, work: Path, topic: str = "/plant/state") -> dict[str, float]:
    """Replay ``bag`` (wall timing of its log times) and time the arrivals of ``topic`` here."""
    os.environ.update(env_for(domain, work / "log"))
    import numpy as np
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from suspension_bags.reader import BagReader
    from suspension_interfaces.msg import PlantState

    with BagReader(bag) as reader:
        log_times = np.array([m.log_time for m in reader.messages([topic])], dtype=float) * 1e-9
    rclpy.init(domain_id=domain)
    node = rclpy.create_node("bench_player_receiver")
    arrivals: list[float] = []
    node.create_subscription(
        PlantState,
        topic,
        lambda _m: arrivals.append(time.perf_counter()),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
        raw=True,
    )
    executor = EventsExecutor()
    executor.add_node(node)
    out = work / "player.out"
    player = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "suspension_bags.player_node",
            "--ros-args",
            "-p",
            f"bag:={bag}",
            "-p",
            f"topics:=['{topic}']",
            "-p",
            "wait_for_subscribers:=1",
        ],
        env=env_for(domain, work / "log"),
        stdout=open(out, "w"),
        stderr=subprocess.STDOUT,
    )
    deadline = time.monotonic() + log_times[-1] - log_times[0] + 60
    while player.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    end = time.monotonic() + 1.0
    while time.monotonic() < end and len(arrivals) < log_times.size:
        executor.spin_once(timeout_sec=0.01)
    executor.shutdown(timeout_sec=1.0)
    rclpy.try_shutdown()
    got = np.array(arrivals)
    n = min(got.size, log_times.size)
    error = (got[:n] - got[0]) - (log_times[:n] - log_times[0])
    error -= np.median(error)  # a constant latency is not a timing error
    return {
        "received": float(got.size),
        "expected": float(log_times.size),
        "median_abs_us": float(np.median(np.abs(error)) * 1e6),
        "p99_abs_us": float(np.percentile(np.abs(error), 99) * 1e6),
        "max_abs_us": float(np.max(np.abs(error)) * 1e6),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd")
    pub = sub.add_parser("publish")
    pub.add_argument("--rate", type=float, required=True)
    pub.add_argument("--seconds", type=float, required=True)
    pub.add_argument("--depth", type=int, default=RIG_QOS_DEPTH)
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated (and wall) seconds per run")
    parser.add_argument("--rates", default="1000,2000,4000", help="step rates [Hz] (x 6 messages per step)")
    parser.add_argument("--queue-depth", type=int, default=0, help="recorder queue_depth (0: its default)")
    parser.add_argument(
        "--publisher-depth",
        type=int,
        default=RIG_QOS_DEPTH,
        help="publishers' QoS depth (default: the rig's)",
    )
    parser.add_argument("--keep", action="store_true", help="keep the bags")
    args = parser.parse_args()
    if args.cmd == "publish":
        return publish(args.rate, args.seconds, args.depth)
    work = Path(tempfile.mkdtemp(prefix="bench_bags_"))
    sys.path.insert(0, str(REPO / "tests"))
    from ros_env import DomainIdAllocator  # the tests' domain locks: no other run shares a domain

    domains = DomainIdAllocator(start=150)
    try:
        results = []
        for rate in (float(r) for r in args.rates.split(",")):
            r = recorder_run(
                rate, args.seconds, domains.acquire(), work, args.queue_depth, args.publisher_depth
            )
            results.append(r)
            print(
                f"recorder @ {rate:.0f} steps/s x 6 topics: published {r['published']} "
                f"({r['publish_rate']:.0f} msg/s achieved), recorded {r['recorded']}, drops {r['drops']}, "
                f"recorder CPU {100 * r['recorder_cpu']:.0f} %, stop took {r['drain']:.1f} s",
                flush=True,
            )
        base = results[0]
        per_minute = base["size"] / base["sim_seconds"] * 60.0
        print(
            f"bag size: {base['size'] / 1e6:.2f} MB for {base['sim_seconds']:g} s at {base['rate']:.0f} Hz "
            f"-> {per_minute / 1e6:.1f} MB per simulated minute (zstd chunks)",
            flush=True,
        )
        acc = player_accuracy(base["bag"], domains.acquire(), work)
        print(
            f"player timing (1 kHz /plant/state, {acc['received']:.0f}/{acc['expected']:.0f} received): "
            f"|error| median {acc['median_abs_us']:.0f} us, p99 {acc['p99_abs_us']:.0f} us, "
            f"max {acc['max_abs_us']:.0f} us",
            flush=True,
        )
    finally:
        domains.release_all()
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
        subprocess.run([str(Path(sys.executable).with_name("fastdds")), "shm", "clean"], capture_output=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
