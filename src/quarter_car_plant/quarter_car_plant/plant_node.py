"""plant_node: the quarter-car integrated at rate_hz, in lockstep or paced by the wall clock.

Longer than 600 lines on purpose: it is the one place the loop's timing lives (start-up, the
lockstep and realtime waits, the step, the acknowledgements before the verdict), and every piece of
it reads and writes the same per-step state; the pure parts are modules of their own (command_gate,
deadline_trip, sampled_plant, verdict, single_publisher).

Per step k (docs/architecture.md, rig timeline): publish /clock = t_k and /plant/state x_k; wait
for the road sample and the valve command answering step k (matched by step index); integrate
to x_{k+1} with ``SampledPlant.advance`` (the offline simulator's step, so lockstep equals the
offline simulator bit for bit). /plant/timing for step k goes out right after state k+1, off the
critical path of the handshake; /plant/state/sampled carries the first state of each 10 ms of
sim time while a live view reads it (``reader_sampling.SampledCopy``). After ``duration`` the node
publishes the last state, judges the run (``verdict.judge``: late share, fallback steps, road
lost, travel limit, divergence), publishes the verdict once on /rig/verdict (transient local),
prints a summary line and exits.

Safety (docs/reliability.md): commands are clipped to +-command_limit, an earlier command is held
for at most hold_timeout, a missing road sample holds the last height with zero rate, and a state
that is non-finite or non-physical (``validity.ValidityMonitor``) stops the run. Messages of
another run (``run_id``) are foreign traffic: the run stops and is invalid. One commander per run
(``single_publisher.SinglePublisher``): /controller/command and /road each have the one publisher
they started with; a second one appearing mid-run (the ROS graph's count, read before each
message is used and every 10 ms of sim time) cuts that input off: the safe 0 V latched (or the
road held) to the end, its messages counted and never integrated, the run invalid (foreign
traffic). States then carry ``controller_cut_off``, as after the deadline trip, so the controller
stops sending.

stdout carries JSON lines for the launcher: ``RIG started {...}``, ``RIG progress {...}`` and,
last, ``RIG summary {...}`` (with ``verdict``, and who commanded the valve: ``command_publishers``,
the nodes publishing /controller/command, and ``controllers``, the ValveCommand.controller values
received; docs/controller_contract.md). Exit codes: 0 a valid run, 2 invalid parameters,
3 peers not found at startup, 4 the plant diverged, 5 foreign traffic, 6 the run is invalid
(interrupted, or a criterion of the verdict failed).
"""

from __future__ import annotations

import json
import math
import sys
import time
from typing import Any, Sequence

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from quarter_car_plant.command_gate import CommandDecision, CommandGate, RoadInput
from quarter_car_plant.deadline_trip import DeadlineTrip
from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.incident_log import IncidentLog
from quarter_car_plant.model import outputs
from quarter_car_plant.model_parameter_specs import model_values
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from quarter_car_plant.plant_node_parameters import PLANT_NODE_PARAMETERS
from quarter_car_plant.sampled_plant import SampledPlant
from quarter_car_plant.single_publisher import SinglePublisher
from quarter_car_plant.validity import ValidityMonitor
from quarter_car_plant.verdict import RunCounters, Verdict, VerdictCriteria, judge
from rig_runtime import ros_runtime
from rig_runtime.hop_trace import HopTrace, records_to_json
from rig_runtime.node_parameters import RECORDER_FLUSH_LIMIT, NodeConfigError, spec_table
from rig_runtime.reader_sampling import ReaderSampling, SampledCopy
from rig_runtime.rig_topics import (
    CLOCK,
    CONTROLLER_COMMAND,
    PLANT_STATE,
    PLANT_STATE_SAMPLED,
    PLANT_TIMING,
    ROAD,
    RUN_VERDICT,
)
from rig_runtime.ros_runtime import (
    LoopLogger,
    RigNode,
    declare_from_specs,
    main_for,
    rig_qos,
    stamp_for_step,
    table_validator,
)
from rig_runtime.run_identity import FOREIGN_TRAFFIC_EXIT, RunIdentity, new_run_id
from suspension_interfaces.msg import PlantState, RigTiming, RoadSample, RunVerdict, ValveCommand

REANCHOR_PERIODS = 3  # realtime: a loop this many periods behind restarts its schedule
VERDICT_MATCH_TIMEOUT = 2.0  # [s] for the observers to match the verdict topic at the end of a run
RECORDER_FLUSH_SLICE = 0.5  # [s] between looks at a lagging recorder (RECORDER_FLUSH_LIMIT in all)
EXIT_DIVERGED = 4
EXIT_INVALID = 6
MAX_NAMED_CONTROLLERS = 8  # the summary names at most this many commanders (a busy domain: many)
GRAPH_CHECK_PERIOD = 0.01  # [s] of sim time between counts of the inputs' publishers (the ROS graph)


