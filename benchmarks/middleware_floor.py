"""The middleware's floor for the 1 kHz loop: a bare two-process rclpy loop, paced as the plant.

Longer than 600 lines on purpose: both processes of the bare loop and its candidate messages live
in this one file, so the floor depends on nothing of the rig but its messages and tuning.

    .venv/bin/python benchmarks/middleware_floor.py --seconds 60 --tuning fifo=50 --json mw.json

Two processes, as the rig's plant and controller but with nothing else: the *plant* publishes a
PlantState (the rig's message, filled as the plant fills it) on the rig's QoS every 1 ms to
absolute deadlines, waiting in an EventsExecutor's ``spin_once`` as plant_node does; the
*controller* answers each state with a ValveCommand stamped as controller_node stamps it. No
road, no law, no integration, no recorder. Both processes get the tuning the launcher's
realtime preset gives the plant and the controller (``RIG_PROCESS_TUNING``, default ``fifo=50``),
before rclpy.init, so the DDS threads have it too.

At each step k the plant drains what has arrived (``spin_once(0)``, as plant_node at the start of
a pipelined step) and counts the command answering state k - d as late at d = 1 and d = 2 if it
is not in: exactly the rule of the rig's pipelined timing, so the late share here is the floor
the rig's late share at the same d is read against (``bench_graph.py`` runs this beside the OS
floor, ``wakeup_floor.py``, and the rig). same_period (d = 0) is given from the stamps: a command
taken within ``deadline_fraction`` (0.7) of its period. The hop stamps (``rig_runtime.hop_trace``,
decided at d = 1) say which hop the late steps lost their time in.

Candidates for a lower floor are measured against each other in one run, interleaved
(``--compare NAME:ITEM;ITEM ...`` with ``--rounds``): ``message=`` the loop's message types (``rig``:
PlantState and ValveCommand, which carry strings and an unbounded profile; ``bounded``:
fixed-size stand-ins of the same content, ``geometry_msgs/AccelWithCovariance`` both ways, so
that Fast DDS may move them by data sharing; ``small``: a 7-number state and a 6-number command,
fixed-size too, the full PlantState published after it on a second topic), ``tuning=`` both
processes' ``RIG_PROCESS_TUNING`` (``fifo=50,dds=51``: the middleware's threads too),
``take=``, ``datasharing=1`` (``RMW_FASTRTPS_USE_QOS_FROM_XML=1`` and a profile asking for data
sharing: rmw_fastrtps_cpp switches it off otherwise, bounded types or not) and
``cpu_dma_latency=0`` (``/dev/cpu_dma_latency`` held at 0 for the run). Each run says whether data
sharing was in use: the ``fast_datasharing_*`` segments Fast DDS creates in /dev/shm for a
data-sharing writer, counted while the loop runs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

PERIOD = 1e-3  # [s] the rig's 1 kHz
DEADLINE_FRACTION = 0.7  # plant_node's default, for the same_period figure
DELAYS = (1, 2)  # the pipelined d the plant decides lateness for at each step
STARTUP_TIMEOUT = 30.0  # [s]
TAKES = ("executor", "waitset")  # how both processes take their messages
STATE_TOPIC = "/floor/state"
COMMAND_TOPIC = "/floor/command"
FULL_STATE_TOPIC = "/floor/state_full"  # message=small: the full PlantState beside the loop's
MESSAGES = ("rig", "bounded", "small")
DATASHARING_GLOB = "fast_datasharing_*"  # Fast DDS's data-sharing pools in /dev/shm
SHM_DIR = Path("/dev/shm")
# rmw_fastrtps_cpp (Jazzy, 8.4) switches data sharing off on every writer and reader unless
# RMW_FASTRTPS_USE_QOS_FROM_XML=1; then the profile's defaults apply, and this one asks for it
# (AUTOMATIC: used where the type is bounded and both ends are on this machine) on top of the
# rig's 0.1 s heartbeat, with the memory policy rmw would have set
DATASHARING_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="floor_writer" is_default_profile="true">
      <qos><data_sharing><kind>AUTOMATIC</kind></data_sharing></qos>
      <times><heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod></times>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
    <data_reader profile_name="floor_reader" is_default_profile="true">
      <qos><data_sharing><kind>AUTOMATIC</kind></data_sharing></qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_reader>
  </profiles>
</dds>
"""


def datasharing_segments() -> set[str]:
    """The data-sharing pools in /dev/shm now (a writer using data sharing creates one)."""
    try:
        return {p.name for p in SHM_DIR.glob(DATASHARING_GLOB)}
    except OSError:
        return set()


