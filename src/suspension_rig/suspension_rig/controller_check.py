"""``rig check-controller``: run the controller contract's checks against the controller on a domain.

Three phases against whatever controller answers on ``domain_id`` (docs/controller_contract.md):

1. **lockstep**, run by the check's own plant: the rig's pure ``SampledPlant`` (the steps
   plant_node integrates) on the paper bump at ``LOCKSTEP_RATE_HZ``, a rate nobody told the
   controller. It publishes one state at a time and waits for the next command, pairing answers
   by arrival, so a wrong echo is reported as that and nothing else; one state (``SKIPPED_STEP``)
   is never sent, to see what the controller does after a gap.
2. **realtime** at 1 kHz, pipelined with d = 1: the rig's own road, plant_node and no controller
   (``--controller external``), with an observer of /plant/state and /controller/command that
   timestamps every arrival (the deadline rule) and the plant's summary (its latency and late
   share).
3. **baseline** (optional): the same realtime run with the rig's own controller_node on a free
   domain, for the latency and late share side by side.

The rules themselves are pure (``controller_rules``); this module only observes and runs.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from rig_runtime.rig_topics import CONTROLLER_COMMAND, PLANT_STATE
from suspension_rig.controller_rules import CommandSeen, Phase, StateSeen

LOCKSTEP_RATE_HZ = 500.0  # not the rig's 1 kHz default: a controller must not need to be told
SKIPPED_STEP = 40  # the lockstep phase never sends this state
# [s] wall time the lockstep phase waits for each answer: long, since a controller starved for a
# moment on a loaded machine still answers, and its late answer must not be paired with the next
# state; once one state went unanswered, the short wait (a stopped controller then costs
# 0.5 s a state, not 5)
ANSWER_TIMEOUT = 5.0
ANSWER_TIMEOUT_AFTER_SILENCE = 0.5
REALTIME_SCENARIO = "realtime_1khz_demo"
OBSERVER_SETTLE = 0.5  # [s] for DDS to forget the lockstep phase's publisher before the rig probes

Progress = Callable[[str], None]


class CheckError(RuntimeError):
    """The check could not run (no controller answered, the rig failed to start): one line."""


@dataclass
class PhaseRecord:
    phase: Phase
    body_acceleration: list[float] = field(default_factory=list)  # [m/s^2] per state, in order
    summary: dict[str, Any] = field(default_factory=dict)  # the plant's summary (realtime)
    note: str = ""  # how the run ended, if not well


def _command_seen(msg: Any, at: float) -> CommandSeen:
    return CommandSeen(
        state_step=int(msg.state_step), stamp_ns=_stamp_ns(msg.header.stamp),
        run_id=str(msg.run_id), voltage=float(msg.voltage), profile=tuple(float(v) for v in msg.profile),
        pipeline_steps=int(msg.pipeline_steps), controller=str(msg.controller), at=at,
    )


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def start_ros(domain_id: int) -> None:
    """rclpy on ``domain_id`` with the rig's discovery defaults; Ctrl-C stays a KeyboardInterrupt."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rig_runtime.ros_environment import default_rig_dds

    default_rig_dds()
    rclpy.init(args=["rig-check-controller"], domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)


def stop_ros() -> None:
    import rclpy

    if rclpy.ok():
        rclpy.shutdown()


def controller_identity(timeout: float = 10.0) -> list[tuple[str, str]]:
    """(node, declared contract version or "") of every node publishing /controller/command; waits up to
    ``timeout`` for a new participant to learn their names (seconds on a loaded machine)."""
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from rig_runtime.controller_contract import CONTRACT_VERSION_PARAMETER
    from rig_runtime.peer_parameters import PeerNotFound, fetch_parameters

    node = Node("rig_check_identity")
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        found: list[tuple[str, str]] = []
        give_up = time.monotonic() + timeout
        infos: list[Any] = []

        def named() -> bool:  # a new participant learns the other nodes' names a moment later
            return bool(infos) and not any(i.node_name.startswith("_NODE_NAME_UNKNOWN") for i in infos)

        while not named() and time.monotonic() < give_up:
            executor.spin_once(timeout_sec=0.05)
            infos = list(node.get_publishers_info_by_topic(CONTROLLER_COMMAND))
        for info in infos:
            name = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            try:
                values = fetch_parameters(node, executor, name, [CONTRACT_VERSION_PARAMETER], timeout)
            except PeerNotFound:
                values = {}
            found.append((name, str(values.get(CONTRACT_VERSION_PARAMETER, ""))))
        return found
    finally:
        executor.remove_node(node)
        node.destroy_node()


