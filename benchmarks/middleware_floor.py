"""The middleware's floor for the 1 kHz loop: a bare two-process rclpy loop, paced as the plant.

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


def run_controller(take: str = "executor") -> int:
    """Answer every state with a stamped ValveCommand until SIGINT/SIGTERM."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from rig_runtime.ros_runtime import apply_started_tuning, rig_qos
    from suspension_interfaces.msg import PlantState, ValveCommand

    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    _start("floor_controller")
    node = rclpy.create_node("floor_controller")
    pub = node.create_publisher(ValveCommand, COMMAND_TOPIC, rig_qos())
    command = ValveCommand()
    command.controller = "floor"
    command.pipeline_steps = 1

    def answer(msg: PlantState) -> None:
        taken = time.perf_counter_ns()
        command.header.stamp = msg.header.stamp
        command.run_id = msg.run_id
        command.state_step = msg.step
        command.voltage = msg.body_position  # no law: the floor is the transport
        command.state_taken_ns = taken
        command.law_done_ns = time.perf_counter_ns()
        command.command_sent_ns = time.perf_counter_ns()
        pub.publish(command)

    sub = node.create_subscription(PlantState, STATE_TOPIC, answer, rig_qos(depth=3))
    executor: Any = EventsExecutor()
    executor.add_node(node)
    if take == "waitset":
        executor = WaitSetTaker(sub, PlantState, answer)
    apply_started_tuning("floor_controller")
    parent = os.getppid()
    while not stop and os.getppid() == parent:
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def run_plant(seconds: float, take: str = "executor") -> dict[str, Any]:
    """The paced loop; its figures."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from rig_runtime.hop_trace import HopTrace
    from rig_runtime.ros_runtime import apply_started_tuning, rig_qos, stamp_for_step
    from suspension_interfaces.msg import PlantState, ValveCommand

    in_effect = _start("floor_plant")
    node = rclpy.create_node("floor_plant")
    pub = node.create_publisher(PlantState, STATE_TOPIC, rig_qos())
    trace = HopTrace()
    arrived: dict[int, int] = {}  # step -> when its command was taken [ns]

    def on_command(msg: ValveCommand) -> None:
        taken = time.perf_counter_ns()
        step = int(msg.state_step)
        arrived.setdefault(step, taken)
        trace.taken(step, msg.state_taken_ns, msg.law_done_ns, msg.command_sent_ns, taken)

    sub = node.create_subscription(ValveCommand, COMMAND_TOPIC, on_command, rig_qos())
    executor: Any = EventsExecutor()
    executor.add_node(node)
    in_effect = ",".join(t for t in (in_effect, apply_started_tuning("floor_plant")) if t and t != "default")
    give_up = time.monotonic() + STARTUP_TIMEOUT
    while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
        if time.monotonic() > give_up:
            raise RuntimeError("the floor's controller process did not match within 30 s")
        executor.spin_once(timeout_sec=0.05)
    if take == "waitset":  # matched through the executor; the loop takes from the wait set
        executor = WaitSetTaker(sub, ValveCommand, on_command)
    state = PlantState()
    state.header.frame_id = "quarter_car"
    state.run_id = "floor"

    def publish(k: int) -> int:
        sent = time.perf_counter_ns()
        state.header.stamp = stamp_for_step(k, 1.0 / PERIOD)
        state.step = k
        (state.body_position, state.body_velocity, state.wheel_position, state.wheel_velocity,
         state.load_pressure, state.spool_position) = (1e-3 * k, 0.0, 0.0, 0.0, 0.0, 0.0)
        state.body_acceleration = state.suspension_travel = state.road_height = 0.0
        state.applied_command = 0.0
        pub.publish(state)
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
        "late_share": {str(d): late[d] / decided[d] for d in DELAYS},
        "late_count": {str(d): late[d] for d in DELAYS},
        # from the kept records (all late ones at d = 1, a sample of the rest): indicative
        "same_period_late_in_kept_records": len(same_period_late),
        "round_trip_p50_us": round_trips[len(round_trips) // 2] if round_trips else math.nan,
        "round_trip_p99_us": round_trips[int(0.99 * (len(round_trips) - 1))] if round_trips else math.nan,
        "hop_breakdown": summary,
    }


def _cpu_ticks() -> list[int]:
    with open("/proc/stat") as stat:
        return [int(v) for v in stat.readline().split()[1:9]]


def measure(seconds: float, tuning: str, domain_id: int, timeout: float | None = None,
            take: str = "executor") -> dict[str, Any]:
    """Run both processes on ``domain_id`` with ``RIG_PROCESS_TUNING=tuning`` (one for each
    process: ``plant=...;controller=...`` is not needed, the preset gives both the same); figures."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), RIG_PROCESS_TUNING=tuning)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    me = [sys.executable, str(Path(__file__).resolve())]
    ticks = _cpu_ticks()
    load = os.getloadavg()[0]
    controller = subprocess.Popen([*me, "--role", "controller", "--take", take], env=env,
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        plant = subprocess.run([*me, "--role", "plant", "--seconds", f"{seconds:g}", "--take", take],
                               env=env,
                               capture_output=True, text=True, check=False,
                               timeout=timeout or seconds + STARTUP_TIMEOUT + 30)
    finally:
        controller.send_signal(signal.SIGINT)
        try:
            controller.wait(timeout=5)
        except subprocess.TimeoutExpired:
            controller.kill()
            controller.wait()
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
    return figures


def describe(floor: dict[str, Any]) -> str:
    shares = ", ".join(f"d = {d}: {100 * s:.3f} % ({floor['late_count'][d]})"
                       for d, s in floor["late_share"].items())
    return (f"{floor['steps']} steps in {floor['seconds']:g} s at {floor['process_tuning']} "
            f"(taking by {floor['take']}): late {shares}; "
            f"round trip p50 {floor['round_trip_p50_us']:.0f} us, p99 {floor['round_trip_p99_us']:.0f} us; "
            f"steal {100 * floor['steal_share']:.2f} %, "
            f"load average before {floor['load_average_before']:.2f}")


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
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID (default: a random one in 100-230)")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="also write the figures as JSON")
    args = parser.parse_args(argv)
    if args.role == "controller":
        return run_controller(args.take)
    if not 1 <= args.seconds <= 3600:
        parser.error("--seconds must be in [1, 3600]")
    if args.role == "plant":
        print("FLOOR " + json.dumps(run_plant(args.seconds, args.take)), flush=True)
        return 0
    domain = args.domain_id if args.domain_id is not None else random.randint(100, 230)
    floor = measure(args.seconds, args.tuning, domain, take=args.take)
    print(describe(floor))
    if args.json:
        args.json.write_text(json.dumps(floor, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