class LoopMessages:
    """The loop's two message types and how the bare loop fills and reads them: the rig's own
    (``rig``) or fixed-size stand-ins (``bounded``, ``small``) that Fast DDS can share by data
    sharing, which it uses only for bounded types (no string, no unbounded sequence)."""

    def __init__(self, kind: str) -> None:
        if kind not in MESSAGES:
            raise ValueError(f"message must be one of {', '.join(MESSAGES)}, got {kind!r}")
        self.kind = kind
        from rig_runtime.ros_runtime import stamp_for_step

        self._stamp = stamp_for_step
        if kind == "rig":
            from suspension_interfaces.msg import PlantState, ValveCommand

            self.state_type: Any = PlantState
            self.command_type: Any = ValveCommand
        elif kind == "bounded":  # 6 + 36 float64 each way: the size of the rig's messages
            from geometry_msgs.msg import AccelWithCovariance

            self.state_type = self.command_type = AccelWithCovariance
        else:
            from geometry_msgs.msg import Pose, Wrench

            self.state_type, self.command_type = Pose, Wrench

    def state(self) -> Any:
        msg = self.state_type()
        if self.kind == "rig":
            msg.header.frame_id = "quarter_car"
            msg.run_id = "floor"
        return msg

    def fill_state(self, msg: Any, k: int) -> None:
        """State k as the plant fills it (the stamp, the step, the physics columns)."""
        x1 = 1e-3 * k
        if self.kind == "rig":
            msg.header.stamp = self._stamp(k, 1.0 / PERIOD)
            msg.step = k
            (msg.body_position, msg.body_velocity, msg.wheel_position, msg.wheel_velocity,
             msg.load_pressure, msg.spool_position) = (x1, 0.0, 0.0, 0.0, 0.0, 0.0)
            msg.body_acceleration = msg.suspension_travel = msg.road_height = 0.0
            msg.applied_command = 0.0
        elif self.kind == "bounded":
            c = msg.covariance  # step, stamp, 6 states, 4 derived figures, 5 flags
            c[0], c[1], c[2] = float(k), k * PERIOD, x1
            c[3:17] = 0.0
        else:
            msg.position.x, msg.position.y, msg.position.z = float(k), x1, 0.0
            msg.orientation.x = msg.orientation.y = msg.orientation.z = msg.orientation.w = 0.0

    def state_step(self, msg: Any) -> int:
        if self.kind == "rig":
            return int(msg.step)
        return int(msg.covariance[0] if self.kind == "bounded" else msg.position.x)

    def command(self) -> Any:
        msg = self.command_type()
        if self.kind == "rig":
            msg.controller = "floor"
            msg.pipeline_steps = 1
        return msg

    def fill_command(self, out: Any, state: Any, taken: int) -> None:
        """The answer to ``state``, stamped as controller_node stamps it (no law: the floor is the
        transport)."""
        if self.kind == "rig":
            out.header.stamp = state.header.stamp
            out.run_id = state.run_id
            out.state_step = state.step
            out.voltage = state.body_position
            out.state_taken_ns = taken
            out.law_done_ns = time.perf_counter_ns()
            out.command_sent_ns = time.perf_counter_ns()
        elif self.kind == "bounded":  # step, voltage, 3 stamps (ns, exact in a float64), profile
            c = out.covariance
            c[0], c[1], c[2] = state.covariance[0], state.covariance[2], float(taken)
            c[3] = float(time.perf_counter_ns())
            c[4] = float(time.perf_counter_ns())
        else:
            out.force.x, out.force.y, out.force.z = state.position.x, state.position.y, float(taken)
            out.torque.x = float(time.perf_counter_ns())
            out.torque.y = float(time.perf_counter_ns())

    def command_fields(self, msg: Any) -> tuple[int, int, int, int]:
        """(state step, state taken, law done, command sent) of a command."""
        if self.kind == "rig":
            return int(msg.state_step), msg.state_taken_ns, msg.law_done_ns, msg.command_sent_ns
        if self.kind == "bounded":
            c = msg.covariance
            return int(c[0]), int(c[2]), int(c[3]), int(c[4])
        return int(msg.force.x), int(msg.force.z), int(msg.torque.x), int(msg.torque.y)