def run_lockstep(duration: float, startup_timeout: float, say: Progress) -> PhaseRecord:
    """Phase 1: the check's own lockstep plant on the paper bump (see the module's docstring)."""
    import numpy as np
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from quarter_car_plant.errors import PlantDivergedError
    from quarter_car_plant.model import outputs
    from quarter_car_plant.parameters import PlantParameters
    from quarter_car_plant.plant import QuarterCarPlant
    from quarter_car_plant.sampled_plant import SampledPlant
    from quarter_car_plant.servovalve import COMMAND_LIMIT
    from rig_runtime.ros_runtime import rig_qos, stamp_for_step
    from rig_runtime.run_identity import new_run_id
    from road_profile.registry import make_profile
    from suspension_interfaces.msg import PlantState, ValveCommand

    rate, substeps = LOCKSTEP_RATE_HZ, 10
    n = round(duration * rate)
    params = PlantParameters()
    plant = QuarterCarPlant(params, None, substeps, kernel="python")
    sampled = SampledPlant(plant, rate)
    heights, rates = make_profile("bump").sample(np.arange(n + 1) / rate)
    run_id = new_run_id()
    commands: list[CommandSeen] = []
    states: list[StateSeen] = []
    accel: list[float] = []
    node = Node("rig_check_lockstep")
    executor = EventsExecutor()
    executor.add_node(node)

    def on_command(msg: Any) -> None:
        commands.append(_command_seen(msg, time.perf_counter()))

    publisher = node.create_publisher(PlantState, PLANT_STATE, rig_qos())
    subscription = node.create_subscription(ValveCommand, CONTROLLER_COMMAND, on_command, rig_qos())
    note = ""
    try:
        say(f"lockstep: waiting up to {startup_timeout:g} s for a controller (a {PLANT_STATE} reader and a "
            f"{CONTROLLER_COMMAND} writer)")
        give_up = time.monotonic() + startup_timeout
        while publisher.get_subscription_count() < 1 or subscription.get_publisher_count() < 1:
            if time.monotonic() > give_up:
                raise CheckError(f"no controller on this domain after {startup_timeout:g} s: "
                                 f"{PLANT_STATE} has "
                                 f"{publisher.get_subscription_count()} readers, {CONTROLLER_COMMAND} "
                                 f"{subscription.get_publisher_count()} writers")
            executor.spin_once(timeout_sec=0.05)
        say(f"lockstep: run {run_id}, paper bump at {rate:g} Hz for {duration:g} s, state {SKIPPED_STEP} "
            "never sent")
        msg = PlantState()
        msg.header.frame_id = "quarter_car"
        msg.run_id = run_id
        u: Any = 0.0
        silent = False  # a state went unanswered
        for k in range(n + 1):
            x = plant.state_tuple()
            out = outputs(x, params)
            accel.append(float(out.body_acceleration))
            if k != SKIPPED_STEP:
                msg.header.stamp = stamp_for_step(k, rate)
                msg.step = k
                (msg.body_position, msg.body_velocity, msg.wheel_position, msg.wheel_velocity,
                 msg.load_pressure, msg.spool_position) = (float(v) for v in x)
                msg.body_acceleration = float(out.body_acceleration)
                msg.suspension_travel = float(out.suspension_travel)
                msg.road_height = float(heights[k])
                msg.applied_command = float(sampled.applied_command)
                before = len(commands)
                states.append(StateSeen(k, _stamp_ns(msg.header.stamp), time.perf_counter()))
                publisher.publish(msg)
                wait = ANSWER_TIMEOUT_AFTER_SILENCE if silent else ANSWER_TIMEOUT
                wait_until = time.perf_counter() + wait
                while len(commands) == before and time.perf_counter() < wait_until:
                    executor.spin_once(timeout_sec=wait_until - time.perf_counter())
                answer = commands[-1] if len(commands) > before else None
                silent = silent or answer is None
                u = _usable(answer, k, substeps, run_id)
            if k == n:
                break
            try:
                sampled.advance(u, float(heights[k]), float(rates[k]))
            except PlantDivergedError as exc:
                note = f"the plant diverged at step {k}: {exc}"
                break
        executor.spin_once(timeout_sec=0.05)  # the last answer
    finally:
        executor.remove_node(node)
        node.destroy_node()
    phase = Phase("lockstep", run_id, rate, 0, substeps, COMMAND_LIMIT, tuple(states), tuple(commands),
                  one_in_flight=True, skipped_step=SKIPPED_STEP)
    return PhaseRecord(phase, accel, note=note)


def _usable(answer: CommandSeen | None, k: int, substeps: int, run_id: str) -> Any:
    """What the lockstep phase integrates: the answer to state k if it is one, else 0 V (the
    rig's fallback); a held voltage for a previous state would drift from plant_node's rules."""
    if answer is None or answer.state_step != k or answer.run_id != run_id:
        return 0.0
    values = (answer.voltage, *answer.profile)
    if not all(math.isfinite(v) for v in values):
        return 0.0
    if answer.profile:
        return answer.profile if len(answer.profile) == substeps else 0.0
    return answer.voltage