def timing_statistics(periods: list[float], latencies: list[float]) -> dict[str, float]:
    """p50 / p99 / max of the loop period and the command latency [s] (NaN entries left out)."""
    out: dict[str, float] = {}
    for name, values in (("period", periods), ("command_latency", latencies)):
        finite = np.asarray(values, dtype=float)
        finite = finite[np.isfinite(finite)]
        for label, q in (("p50", 50.0), ("p99", 99.0), ("max", 100.0)):
            out[f"{name}_{label}"] = float(np.percentile(finite, q)) if finite.size else math.nan
    return out


def verdict_qos() -> QoSProfile:
    """One message per run that a reader joining late still gets (as long as the plant lives)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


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
            self.substeps: int = values["substeps"]
            self.plant = QuarterCarPlant(self.params, values["initial_state"], values["substeps"],
                                         kernel=values["plant_kernel"])  # compiles/loads it before step 0
            self.sampled = SampledPlant(self.plant, self.rate_hz, values["command_delay_steps"],
                                        command_limit=values["command_limit"])
            self.gate = CommandGate(values["fallback_command"], self._whole_steps(values["hold_timeout"]))
            self.road = RoadInput(self._whole_steps(values["road_timeout"]))
            self.trip = DeadlineTrip(max(1, self._whole_steps(values["trip.window"])),
                                     values["trip.late_share"])
            self.criteria = VerdictCriteria(
                max_late_share=values["verdict.max_late_share"],
                max_fallback_steps=values["verdict.max_fallback_steps"],
                allow_limit_exceeded=values["verdict.allow_limit_exceeded"],
            )
        except ValueError as exc:
            raise NodeConfigError(f"plant_node: {exc}") from None
        self.identity = RunIdentity(values["run_id"] or new_run_id())
        self.monitor = ValidityMonitor(self.params)
        self.monitor.check(0, self.plant.state_tuple())
        if self.monitor.diverged:
            raise NodeConfigError(
                f"plant_node: initial_state is not physical: {self.monitor.divergence_reason}"
            )
        self.command_timeout: float = values["command_timeout"]
        self.deadline_fraction: float = values["deadline_fraction"]
        self.resend_interval: float = values["resend_interval"]
        self.progress_interval: float = values["progress_interval"]
        self.startup_subscribers: int = values["startup_subscribers"]
        self.startup_observers: int = values["startup_observers"]
        self.startup_sample_readers: int = values["startup_sample_readers"]
        self.startup_timeout: float = values["startup_timeout"]
        self.startup_settle: float = values["startup_settle"]
        self.clock_lead_in: int = values["clock_lead_in"]
        self.hop_trace_file: str = values["hop_trace_file"]
        # the critical path's stamps, every late step and a sample of the others (a few dict
        # operations a step): the summary's breakdown says which hop made the late commands
        self.hops = HopTrace()

        qos = rig_qos()
        self.state_pub = self.create_publisher(PlantState, PLANT_STATE, qos)
        # its 100 Hz sample for a live view (rig_topics.SAMPLED_COPIES): nothing goes out unread
        self.state_sample = SampledCopy(self.create_publisher(PlantState, PLANT_STATE_SAMPLED, qos))
        self.timing_pub = self.create_publisher(RigTiming, PLANT_TIMING, qos)
        self.clock_pub = self.create_publisher(Clock, CLOCK, qos)
        self.verdict_pub = self.create_publisher(RunVerdict, RUN_VERDICT, verdict_qos())
        self.road_sub = self.create_subscription(RoadSample, ROAD, self._on_road, qos)
        self.command_sub = self.create_subscription(ValveCommand, CONTROLLER_COMMAND, self._on_command, qos)
        # what a complete bag must hold of the commands when their publisher says nothing at its
        # exit (an external controller): every command taken from step 0 on (HEARD_MARK)
        self.commands_heard = ros_runtime.HeardCount()
        self.commander = SinglePublisher(CONTROLLER_COMMAND)
        self.road_source = SinglePublisher(ROAD)
        self._commanding_law = ""  # the controller field of the commander's last command

        self.k = 0  # the step whose answers are awaited
        # timing: same_period (integrate step k with the answer to state k) or pipelined (with the
        # answer to state k - d, sent d periods ago: the controller gets d whole periods)
        self.timing: str = values["timing"]
        if self.timing == "auto":
            self.timing = "pipelined" if self.mode == "realtime" else "same_period"
        self.pipeline_steps: int = values["pipeline_steps"] if self.timing == "pipelined" else 0
        self._sent_at: dict[int, float] = {}  # perf_counter time each recent state went out
        self._received_at: dict[int, float] = {}  # ... and its command arrived
        self._state_msg = PlantState()
        self._state_msg.header.frame_id = "quarter_car"
        self._state_msg.run_id = self.identity.run_id
        self._clock_msg = Clock()
        # /plant/timing every step, or on a sim-time grid while only a live view samples it
        self._timing_sampling = ReaderSampling(self, self.timing_pub)
        self._timing_msg = RigTiming(mode=self.mode, nominal_period=self.dt, run_id=self.identity.run_id,
                                     timing=self.timing, pipeline_steps=self.pipeline_steps)
        self._controllers: set[str] = set()  # ValveCommand.controller values seen
        self._command_publishers: set[str] = set()  # nodes publishing /controller/command
        self._periods: list[float] = []  # [s] per step, for the summary's statistics
        self._latencies: list[float] = []
        self.controller_lost = False
        self.road_lost = False
        self.late_commands = 0
        self.tripped_steps = 0  # steps on the safe command after the deadline trip
        self.overruns = 0
        self._unacknowledged: tuple[str, ...] = ()  # topics a reader had not acknowledged at the end
        self._last_applied = 0.0
        self._last_fallback = False
        self._last_clipped = False
        self._held_road = 0.0  # r(t_k) as the plant holds it: end of the last road segment
        # on the loop's path: rclpy's logger costs 0.6-5 ms a line, LoopLogger 10 us
        loop_logger = LoopLogger(self.get_logger(), "plant_node loop")
        self._rejected_command_log = IncidentLog(loop_logger, "rejected command")
        self._rejected_road_log = IncidentLog(loop_logger, "rejected road sample")
        self._fallback_log = IncidentLog(loop_logger, "command fallback")
        self._clipped_log = IncidentLog(loop_logger, "command clipped")
        self.get_logger().info(
            f"run {self.identity.run_id}: {self.mode} at {self.rate_hz:g} Hz, {self.n_steps} steps "
            f"({values['duration']:g} s), substeps {values['substeps']}, "
            f"alpha_scale {values['alpha_scale']:g}, "
            f"fallback {self.gate.fallback} (hold at most {self.gate.hold_steps} steps), command limit "
            f"{self.sampled.command_limit:g} V, timing {self.timing}"
            + (f" (d = {self.pipeline_steps})" if self.pipeline_steps else "")
            + f", extra delay {self.sampled.delay_steps} samples"
        )

    def _whole_steps(self, seconds: float) -> int:
        # a hair of tolerance: 0.005 s * 1000 Hz is 4.999999... in floating point
        return int(math.floor(seconds * self.rate_hz + 1e-9))

    @property
    def fallback_steps(self) -> int:
        return self.gate.fallback_steps

    @property
    def road_missing_steps(self) -> int:
        return self.road.missing_steps

    # --- parameters changed at run time: the table validates (rclpy refuses read-only ones),
    # this applies after the change was accepted ---
    def _apply_change(self, params: Sequence[Any]) -> None:
        for p in params:
            if p.name == "fallback_command":
                self.gate.fallback = p.value
            elif p.name == "hold_timeout":
                self.gate.hold_steps = self._whole_steps(float(p.value))
            elif p.name.startswith("verdict."):
                field = p.name.split(".", 1)[1]
                self.criteria = VerdictCriteria(**{**self.criteria.__dict__, field: p.value})
            elif p.name in ("command_timeout", "deadline_fraction", "resend_interval", "progress_interval"):
                setattr(self, p.name, float(p.value))

    # --- inputs ---
    def _foreign(self, received: str, what: str) -> bool:
        reason = self.identity.check(received, what)
        if reason:
            self.fail(FOREIGN_TRAFFIC_EXIT, reason)  # the loop ends; the run is judged invalid
        return bool(reason)

    def _on_command(self, msg: ValveCommand) -> None:
        taken_ns = time.perf_counter_ns()  # CLOCK_MONOTONIC, as the controller's stamps
        self.commands_heard.take(msg)
        if self._foreign(msg.run_id, f"command from {msg.controller or 'unknown'}"):
            return
        step = int(msg.state_step)
        if not self._admitted(self.commander, self.command_sub):
            return
        if len(self._controllers) < MAX_NAMED_CONTROLLERS:
            self._controllers.add(msg.controller)  # the run's summary names who commanded the valve
        if msg.controller != self._commanding_law:
            # the one commander may switch its law (a parameter change): its field follows
            if self._commanding_law:
                self.get_logger().info(f"commands for step {step} on are from {msg.controller or 'unnamed'} "
                                       f"(was {self._commanding_law})")
            self._commanding_law = msg.controller
        if msg.pipeline_steps and msg.pipeline_steps != self.pipeline_steps:
            # a law compensating for another delay would act on a wrong prediction
            self.gate.rejected += 1
            self._rejected_command_log(
                f"command for step {step} planned for pipeline_steps {msg.pipeline_steps}, but this plant's "
                f"timing is {self.timing} with d = {self.pipeline_steps} (from {msg.controller or 'unknown'})"
            )
            return
        command: Any = msg.voltage
        if len(msg.profile):
            if len(msg.profile) != self.substeps:
                self.gate.rejected += 1
                self._rejected_command_log(
                    f"command for step {step} has a profile of {len(msg.profile)} sub-commands; this plant "
                    f"integrates {self.substeps} substeps per sample (from {msg.controller or 'unknown'})"
                )
                return
            command = tuple(msg.profile)
        self.hops.taken(step, msg.state_taken_ns, msg.law_done_ns, msg.command_sent_ns, taken_ns)
        reason = self.gate.offer(step, command, self.k - self.pipeline_steps, self.k)
        if reason:
            self._rejected_command_log(f"{reason} (from {msg.controller or 'unknown'})")
        elif step in self._sent_at and step not in self._received_at:
            self._received_at[step] = time.perf_counter()

    def _admitted(self, source: SinglePublisher, sub: Any) -> bool:
        """A message may be used while its input has the one publisher it started with (a count
        in the ROS graph, ~5 us); from a second one on, the input is cut off."""
        was_cut = source.cut_off
        count = sub.get_publisher_count()
        names = self._publisher_names(source.topic) if count > len(source.publishers) and not was_cut else ()
        admitted = source.admit(count, self.k, names)
        if source.cut_off and not was_cut:
            self._report_cut_off(source)
        return admitted

    def _report_cut_off(self, source: SinglePublisher) -> None:
        what = "safe 0 V latched" if source is self.commander else "the road held"
        self.get_logger().error(f"{source.reason}: {what} to the end; the run is invalid")

    def _check_graph(self) -> None:
        """Count the inputs' publishers: a second one mid-run cuts its input off."""
        for source, sub in ((self.commander, self.command_sub), (self.road_source, self.road_sub)):
            if source.cut_off:
                continue
            count = sub.get_publisher_count()
            if count > len(source.publishers):
                names = self._publisher_names(source.topic)
                if source.observe_graph(count, self.k, names):
                    self._report_cut_off(source)

    def _publisher_names(self, topic: str) -> list[str]:
        infos = self.get_publishers_info_by_topic(topic)
        return [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos]

    @property
    def controller_cut_off(self) -> bool:
        return self.trip.tripped or self.commander.cut_off

    def _on_road(self, msg: RoadSample) -> None:
        if self._foreign(msg.run_id, "road sample"):
            return
        if not self._admitted(self.road_source, self.road_sub):
            return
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
            msg.command_clipped = self._last_clipped
            msg.controller_cut_off = self.controller_cut_off
        self.state_pub.publish(msg)  # first: the other nodes start on it at once
        if not resend:
            self.state_sample.offer(msg)
        # /clock and /plant/timing cost a publish each step even with no reader: skip them then
        # (observers that must see every message subscribe before step 0, see startup_subscribers)
        if not resend and self.clock_pub.get_subscription_count():
            self._clock_msg.clock = msg.header.stamp
            self.clock_pub.publish(self._clock_msg)

    def _timing_stamp(self, k: int) -> Any:
        """Step k's stamp if its timing goes out (``rig_runtime.reader_sampling``), else None."""
        if not self._timing_sampling.has_readers():
            return None
        stamp = stamp_for_step(k, self.rate_hz)
        return stamp if self._timing_sampling.wanted(stamp) else None

    def _publish_timing(self, k: int, period: float, latency: float) -> None:
        stamp = self._timing_stamp(k)
        if stamp is None:
            return
        msg = self._timing_msg
        msg.header.stamp = stamp
        msg.step = k
        msg.period = period
        msg.jitter = period - self.dt if math.isfinite(period) else math.nan
        msg.command_latency = latency
        msg.late_commands = self.late_commands
        msg.rejected_commands = self.gate.rejected
        msg.fallback_steps = self.gate.fallback_steps
        msg.held_steps = self.gate.held_steps
        msg.continued_steps = self.gate.continued_steps
        msg.clipped_commands = int(self.sampled.clipped_steps)
        msg.road_missing_steps = self.road.missing_steps
        msg.road_lost = self.road.lost
        msg.limit_exceeded = self.monitor.limit_exceeded
        msg.diverged = self.monitor.diverged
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
            "held_steps": self.gate.held_steps,
            "clipped_commands": int(self.sampled.clipped_steps),
            "road_missing_steps": self.road_missing_steps,
            "road_lost": self.road.lost,
            "limit_exceeded": self.monitor.limit_exceeded,
            "diverged": self.monitor.diverged,
            "max_abs_travel": self.monitor.max_abs_travel,
            "overruns": self.overruns,
            "tripped_at": self.trip.tripped_at,
            "tripped_steps": self.tripped_steps,
            # the loop's own late share: the steps before the deadline trip (all, untripped)
            "late_before_cut_off": self.trip.late_before,
            "steps_before_cut_off": self.trip.steps_before,
            "foreign_commands": self.commander.refused,
            "foreign_road_samples": self.road_source.refused,
            "commander_cut_off_at": self.commander.cut_off_at,
            "road_cut_off_at": self.road_source.cut_off_at,
            **extra,
        }
        if kind != "progress":  # what RIG_PROCESS_TUNING achieved (refusals are in the log)
            record["process_tuning"] = ros_runtime.PROCESS_TUNING_IN_EFFECT
        print(f"RIG {kind} {json.dumps(record)}", flush=True)

    # --- the loop ---
    def run(self, executor: Any) -> int:
        if not self._wait_for_peers(executor):
            return self.exit_code(3)  # 5 if what it met meanwhile was another run's traffic
        for source in (self.commander, self.road_source):
            refused = source.start(self._publisher_names(source.topic))
            if refused:
                self.fail(FOREIGN_TRAFFIC_EXIT, refused)
                self._progress("summary", status="foreign_traffic",
                               verdict={"valid": False, "status": "foreign_traffic", "reasons": [refused]})
                return self.exit_code()
        self.get_logger().info("peers matched; starting")
        self.commands_heard.hearing = True
        self._note_command_publishers()
        self._progress("started", steps=self.n_steps, mode=self.mode, rate_hz=self.rate_hz,
                       timing=self.timing, pipeline_steps=self.pipeline_steps)
        realtime = self.mode == "realtime"
        # the loop's messages from a reused wait set with wait=set (RIG_PROCESS_TUNING), the
        # executor serving the rest once a step
        waiter = ros_runtime.loop_waiter(executor, [self.command_sub, self.road_sub],
                                         list(self.services))
        progress_every = max(1, round(self.progress_interval * self.rate_hz))
        graph_every = max(1, round(GRAPH_CHECK_PERIOD * self.rate_hz))
        wall_start = time.perf_counter()
        schedule_start = wall_start
        schedule_index = 0
        pending_timing: tuple[int, float, float] | None = None  # published after the next state
        previous_sent: float | None = None
        while self.running():
            k = self.k
            lead_in = realtime and k <= self.clock_lead_in  # a handshake: the clock has not started
            if realtime and not lead_in:
                self._sleep_until(waiter, schedule_start + (k - schedule_index) * self.dt)
            sent_ns = time.perf_counter_ns()
            self._sent_at[k] = sent = sent_ns * 1e-9
            due_ns = sent_ns  # lockstep and step 0: no schedule
            if realtime and not lead_in:
                due_ns = round((schedule_start + (k - schedule_index) * self.dt) * 1e9)
            if not self.trip.tripped:  # cut off, the controller answers nothing: no loop to trace
                self.hops.sent(k, due_ns, sent_ns)
            self._publish_state(k)
            if pending_timing is not None:
                self._publish_timing(*pending_timing)
            period = math.nan if previous_sent is None else sent - previous_sent
            previous_sent = sent
            if k >= self.n_steps:
                self._publish_timing(k, period, math.nan)
                break
            needed = k - self.pipeline_steps  # the state whose answer step k integrates with
            if lead_in:
                # step 0 is a handshake, as in lockstep: the clock starts once the controller has
                # answered (and is warm), not while it is still importing its law; so are the
                # clock_lead_in steps after it (the answer to state k before step k goes on): a loop's
                # first exchanges are 2-3x slower in every hop, which paced periods would count late
                self._await_lockstep(executor, k, k)
                late = False
                self.hops.close(needed, False)
                schedule_start = previous_sent = time.perf_counter()  # step j is due at + (j - k) dt
                schedule_index = k
            elif realtime:
                scheduled = schedule_start + (k - schedule_index) * self.dt
                if sent - scheduled > REANCHOR_PERIODS * self.dt:
                    self.overruns += 1
                    schedule_start, schedule_index = sent, k
                    scheduled = sent
                if self.pipeline_steps:
                    # pipelined: the answer was due when this step started (it had d periods);
                    # only the road, sent ahead, may still be waited for
                    waiter.spin_once(timeout_sec=0.0)
                    late = needed >= 0 and not self.gate.answered(needed)
                    self.hops.close(needed, late, round(scheduled * 1e9))
                    self._await_realtime(waiter, k, scheduled + self.deadline_fraction * self.dt, None)
                    if late:
                        self.gate.forget(needed)  # arrived while waiting for the road: still late
                else:
                    deadline = scheduled + self.deadline_fraction * self.dt
                    late = self._await_realtime(waiter, k, deadline, k)
                    self.hops.close(k, late, round(deadline * 1e9))
            else:
                late = False
                # a controller cut off sends nothing more: the plant does not wait for it
                waited = needed if needed >= 0 and not self.controller_cut_off else None
                self._await_lockstep(waiter, k, waited)
                self.hops.close(needed, False)
            if not self.running():
                break
            received = self._received_at.pop(needed, None)
            sent_needed = self._sent_at.pop(needed, None)
            latency = math.nan if received is None or sent_needed is None else received - sent_needed
            for old in [j for j in self._sent_at if j < needed]:  # bounded: only states in flight stay
                self._sent_at.pop(old, None)
                self._received_at.pop(old, None)
            pending_timing = (k, period, latency)
            self._periods.append(period)
            self._latencies.append(latency)
            try:
                self._step(k, late, needed)
            except PlantDivergedError as exc:
                self.monitor._diverge(k + 1, str(exc))
            if not self.monitor.diverged:
                self.monitor.check(k + 1, self.plant.state_tuple())
            if waiter is not executor:
                waiter.serve(executor)  # parameter services, between the loop's messages
            self.k = k + 1
            if self.monitor.diverged:
                # the rig's emergency stop: the last (non-physical) state is published for the
                # record, the valve goes to 0 V and nothing more is integrated
                self.get_logger().error(f"{self.monitor.divergence_reason}: stopping the run")
                self._publish_state(self.k)
                self._publish_timing(k, period, latency)
                break
            if self.k % graph_every == 0:
                self._check_graph()
            if self.k % progress_every == 0:
                self._progress("progress", wall_time=time.perf_counter() - wall_start)
        wall = time.perf_counter() - wall_start
        self._note_command_publishers()
        self._write_hop_trace()
        # before the verdict: a recorder that has not acknowledged every state would hold a bag
        # without them, and the verdict it records must say so
        self._unacknowledged = self._flush_for_the_record() if self.startup_observers else ()
        verdict = self._judge()
        self._publish_verdict(verdict)
        rate = self.k / wall if wall else 0.0
        self._progress("summary", status=verdict.status, wall_time=wall, steps_per_second=rate,
                       verdict=verdict.as_dict(), run_id=self.identity.run_id,
                       command_publishers=sorted(self._command_publishers),
                       controllers=sorted(self._controllers),
                       hop_breakdown=self.hops.summary(),
                       **timing_statistics(self._periods, self._latencies))
        self.get_logger().info(
            f"{verdict.status}: {self.k} steps in {wall:.2f} s wall ({rate:.0f} steps/s), "
            f"late {self.late_commands}, rejected {self.gate.rejected}, "
            f"fallback steps {self.fallback_steps}, clipped {int(self.sampled.clipped_steps)}; run "
            + ("VALID" if verdict.valid else "INVALID: " + "; ".join(verdict.reasons))
        )
        if verdict.valid:
            return 0
        codes = {"diverged": EXIT_DIVERGED, "foreign_traffic": FOREIGN_TRAFFIC_EXIT}
        return codes.get(verdict.status, EXIT_INVALID)

    def heard_counts(self) -> dict[str, dict[str, Any]]:
        return {CONTROLLER_COMMAND: self.commands_heard.record()} if self.commands_heard.count else {}

    def _note_command_publishers(self) -> None:
        for info in self.get_publishers_info_by_topic(CONTROLLER_COMMAND):
            if len(self._command_publishers) < MAX_NAMED_CONTROLLERS:
                self._command_publishers.add(f"{info.node_namespace.rstrip('/')}/{info.node_name}")

    def _write_hop_trace(self) -> None:
        """The kept hop records (``hop_trace_file``), after the loop: nothing of it is on the loop's path."""
        if not self.hop_trace_file:
            return
        payload = {"clock": "CLOCK_MONOTONIC", "unit": "ns", "rate_hz": self.rate_hz,
                   "timing": self.timing, "pipeline_steps": self.pipeline_steps, "mode": self.mode,
                   "fields": ["step", "scheduled", "state_sent", "state_taken", "law_done", "command_sent",
                              "command_taken", "deadline", "late"],
                   "closed": {"late": self.hops.late_closed, "on_time": self.hops.on_time_closed},
                   "records": records_to_json(self.hops.records())}
        try:
            with open(self.hop_trace_file, "w", encoding="utf-8") as out:
                json.dump(payload, out)
        except OSError as exc:  # the run itself is not invalid for it: say so and go on
            self.get_logger().error(f"hop_trace_file {self.hop_trace_file}: not written ({exc})")

    def _flush_for_the_record(self) -> tuple[str, ...]:
        """Wait until the readers acknowledged every message, the usual ``FLUSH_TIMEOUT``, and on
        up to ``RECORDER_FLUSH_LIMIT`` while an observer (the recorder) is what lags: /clock and
        /plant/timing, which only observers read, still unacknowledged. A recorder that fell
        behind under the realtime preset catches up once the loop stops; a dead controller or
        road (a /plant/state reader that will never acknowledge) costs no more than before."""
        late = self.flush_publishers()
        observed = {self.clock_pub.topic_name, self.timing_pub.topic_name}
        if not observed & set(late):
            return tuple(late)
        give_up = time.monotonic() + RECORDER_FLUSH_LIMIT - ros_runtime.FLUSH_TIMEOUT
        while observed & set(late) and time.monotonic() < give_up and not ros_runtime.orphaned():
            late = self.flush_publishers(RECORDER_FLUSH_SLICE, warn=False)
        # the observers caught up; the rest (/plant/state, read by them too) gets the usual bound
        return tuple(self.flush_publishers()) if late else ()

    def _judge(self) -> Verdict:
        detail = {"diverged": self.monitor.divergence_reason, "limit": self.monitor.limit_reason}
        if self.road.lost:
            detail["road"] = (f"road samples stopped at step {self.road.lost_at} (no sample for more than "
                              f"{self.road.timeout_steps} steps); the plant held the last height")
        if self.failure is not None:
            detail["foreign"] = self.failure[1]
        if self.trip.tripped:
            detail["tripped"] = self.trip.reason
        for source in (self.commander, self.road_source):
            if source.cut_off:  # the graph names a node some time after it counts its publisher
                source.name_newcomers(self._publisher_names(source.topic))
        intruded = tuple(f"{s.reason}; {s.refused} messages on it refused (never integrated)"
                         for s in (self.commander, self.road_source) if s.cut_off)
        counters = RunCounters(
            steps=self.k, expected_steps=self.n_steps, late_commands=self.late_commands,
            fallback_steps=self.gate.fallback_steps, held_steps=self.gate.held_steps,
            clipped_commands=int(self.sampled.clipped_steps), road_missing_steps=self.road.missing_steps,
            rejected_commands=self.gate.rejected + self.commander.refused, road_lost=self.road.lost,
            tripped=self.trip.tripped, foreign_publishers=intruded,
            limit_exceeded=self.monitor.limit_exceeded, diverged=self.monitor.diverged,
            foreign_traffic=self.failure is not None and self.failure[0] == FOREIGN_TRAFFIC_EXIT,
            max_abs_travel=self.monitor.max_abs_travel, detail=detail,
            unacknowledged=self._unacknowledged,
        )
        self._counters = counters
        return judge(counters, self.criteria)

    def _publish_verdict(self, verdict: Verdict) -> None:
        # a recorder subscribes to the topics it discovers every 0.5 s; the verdict is published
        # once, so give the observers a moment to match it (transient local: late is fine)
        if self.startup_observers and not ros_runtime.orphaned():
            self.wait_for_matches(None, [(self.verdict_pub, self.startup_observers)], VERDICT_MATCH_TIMEOUT)
        c = self._counters
        msg = RunVerdict(
            run_id=self.identity.run_id, valid=verdict.valid, status=verdict.status,
            reasons=list(verdict.reasons),
            steps=c.steps, expected_steps=c.expected_steps, late_commands=c.late_commands,
            fallback_steps=c.fallback_steps, held_steps=c.held_steps, clipped_commands=c.clipped_commands,
            road_missing_steps=c.road_missing_steps, rejected_commands=c.rejected_commands,
            late_share=c.late_share, max_abs_travel=c.max_abs_travel, limit_exceeded=c.limit_exceeded,
            diverged=c.diverged, road_lost=c.road_lost,
        )
        msg.header.stamp = stamp_for_step(self.k, self.rate_hz)
        msg.header.frame_id = "quarter_car"
        self.verdict_pub.publish(msg)

    def _wait_for_peers(self, executor: Any) -> bool:
        if self.startup_subscribers == 0:
            return True
        observers = self.startup_observers
        give_up = time.monotonic() + self.startup_timeout

        def ready() -> bool:
            # a road node reads the state's sampled copy (road_node): one of the state's readers
            # there, not one of the live view's sample readers
            roads = self._roads_on_sampled_copy()
            return (
                self.state_pub.get_subscription_count() + roads >= self.startup_subscribers
                and self.road_sub.get_publisher_count() >= 1
                and self.command_sub.get_publisher_count() >= 1
                and self.timing_pub.get_subscription_count() >= observers
                and self.clock_pub.get_subscription_count() >= observers
                and (self.state_sample.publisher.get_subscription_count()
                     >= self.startup_sample_readers + roads)
            )

        while self.running() and not ready():
            if time.monotonic() > give_up:
                roads = self._roads_on_sampled_copy()
                self.get_logger().error(
                    f"after {self.startup_timeout:g} s: {PLANT_STATE} has "
                    f"{self.state_pub.get_subscription_count()} (+ {roads} road on its sampled copy) of "
                    f"{self.startup_subscribers} subscribers, "
                    f"{ROAD} {self.road_sub.get_publisher_count()} publishers, {CONTROLLER_COMMAND} "
                    f"{self.command_sub.get_publisher_count()} publishers, {PLANT_TIMING} "
                    f"{self.timing_pub.get_subscription_count()} of {observers} observers, "
                    f"{PLANT_STATE_SAMPLED} {self.state_sample.publisher.get_subscription_count()} of "
                    f"{self.startup_sample_readers} readers; are road_node and controller_node running on "
                    f"ROS_DOMAIN_ID the same as this node?"
                )
                self._progress("summary", status="no_peers",
                               verdict={"valid": False, "status": "no_peers", "reasons": ["peers not found"]})
                return False
            executor.spin_once(timeout_sec=0.02)
        if observers > 0 or self.startup_sample_readers > 0:
            # observers (recorders, a view) also subscribe to the other nodes' topics; let those match
            settle = time.monotonic() + self.startup_settle
            while self.running() and time.monotonic() < settle:
                executor.spin_once(timeout_sec=0.05)
        return self.running()

    def _roads_on_sampled_copy(self) -> int:
        """Nodes publishing /road that read /plant/state/sampled (the ROS graph's names)."""
        roads = set(self._publisher_names(ROAD))
        if not roads:
            return 0
        infos = self.get_subscriptions_info_by_topic(PLANT_STATE_SAMPLED)
        return len(roads & {f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos})

    def _await_lockstep(self, executor: Any, k: int, command_step: int | None) -> None:
        """Spin until step k's road sample and the answer to state ``command_step`` (None: no
        command needed, a pipelined step before the first answer takes effect) are in, or the
        timeout passes."""
        started = time.perf_counter()
        give_up = started + self.command_timeout
        resend_at = started + self.resend_interval
        while self.running():
            need_command = (command_step is not None and not self.gate.answered(command_step)
                            and not self.controller_cut_off)  # cut off meanwhile: it sends no more
            need_road = not self.road.has(k) and not self.road_source.cut_off  # a cut-off road is held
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
                        "holding the last height (rate 0) until it answers again"
                    )
                return
            if now >= resend_at and not self.pipeline_steps:
                # same_period only: pipelined, the missing answer is to an older state, and a re-sent
                # state k would push that older state out of the controller's d + 1 queue
                self._publish_state(k, resend=True)
                resend_at = now + self.resend_interval
            executor.spin_once(timeout_sec=min(give_up, resend_at) - now)

    def _await_realtime(self, executor: Any, k: int, deadline: float, command_step: int | None) -> bool:
        """Spin until step k's road sample and the answer to ``command_step`` (None: none) are in or
        the deadline passes; True if that command is late."""
        def answered() -> bool:
            return command_step is None or self.gate.answered(command_step)

        while self.running():
            if answered() and self.road.has(k):
                return False
            now = time.perf_counter()
            if now >= deadline:
                return not answered()
            executor.spin_once(timeout_sec=deadline - now)
        return False

    def _sleep_until(self, executor: Any, wake: float) -> None:
        # spin while waiting so late answers are drained (and counted) before the next state; a
        # wait set stops taking at the wake-up, so a block of road samples arriving just before
        # it is taken after the state goes out, not in its place
        bounded = isinstance(executor, ros_runtime.LoopWaiter)
        while self.running():
            now = time.perf_counter()
            if now >= wake:
                return
            if bounded:
                executor.spin_once(timeout_sec=wake - now, take_until=wake)
            else:
                executor.spin_once(timeout_sec=wake - now)

    def _step(self, k: int, late: bool, command_step: int) -> None:
        if late:
            self.late_commands += 1
        if command_step < 0:
            # pipelined, before the first answer takes effect: the initial command, as the offline
            # simulator's delay line holds it (not a fallback)
            decision = CommandDecision(0.0, False, "")
        else:
            decision = self.gate.take(command_step, late=late)
        if self.trip.observe(k, late):
            if self.trip.tripped_at == k:
                self.get_logger().error(f"{self.trip.reason}; the run is invalid")
            decision = CommandDecision(0.0, True, "tripped: safe 0 V")
            self.tripped_steps += 1
        elif self.commander.cut_off:
            decision = CommandDecision(0.0, True, "a second commander: safe 0 V")
        elif decision.fallback:
            self._fallback_log(f"step {k}: {decision.reason}")
        was_lost = self.road.lost
        r0, r_rate, _fresh = self.road.take(k, self.dt)
        if self.road.lost and not was_lost:
            self.get_logger().error(
                f"road lost at step {k}: no sample for more than {self.road.timeout_steps} steps "
                f"(road_timeout); holding {r0:.4f} m, the run is invalid"
            )
        self.sampled.advance(decision.voltage, r0, r_rate)
        self._last_clipped = bool(self.sampled.last_clipped)
        if self._last_clipped:
            limit = self.sampled.command_limit
            self._clipped_log(f"step {k}: {decision.voltage!r} V clipped to +-{limit:g} V")
        self._last_applied = float(self.sampled.applied_command)
        self._last_fallback = decision.fallback
        self._held_road = r0 + r_rate * self.dt


def main(args: Sequence[str] | None = None) -> int:
    return main_for(PlantNode, args, __doc__ or "", lambda: PLANT_NODE_PARAMETERS)


if __name__ == "__main__":
    sys.exit(main())