def _start(name: str) -> Any:
    """Tuning, the rig's DDS defaults, rclpy.init: as every rig process starts."""
    import rclpy

    from rig_runtime.ros_environment import default_rig_dds
    from rig_runtime.ros_runtime import tune_process

    in_effect = tune_process(name)
    default_rig_dds()
    rclpy.init()
    return in_effect


class WaitSetTaker:
    """Messages of one subscription taken from a reused rcl wait set instead of an executor's
    ``spin_once``: the candidate for the critical path without the executor's bookkeeping."""

    def __init__(self, sub: Any, msg_type: Any, handle: Any) -> None:
        import rclpy
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        self._sub, self._type, self._handle = sub, msg_type, handle
        self._ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, rclpy.get_default_context().handle)

    def spin_once(self, timeout_sec: float) -> None:
        ws = self._ws
        ws.clear_entities()
        ws.add_subscription(self._sub.handle)
        ws.wait(max(0, round(timeout_sec * 1e9)))
        if ws.get_ready_entities("subscription"):
            while (taken := self._sub.handle.take_message(self._type, False)) is not None:
                self._handle(taken[0])


def run_controller(take: str = "executor", message: str = "rig") -> int:
    """Answer every state with a stamped command until SIGINT/SIGTERM."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from rig_runtime.ros_runtime import apply_started_tuning, rig_qos

    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    _start("floor_controller")
    messages = LoopMessages(message)
    node = rclpy.create_node("floor_controller")
    pub = node.create_publisher(messages.command_type, COMMAND_TOPIC, rig_qos())
    command = messages.command()

    def answer(msg: Any) -> None:
        messages.fill_command(command, msg, time.perf_counter_ns())
        pub.publish(command)

    sub = node.create_subscription(messages.state_type, STATE_TOPIC, answer, rig_qos(depth=3))
    executor: Any = EventsExecutor()
    executor.add_node(node)
    if take == "waitset":
        executor = WaitSetTaker(sub, messages.state_type, answer)
    apply_started_tuning("floor_controller")
    parent = os.getppid()
    while not stop and os.getppid() == parent:
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def run_plant(seconds: float, take: str = "executor", message: str = "rig") -> dict[str, Any]:
    """The paced loop; its figures."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from rig_runtime.hop_trace import HopTrace
    from rig_runtime.ros_runtime import apply_started_tuning, rig_qos
    from suspension_interfaces.msg import PlantState

    segments_before = datasharing_segments()
    in_effect = _start("floor_plant")
    messages = LoopMessages(message)
    node = rclpy.create_node("floor_plant")
    pub = node.create_publisher(messages.state_type, STATE_TOPIC, rig_qos())
    # message=small: the full state still goes out, after the loop's, for the readers off the loop
    full_pub = node.create_publisher(PlantState, FULL_STATE_TOPIC, rig_qos()) if message == "small" else None
    trace = HopTrace()
    arrived: dict[int, int] = {}  # step -> when its command was taken [ns]

    def on_command(msg: Any) -> None:
        taken = time.perf_counter_ns()
        step, state_taken, law_done, command_sent = messages.command_fields(msg)
        arrived.setdefault(step, taken)
        trace.taken(step, state_taken, law_done, command_sent, taken)

    sub = node.create_subscription(messages.command_type, COMMAND_TOPIC, on_command, rig_qos())
    executor: Any = EventsExecutor()
    executor.add_node(node)
    in_effect = ",".join(t for t in (in_effect, apply_started_tuning("floor_plant")) if t and t != "default")
    give_up = time.monotonic() + STARTUP_TIMEOUT
    while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
        if time.monotonic() > give_up:
            raise RuntimeError("the floor's controller process did not match within 30 s")
        executor.spin_once(timeout_sec=0.05)
    if take == "waitset":  # matched through the executor; the loop takes from the wait set
        executor = WaitSetTaker(sub, messages.command_type, on_command)
    state = messages.state()
    full = LoopMessages("rig") if full_pub is not None else None
    full_state = full.state() if full is not None else None

    def publish(k: int) -> int:
        sent = time.perf_counter_ns()
        messages.fill_state(state, k)
        pub.publish(state)
        if full is not None and full_pub is not None:
            full.fill_state(full_state, k)
            full_pub.publish(full_state)
        return sent

    # step 0 is a handshake, as in the rig: the schedule starts once the controller answered
    trace.sent(0, sent0 := publish(0), sent0)
    while 0 not in arrived:
        if time.monotonic() > give_up:
            raise RuntimeError("the floor's controller did not answer state 0")
        executor.spin_once(timeout_sec=0.05)
    trace.close(0, False)
    n = round(seconds / PERIOD)
    late = {d: 0 for d in DELAYS}
    start = time.perf_counter()
    period_ns = round(PERIOD * 1e9)
    start_ns = round(start * 1e9)
    for k in range(1, n + 1):
        wake = start + k * PERIOD
        while True:  # plant_node._sleep_until: spin while waiting, late answers are drained
            now = time.perf_counter()
            if now >= wake:
                break
            executor.spin_once(timeout_sec=wake - now)
        sent = publish(k)
        trace.sent(k, start_ns + k * period_ns, sent)
        executor.spin_once(timeout_sec=0.0)
        for d in DELAYS:
            j = k - d
            if j >= 1 and j not in arrived:
                late[d] += 1
        if k - 1 >= 1:
            trace.close(k - 1, (k - 1) not in arrived, start_ns + k * period_ns)
        for old in [j for j in arrived if j < k - 10]:
            del arrived[old]
    segments = datasharing_segments() - segments_before  # before the shutdown removes them
    decided = {d: n - d for d in DELAYS}
    records = trace.records()
    summary = trace.summary()
    same_period_late = [r for r in records if not r.command_taken
                        or r.command_taken - r.scheduled > DEADLINE_FRACTION * period_ns]
    round_trips = sorted((r.command_taken - r.state_sent) / 1e3 for r in records
                         if r.command_taken and r.state_sent and not r.late)
    node.destroy_node()
    rclpy.shutdown()
    return {
        "seconds": n * PERIOD, "steps": n, "take": take, "process_tuning": in_effect or "default",
        "message": message, "state_type": _type_name(messages.state_type),
        "command_type": _type_name(messages.command_type),
        # data-sharing pools that appeared while the loop ran (both processes' writers): > 0 means
        # Fast DDS moved the loop's samples by data sharing
        "datasharing_segments": len(segments),
        "late_share": {str(d): late[d] / decided[d] for d in DELAYS},
        "late_count": {str(d): late[d] for d in DELAYS},
        # from the kept records (all late ones at d = 1, a sample of the rest): indicative
        "same_period_late_in_kept_records": len(same_period_late),
        "round_trip_p50_us": round_trips[len(round_trips) // 2] if round_trips else math.nan,
        "round_trip_p99_us": round_trips[int(0.99 * (len(round_trips) - 1))] if round_trips else math.nan,
        "hop_breakdown": summary,
    }


def _type_name(msg_type: Any) -> str:
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def _cpu_ticks() -> list[int]:
    with open("/proc/stat") as stat:
        return [int(v) for v in stat.readline().split()[1:9]]


class DmaLatencyZero:
    """``/dev/cpu_dma_latency`` held at 0 us while open, as cyclictest does (the kernel keeps the
    CPUs out of deep idle states); a refusal is kept in ``held`` and the run goes on without."""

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
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._fd is not None:
            os.close(self._fd)


def measure(seconds: float, tuning: str, domain_id: int, timeout: float | None = None,
            take: str = "executor", message: str = "rig", dma_latency_zero: bool = False,
            datasharing: bool = False) -> dict[str, Any]:
    """Run both processes on ``domain_id`` with ``RIG_PROCESS_TUNING=tuning`` (one for each
    process: ``plant=...;controller=...`` is not needed, the preset gives both the same); figures."""
    LoopMessages(message)  # a wrong kind or a missing message package fails here, not in a child
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), RIG_PROCESS_TUNING=tuning)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    profile_dir = tempfile.TemporaryDirectory(prefix="floor-dds-")
    if datasharing:
        profile = Path(profile_dir.name) / "datasharing.xml"
        profile.write_text(DATASHARING_PROFILE)
        env.update(FASTRTPS_DEFAULT_PROFILES_FILE=str(profile), RMW_FASTRTPS_USE_QOS_FROM_XML="1")
    me = [sys.executable, str(Path(__file__).resolve())]
    ticks = _cpu_ticks()
    load = os.getloadavg()[0]
    with DmaLatencyZero(dma_latency_zero) as dma:
        controller = subprocess.Popen([*me, "--role", "controller", "--take", take, "--message", message],
                                      env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            plant = subprocess.run([*me, "--role", "plant", "--seconds", f"{seconds:g}", "--take", take,
                                    "--message", message],
                                   env=env, capture_output=True, text=True, check=False,
                                   timeout=timeout or seconds + STARTUP_TIMEOUT + 30)
        finally:
            controller.send_signal(signal.SIGINT)
            try:
                controller.wait(timeout=5)
            except subprocess.TimeoutExpired:
                controller.kill()
                controller.wait()
            profile_dir.cleanup()
    lines = [line for line in plant.stdout.splitlines() if line.startswith("FLOOR ")]
    if plant.returncode != 0 or not lines:
        raise RuntimeError(f"middleware floor failed (exit {plant.returncode}): "
                           f"{plant.stderr.strip()[-300:]}")
    figures: dict[str, Any] = json.loads(lines[-1][len("FLOOR "):])
    after = _cpu_ticks()
    total = sum(after) - sum(ticks)
    figures["steal_share"] = (after[7] - ticks[7]) / total if total > 0 else math.nan
    figures["load_average_before"] = load
    figures["tuning_requested"] = tuning
    figures["cpu_dma_latency_zero"] = dma.held
    figures["datasharing_requested"] = datasharing
    return figures


def describe(floor: dict[str, Any]) -> str:
    shares = ", ".join(f"d = {d}: {100 * s:.3f} % ({floor['late_count'][d]})"
                       for d, s in floor["late_share"].items())
    extra = ""
    if floor.get("message", "rig") != "rig":
        extra += f", message {floor['message']} ({floor['state_type']} / {floor['command_type']})"
    if "datasharing_segments" in floor:
        extra += f", data sharing {'in use' if floor['datasharing_segments'] else 'not in use'}"
    if floor.get("cpu_dma_latency_zero"):
        extra += f", cpu_dma_latency 0: {floor['cpu_dma_latency_zero']}"
    return (f"{floor['steps']} steps in {floor['seconds']:g} s at {floor['process_tuning']} "
            f"(taking by {floor['take']}{extra}): late {shares}; "
            f"round trip p50 {floor['round_trip_p50_us']:.0f} us, p99 {floor['round_trip_p99_us']:.0f} us; "
            f"steal {100 * floor['steal_share']:.2f} %, "
            f"load average before {floor['load_average_before']:.2f}")


def parse_candidate(text: str, defaults: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """``NAME:message=bounded;tuning=fifo=50,dds=51;take=waitset;cpu_dma_latency=0`` -> (name,
    measure()'s keyword arguments, the unnamed ones from ``defaults``); ValueError saying why."""
    name, sep, spec = text.partition(":")
    if not sep or not name.strip():
        raise ValueError(f"--compare {text!r}: expected NAME:KEY=VALUE;KEY=VALUE")
    out = dict(defaults)
    for item in (i.strip() for i in spec.split(";") if i.strip()):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"--compare {text!r}: item {item!r} is not KEY=VALUE")
        if key == "message":
            if value not in MESSAGES:
                raise ValueError(f"--compare {text!r}: message must be one of {', '.join(MESSAGES)}")
            out["message"] = value
        elif key == "tuning":
            out["tuning"] = value
        elif key == "take":
            if value not in TAKES:
                raise ValueError(f"--compare {text!r}: take must be one of {', '.join(TAKES)}")
            out["take"] = value
        elif key == "datasharing":
            if value not in ("0", "1"):
                raise ValueError(f"--compare {text!r}: datasharing is 0 or 1")
            out["datasharing"] = value == "1"
        elif key == "cpu_dma_latency":
            if value != "0":
                raise ValueError(f"--compare {text!r}: cpu_dma_latency can only be held at 0")
            out["dma_latency_zero"] = True
        else:
            raise ValueError(f"--compare {text!r}: unknown key {key!r} "
                             "(message, tuning, take, datasharing, cpu_dma_latency)")
    return name.strip(), out


def compare(candidates: list[tuple[str, dict[str, Any]]], seconds: float, rounds: int,
            domain_id: int) -> dict[str, Any]:
    """Every candidate once per round, the order rotating each round (a slow phase of a shared
    machine hits each of them); per candidate its runs and the median late share at each d."""
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in candidates}
    for r in range(rounds):
        for i in range(len(candidates)):
            name, kwargs = candidates[(i + r) % len(candidates)]
            print(f"[middleware_floor {time.strftime('%H:%M:%S')}] round {r + 1}/{rounds}: {name}",
                  file=sys.stderr, flush=True)
            try:
                figures = measure(seconds, domain_id=domain_id, **kwargs)
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                figures = {"error": str(exc)[:300]}
            figures["round"] = r + 1
            runs[name].append(figures)
            line = describe(figures) if "error" not in figures else figures["error"]
            print(f"  {name}: {line}", flush=True)
    summary: dict[str, Any] = {}
    for name, kwargs in candidates:
        done = [f for f in runs[name] if "error" not in f]
        summary[name] = {
            "settings": {k: v for k, v in kwargs.items()},
            "median_late_share": {str(d): _median([f["late_share"][str(d)] for f in done]) for d in DELAYS},
            "late_share_by_round": {str(d): [f["late_share"][str(d)] for f in done] for d in DELAYS},
            "datasharing": [bool(f.get("datasharing_segments")) for f in done],
            "runs": runs[name],
        }
    return {"seconds": seconds, "rounds": rounds, "candidates": summary}


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    if not ordered:
        return math.nan
    mid = len(ordered) // 2
    return ordered[mid] if len(ordered) % 2 else 0.5 * (ordered[mid - 1] + ordered[mid])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--role", choices=("measure", "plant", "controller"), default="measure",
                        help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=60.0, help="length of the run [s] (default 60)")
    parser.add_argument("--tuning", default="fifo=50",
                        help="RIG_PROCESS_TUNING of both processes (default fifo=50, the realtime preset's)")
    parser.add_argument("--take", choices=TAKES, default="executor",
                        help="how both processes take their messages: an EventsExecutor's spin_once, as the "
                             "rig's nodes (default), or a reused wait set")
    parser.add_argument("--message", choices=MESSAGES, default="rig",
                        help="the loop's message types: rig (PlantState / ValveCommand, default), bounded "
                             "(fixed-size stand-ins, data sharing possible), small (7 / 6 numbers, the full "
                             "state on a second topic)")
    parser.add_argument("--cpu-dma-latency-zero", action="store_true",
                        help="hold /dev/cpu_dma_latency at 0 for the run (as cyclictest does)")
    parser.add_argument("--datasharing", action="store_true",
                        help="let Fast DDS use data sharing (RMW_FASTRTPS_USE_QOS_FROM_XML=1 and a profile "
                             "asking for it; only bounded message types can use it)")
    parser.add_argument("--compare", action="append", default=[], metavar="NAME:KEY=VALUE;...",
                        help="a candidate measured interleaved with the others (repeatable; keys message, "
                             "tuning, take, cpu_dma_latency=0; the others from the options above), e.g. "
                             "'bounded:message=bounded'")
    parser.add_argument("--rounds", type=int, default=1,
                        help="with --compare: runs of each candidate, the order rotating (default 1)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID (default: a random one in 100-230)")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="also write the figures as JSON")
    args = parser.parse_args(argv)
    if args.role == "controller":
        return run_controller(args.take, args.message)
    if not 1 <= args.seconds <= 3600:
        parser.error("--seconds must be in [1, 3600]")
    if args.role == "plant":
        print("FLOOR " + json.dumps(run_plant(args.seconds, args.take, args.message)), flush=True)
        return 0
    domain = args.domain_id if args.domain_id is not None else random.randint(100, 230)
    defaults = {"tuning": args.tuning, "take": args.take, "message": args.message,
                "dma_latency_zero": args.cpu_dma_latency_zero, "datasharing": args.datasharing}
    if args.compare:
        if not 1 <= args.rounds <= 50:
            parser.error("--rounds must be in 1..50")
        try:
            candidates = [parse_candidate(text, defaults) for text in args.compare]
        except ValueError as exc:
            parser.error(str(exc))
        if len({name for name, _ in candidates}) != len(candidates):
            parser.error("--compare: every candidate needs its own name")
        result = compare(candidates, args.seconds, args.rounds, domain)
        print(f"median late share over {args.rounds} interleaved rounds of {args.seconds:g} s:")
        for name, c in result["candidates"].items():
            shares = ", ".join(f"d = {d}: {100 * v:.3f} % (rounds "
                               + " / ".join(f"{100 * x:.3f}" for x in c["late_share_by_round"][d]) + ")"
                               for d, v in c["median_late_share"].items())
            sharing = "data sharing " + ("in use" if c["datasharing"] and all(c["datasharing"]) else
                                         "not in use" if not any(c["datasharing"]) else "in some runs")
            print(f"    {name:14s} {shares}; {sharing}")
        if args.json:
            args.json.write_text(json.dumps(result, indent=2) + "\n")
        return 0
    floor = measure(args.seconds, args.tuning, domain, take=args.take, message=args.message,
                    dma_latency_zero=args.cpu_dma_latency_zero, datasharing=args.datasharing)
    print(describe(floor))
    if args.json:
        args.json.write_text(json.dumps(floor, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