class Observer:
    """Every /plant/state and /controller/command on the domain, with its arrival time, from a
    thread of its own while the rig runs."""

    def __init__(self) -> None:
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node

        from rig_runtime.ros_runtime import rig_qos
        from suspension_interfaces.msg import PlantState, ValveCommand

        self.states: list[StateSeen] = []
        self.run_ids: list[str] = []
        self.accel: list[float] = []
        self.commands: list[CommandSeen] = []
        self.node = Node("rig_check_observer")
        self.node.create_subscription(PlantState, PLANT_STATE, self._on_state, rig_qos())
        self.node.create_subscription(ValveCommand, CONTROLLER_COMMAND, self._on_command, rig_qos())
        self._executor = EventsExecutor()
        self._executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="rig-check-observer", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=0.05)

    def _on_state(self, msg: Any) -> None:
        if self.states and int(msg.step) <= self.states[-1].step:
            return  # a re-sent state: the first one starts its window
        self.states.append(StateSeen(int(msg.step), _stamp_ns(msg.header.stamp), time.perf_counter()))
        self.run_ids.append(str(msg.run_id))
        self.accel.append(float(msg.body_acceleration))

    def _on_command(self, msg: Any) -> None:
        self.commands.append(_command_seen(msg, time.perf_counter()))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._executor.remove_node(self.node)
        self.node.destroy_node()


def realtime_scenario(duration: float, controller: str | None = None) -> Any:
    """The realtime phase's scenario: 1 kHz, pipelined d = 1, the paper bump; ``controller`` for
    the baseline run (the rig's own law, without delay compensation, in Python)."""
    from suspension_rig.scenario import resolve

    overrides: dict[str, Any] = {"duration": float(duration), "plant_node.startup_subscribers": 3}
    if controller is not None:
        overrides.update({"controller_node.controller": controller, "controller_node.compensation": "none",
                          "controller_node.law_kernel": "python", "controller_node.gain_set": "rig_1khz",
                          "plant_node.startup_subscribers": 2})
    return resolve(REALTIME_SCENARIO).with_overrides(overrides)


def _first_line(exc: Exception) -> str:
    """A failed run's reason without the launcher's pointer to its logs (the check's own)."""
    return str(exc).splitlines()[0].split(" (logs kept in ")[0]


def run_realtime(domain_id: int, duration: float, startup_timeout: float, say: Progress,
                 log_dir: Path) -> PhaseRecord:
    """Phase 2: the rig's road and plant in realtime at 1 kHz against the external controller."""
    from suspension_rig.launcher import GraphRunError, run_scenario
    from suspension_rig.run_plan import plant_pipeline_steps

    sc = realtime_scenario(duration).with_overrides({"plant_node.startup_timeout": float(startup_timeout)})
    time.sleep(OBSERVER_SETTLE)
    observer = Observer()
    note = ""
    try:
        try:
            result = run_scenario(sc, domain_id=domain_id, progress=lambda m: say(f"realtime: {m}"),
                                  external_controller=True, log_dir=log_dir / "realtime")
        except GraphRunError as exc:
            result = exc.result
            note = _first_line(exc)
        time.sleep(0.2)  # the last answers
    finally:
        observer.close()
    plant = sc.effective("plant_node")
    run_id = result.run_id
    states = tuple(s for s, r in zip(observer.states, observer.run_ids) if r == run_id)
    phase = Phase("realtime", run_id, sc.rate_hz, plant_pipeline_steps(sc), int(plant["substeps"]),
                  float(plant["command_limit"]), states, tuple(observer.commands),
                  deadline=plant_pipeline_steps(sc) / sc.rate_hz if plant_pipeline_steps(sc)
                  else float(plant["deadline_fraction"]) / sc.rate_hz)
    accel = [a for a, r in zip(observer.accel, observer.run_ids) if r == run_id]
    return PhaseRecord(phase, accel, summary=dict(result.summary), note=note)


def run_baseline(duration: float, law: str, say: Progress, log_dir: Path) -> dict[str, Any]:
    """Phase 3: the same realtime run with the rig's own controller_node, on a free domain."""
    from suspension_rig.launcher import GraphRunError, run_scenario

    try:
        result = run_scenario(realtime_scenario(duration, law), domain_id="auto",
                              progress=lambda m: say(f"baseline: {m}"), log_dir=log_dir / "baseline")
    except GraphRunError as exc:
        result = exc.result
    return dict(result.summary)


def reference_acceleration(law: str, phase: Phase, duration: float) -> list[float]:
    """The body acceleration of ``law``'s offline run in the phase's timing (rate, delay)."""
    from suspension_controllers.registry import make_controller
    from suspension_sim.simulator import simulate

    gain_set = "rig_1khz" if phase.rate_hz <= 1000.0 else "paper"
    result = simulate(make_controller(law, None, gain_set), duration=duration, rate_hz=phase.rate_hz,
                      substeps=phase.substeps, delay_steps=phase.pipeline_steps, on_divergence="stop")
    return [float(v) for v in result.body_acceleration]
