"""plant_node: the quarter-car integrated at rate_hz, in lockstep or paced by the wall clock.

Per step k (docs/architecture.md, rig timeline): publish /clock = t_k and /plant/state x_k; wait
for the road sample and the valve command answering step k (matched by step index); integrate
to x_{k+1} with ``SampledPlant.advance`` (the offline simulator's step, so lockstep equals the
offline simulator bit for bit). /plant/timing for step k goes out right after state k+1, off the
critical path of the handshake. After ``duration`` the node publishes the last state, prints a
summary line and exits 0. Modes, fallback and timeouts: docs/nodes.md.

stdout carries JSON lines for the launcher: ``RIG started {...}``, ``RIG progress {...}`` and,
last, ``RIG summary {...}``. Exit codes: 0 done, 2 invalid parameters, 3 peers not found at
startup, 4 the plant diverged.
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any, Sequence

import numpy as np
from rosgraph_msgs.msg import Clock

from quarter_car_plant import ros_runtime
from quarter_car_plant.command_gate import CommandGate, RoadInput
from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.model import outputs
from quarter_car_plant.node_parameters import NodeConfigError, model_values, spec_table
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from quarter_car_plant.plant_node_parameters import PLANT_NODE_PARAMETERS
from quarter_car_plant.ros_runtime import (
    RigNode,
    declare_from_specs,
    main_for,
    rig_qos,
    stamp_for_step,
    table_validator,
)
from quarter_car_plant.sampled_plant import SampledPlant
from suspension_interfaces.msg import PlantState, RigTiming, RoadSample, ValveCommand

LOG_FIRST = 10  # log this many of each kind of incident, then every LOG_EVERY-th
LOG_EVERY = 1000
REANCHOR_PERIODS = 3  # realtime: a loop this many periods behind restarts its schedule


def timing_statistics(periods: list[float], latencies: list[float]) -> dict[str, float]:
    """p50 / p99 / max of the loop period and the command latency [s] (NaN entries left out)."""
    out: dict[str, float] = {}
    for name, values in (("period", periods), ("command_latency", latencies)):
        finite = np.asarray(values, dtype=float)
        finite = finite[np.isfinite(finite)]
        for label, q in (("p50", 50.0), ("p99", 99.0), ("max", 100.0)):
            out[f"{name}_{label}"] = float(np.percentile(finite, q)) if finite.size else math.nan
    return out


class IncidentLog:
    """Counts one kind of incident and logs the first few and then every LOG_EVERY-th."""

    def __init__(self, logger: Any, what: str) -> None:
        self.logger = logger
        self.what = what
        self.count = 0

    def __call__(self, message: str) -> None:
        self.count += 1
        if self.count <= LOG_FIRST or self.count % LOG_EVERY == 0:
            self.logger.warning(f"{self.what} #{self.count}: {message}")


class PlantNode(RigNode):
    def __init__(self) -> None:
        super().__init__("plant_node")
        self._specs = spec_table(PLANT_NODE_PARAMETERS)
        values = declare_from_specs(self, PLANT_NODE_PARAMETERS)
        self.add_on_set_parameters_callback(table_validator(self._specs))
        self.add_post_set_parameters_callback(self._apply_change)

        self.mode: str = values["mode"]
        self.rate_hz: float = values["rate_hz"]
        self.dt = 1.0 / self.rate_hz
        self.n_steps = round(values["duration"] * self.rate_hz)
        if self.n_steps < 1 or abs(values["duration"] * self.rate_hz - self.n_steps) > 1e-6 * self.n_steps:
            raise NodeConfigError(
                f"plant_node: duration {values['duration']} s is not a whole number (>= 1) of samples "
                f"at {self.rate_hz} Hz"
            )
        try:
            params = PlantParameters().replace(**model_values(values, "model"))
            self.params = params.with_alpha_scale(values["alpha_scale"])
            self.plant = QuarterCarPlant(self.params, values["initial_state"], values["substeps"])
            self.sampled = SampledPlant(self.plant, self.rate_hz, values["command_delay_steps"])
            self.gate = CommandGate(values["fallback_command"])
        except ValueError as exc:
            raise NodeConfigError(f"plant_node: {exc}") from None
        self.command_timeout: float = values["command_timeout"]
        self.deadline_fraction: float = values["deadline_fraction"]
        self.resend_interval: float = values["resend_interval"]
        self.progress_interval: float = values["progress_interval"]
        self.startup_subscribers: int = values["startup_subscribers"]
        self.startup_observers: int = values["startup_observers"]
        self.startup_timeout: float = values["startup_timeout"]
        self.startup_settle: float = values["startup_settle"]
        self.road = RoadInput()

        qos = rig_qos()
        self.state_pub = self.create_publisher(PlantState, "/plant/state", qos)
        self.timing_pub = self.create_publisher(RigTiming, "/plant/timing", qos)
        self.clock_pub = self.create_publisher(Clock, "/clock", qos)
        self.road_sub = self.create_subscription(RoadSample, "/road", self._on_road, qos)
        self.command_sub = self.create_subscription(
            ValveCommand, "/controller/command", self._on_command, qos
        )

        self.k = 0  # the step whose answers are awaited
        self._command_received_at: float | None = None  # perf_counter time of step k's command
        self._state_sent_at = 0.0
        self._state_msg = PlantState()
        self._state_msg.header.frame_id = "quarter_car"
        self._clock_msg = Clock()
        self._timing_msg = RigTiming(mode=self.mode, nominal_period=self.dt)
        self._periods: list[float] = []  # [s] per step, for the summary's statistics
        self._latencies: list[float] = []
        self._last_valid_command_at = time.perf_counter()
        self.controller_lost = False
        self.road_lost = False
        self.late_commands = 0
        self.fallback_steps = 0
        self.road_missing_steps = 0
        self.overruns = 0
        self._last_applied = 0.0
        self._last_fallback = False
        self._held_road = 0.0  # r(t_k) as the plant holds it: end of the last road segment
        self._rejected_command_log = IncidentLog(self.get_logger(), "rejected command")
        self._rejected_road_log = IncidentLog(self.get_logger(), "rejected road sample")
        self._fallback_log = IncidentLog(self.get_logger(), "command fallback")
        self.get_logger().info(
            f"{self.mode} at {self.rate_hz:g} Hz, {self.n_steps} steps ({values['duration']:g} s), "
            f"substeps {values['substeps']}, alpha_scale {values['alpha_scale']:g}, "
            f"fallback {self.gate.fallback}, delay {self.sampled.delay_steps} samples"
        )

    # --- parameters changed at run time: the table validates (rclpy refuses read-only ones),
    # this applies after the change was accepted ---
    def _apply_change(self, params: Sequence[Any]) -> None:
        for p in params:
            if p.name == "fallback_command":
                self.gate.fallback = p.value
            elif p.name in ("command_timeout", "deadline_fraction", "resend_interval", "progress_interval"):
                setattr(self, p.name, float(p.value))

    # --- inputs ---
    def _on_command(self, msg: ValveCommand) -> None:
        reason = self.gate.offer(int(msg.state_step), msg.voltage, self.k)
        if reason:
            self._rejected_command_log(f"{reason} (from {msg.controller or 'unknown'})")
        elif msg.state_step == self.k and self._command_received_at is None:
            self._command_received_at = time.perf_counter()

    def _on_road(self, msg: RoadSample) -> None:
        reason = self.road.offer(int(msg.step), msg.height, msg.height_rate, self.k)
        if reason:
            self._rejected_road_log(reason)

    # --- outputs (message objects are reused: building them costs more than filling them) ---
    def _publish_state(self, k: int, resend: bool = False) -> None:
        msg = self._state_msg
        if not resend:
            x = self.plant.state_tuple()
            out = outputs(x, self.params)
            stamp = stamp_for_step(k, self.rate_hz)
            msg.header.stamp = stamp
            msg.step = k
            (msg.body_position, msg.body_velocity, msg.wheel_position, msg.wheel_velocity,
             msg.load_pressure, msg.spool_position) = (float(v) for v in x)
            msg.body_acceleration = float(out.body_acceleration)
            msg.suspension_travel = float(out.suspension_travel)
            msg.road_height = self._held_road
            msg.applied_command = self._last_applied
            msg.spool_on_stop = bool(out.spool_on_stop)
            msg.travel_limit_exceeded = bool(out.travel_exceeded)
            msg.command_fallback = self._last_fallback
        self.state_pub.publish(msg)  # first: the other nodes start on it at once
        # /clock and /plant/timing cost a publish each step even with no reader: skip them then
        # (observers that must see every message subscribe before step 0, see startup_subscribers)
        if not resend and self.clock_pub.get_subscription_count():
            self._clock_msg.clock = msg.header.stamp
            self.clock_pub.publish(self._clock_msg)

    def _publish_timing(self, k: int, period: float, latency: float) -> None:
        if not self.timing_pub.get_subscription_count():
            return
        msg = self._timing_msg
        msg.header.stamp = stamp_for_step(k, self.rate_hz)
        msg.step = k
        msg.period = period
        msg.jitter = period - self.dt if math.isfinite(period) else math.nan
        msg.command_latency = latency
        msg.late_commands = self.late_commands
        msg.rejected_commands = self.gate.rejected
        self.timing_pub.publish(msg)

    def _progress(self, kind: str, **extra: Any) -> None:
        record = {
            "step": self.k,
            "t": self.k * self.dt,
            "duration": self.n_steps * self.dt,
            "late_commands": self.late_commands,
            "rejected_commands": self.gate.rejected,
            "rejected_road": self.road.rejected,
            "fallback_steps": self.fallback_steps,
            "road_missing_steps": self.road_missing_steps,
            "overruns": self.overruns,
            **extra,
        }
        if kind != "progress":  # what RIG_PROCESS_TUNING achieved (refusals are in the log)
            record["process_tuning"] = ros_runtime.PROCESS_TUNING_IN_EFFECT
        print(f"RIG {kind} {json.dumps(record)}", flush=True)

    # --- the loop ---
    def run(self, executor: Any) -> int:
        if not self._wait_for_peers(executor):
            return 3
        self.get_logger().info("peers matched; starting")
        self._progress("started", steps=self.n_steps, mode=self.mode, rate_hz=self.rate_hz)
        realtime = self.mode == "realtime"
        progress_every = max(1, round(self.progress_interval * self.rate_hz))
        wall_start = time.perf_counter()
        schedule_start = wall_start
        schedule_index = 0
        pending_timing: tuple[int, float, float] | None = None  # published after the next state
        previous_sent: float | None = None
        while self.running():
            k = self.k
            if realtime and k > 0:
                self._sleep_until(executor, schedule_start + (k - schedule_index) * self.dt)
            self._command_received_at = None
            self._state_sent_at = sent = time.perf_counter()
            self._publish_state(k)
            if pending_timing is not None:
                self._publish_timing(*pending_timing)
            period = math.nan if previous_sent is None else sent - previous_sent
            previous_sent = sent
            if k >= self.n_steps:
                self._publish_timing(k, period, math.nan)
                break
            if realtime and k == 0:
                # step 0 is a handshake, as in lockstep: the clock starts once the controller has
                # answered (and is warm), not while it is still importing its law
                self._await_lockstep(executor, 0)
                late = False
                schedule_start = previous_sent = time.perf_counter()  # step k is due at + k dt
                schedule_index = 0
            elif realtime:
                scheduled = schedule_start + (k - schedule_index) * self.dt
                if sent - scheduled > REANCHOR_PERIODS * self.dt:
                    self.overruns += 1
                    schedule_start, schedule_index = sent, k
                    scheduled = sent
                late = self._await_realtime(executor, k, scheduled + self.deadline_fraction * self.dt)
            else:
                late = False
                self._await_lockstep(executor, k)
            if not self.running():
                break
            received = self._command_received_at
            latency = math.nan if received is None else received - sent
            pending_timing = (k, period, latency)
            self._periods.append(period)
            self._latencies.append(latency)
            try:
                self._step(k, late)
            except PlantDivergedError as exc:
                self.get_logger().error(f"plant diverged: {exc}")
                wall = time.perf_counter() - wall_start
                self._progress("summary", status="diverged", error=str(exc), wall_time=wall,
                               steps_per_second=k / wall if wall else 0.0,
                               **timing_statistics(self._periods, self._latencies))
                return 4
            self.k = k + 1
            if self.k % progress_every == 0:
                self._progress("progress", wall_time=time.perf_counter() - wall_start)
        wall = time.perf_counter() - wall_start
        status = "done" if self.k >= self.n_steps else "interrupted"
        rate = self.k / wall if wall else 0.0
        self._progress("summary", status=status, wall_time=wall, steps_per_second=rate,
                       **timing_statistics(self._periods, self._latencies))
        self.get_logger().info(
            f"{status}: {self.k} steps in {wall:.2f} s wall ({rate:.0f} steps/s), "
            f"late {self.late_commands}, rejected {self.gate.rejected}, fallback steps {self.fallback_steps}"
        )
        return 0

    def _wait_for_peers(self, executor: Any) -> bool:
        if self.startup_subscribers == 0:
            return True
        observers = self.startup_observers
        give_up = time.monotonic() + self.startup_timeout

        def ready() -> bool:
            return (
                self.state_pub.get_subscription_count() >= self.startup_subscribers
                and self.road_sub.get_publisher_count() >= 1
                and self.command_sub.get_publisher_count() >= 1
                and self.timing_pub.get_subscription_count() >= observers
                and self.clock_pub.get_subscription_count() >= observers
            )

        while self.running() and not ready():
            if time.monotonic() > give_up:
                self.get_logger().error(
                    f"after {self.startup_timeout:g} s: /plant/state has "
                    f"{self.state_pub.get_subscription_count()} of {self.startup_subscribers} subscribers, "
                    f"/road {self.road_sub.get_publisher_count()} publishers, /controller/command "
                    f"{self.command_sub.get_publisher_count()} publishers, /plant/timing "
                    f"{self.timing_pub.get_subscription_count()} of {observers} observers; are road_node and "
                    f"controller_node running on ROS_DOMAIN_ID the same as this node?"
                )
                self._progress("summary", status="no_peers")
                return False
            executor.spin_once(timeout_sec=0.02)
        if observers > 0:
            # observers (recorders) also subscribe to the other nodes' topics; let those match
            settle = time.monotonic() + self.startup_settle
            while self.running() and time.monotonic() < settle:
                executor.spin_once(timeout_sec=0.05)
        return self.running()

    def _await_lockstep(self, executor: Any, k: int) -> None:
        """Spin until step k's command and road sample are in, or the timeout passes."""
        started = time.perf_counter()
        give_up = started + self.command_timeout
        resend_at = started + self.resend_interval
        while self.running():
            need_command = not self.gate.answered(k)
            need_road = not self.road.has(k)
            if self.controller_lost and not need_command:
                self.controller_lost = False
                self.get_logger().info(f"controller answers again at step {k}")
            if self.road_lost and not need_road:
                self.road_lost = False
                self.get_logger().info(f"road answers again at step {k}")
            waiting = (need_command and not self.controller_lost) or (need_road and not self.road_lost)
            if not waiting:
                if need_command or need_road:
                    executor.spin_once(timeout_sec=0.0)  # a lost node may still have answered
                return
            now = time.perf_counter()
            if now >= give_up:
                if need_command and not self.controller_lost:
                    self.controller_lost = True
                    self.get_logger().error(
                        f"no command for step {k} within {self.command_timeout:g} s: controller lost, "
                        f"stepping with the {self.gate.fallback} fallback until it answers again"
                    )
                if need_road and not self.road_lost:
                    self.road_lost = True
                    self.get_logger().error(
                        f"no road sample for step {k} within {self.command_timeout:g} s: road lost, "
                        "extrapolating the last sample until it answers again"
                    )
                return
            if now >= resend_at:
                self._publish_state(k, resend=True)
                resend_at = now + self.resend_interval
            executor.spin_once(timeout_sec=min(give_up, resend_at) - now)

    def _await_realtime(self, executor: Any, k: int, deadline: float) -> bool:
        """Spin until step k's answers are in or the deadline passes; True if the command is late."""
        while self.running():
            if self.gate.answered(k) and self.road.has(k):
                return False
            now = time.perf_counter()
            if now >= deadline:
                return not self.gate.answered(k)
            executor.spin_once(timeout_sec=deadline - now)
        return False

    def _sleep_until(self, executor: Any, wake: float) -> None:
        # spin while waiting so late answers are drained (and counted) before the next state
        while self.running():
            now = time.perf_counter()
            if now >= wake:
                return
            executor.spin_once(timeout_sec=wake - now)

    def _step(self, k: int, late: bool) -> None:
        if late:
            self.late_commands += 1
            if time.perf_counter() - self._last_valid_command_at > self.command_timeout:
                late = False  # silent for too long: the fallback policy, not a hold
        decision = self.gate.take(k, late=late)
        if decision.fallback:
            self.fallback_steps += 1
            self._fallback_log(f"step {k}: {decision.reason}")
        else:
            self._last_valid_command_at = time.perf_counter()
        r0, r_rate, fresh = self.road.take(k, self.dt)
        if not fresh:
            self.road_missing_steps += 1
        self.sampled.advance(decision.voltage, r0, r_rate)
        self._last_applied = float(self.sampled.applied_command)
        self._last_fallback = decision.fallback
        self._held_road = r0 + r_rate * self.dt


def main(args: Sequence[str] | None = None) -> int:
    return main_for(PlantNode, args, __doc__ or "", lambda: PLANT_NODE_PARAMETERS)


if __name__ == "__main__":
    sys.exit(main())
