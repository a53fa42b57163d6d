"""controller_node: answers every /plant/state with the valve command for that step.

The controller is sampled by the plant: each PlantState k gives u_k = law.step(t_k, x_k, dt)
with dt = 1 / rate_hz, published as ValveCommand(state_step = k) together with the law's
internal state as ControllerStatus. A state that was already answered (the plant re-sends a
state while waiting) gets the same command again without stepping the law twice.

Parameters changed at run time are validated without side effects (the on-set callback builds
the gains it would use, each within its bound (``gains``), then runs a throwaway copy of every law
the change concerns once on the last state received, or the rest state before the first, with the
running law's filter state and estimate; it rejects the change with the reason if a gain is out of
range or the trial gives no finite command, so "successful" means the law runs) and applied
at the next state: a new law, or new gains, starts from the running law's filter state xb and,
for adaptive laws, its estimate thetahat (bumpless; never NaN, it seeds from the state if the
running law has nothing finite to hand over).

Faults (docs/nodes.md, controller_node):

- A failed switch (the trial at set time passed, the next state did not) is rolled back at
  once, never retried: the switch (build the law, reset it
  with the handover, compute its first command) is tried at the state after the change; if any
  part raises, the running law answers that state as if nothing happened, one ERROR names the
  reason, and the parameters are set back (``controller`` and the running law's gains) so that
  ``controller`` always names the law that computes the commands. A retry could only succeed
  where the failure came from that one state, and a non-finite state is checked before the
  switch is tried (the switch then waits for the next state). Gains of other laws set together
  with the failed switch stay stored, as any gain of a law that is not running.
- Skipped states are caught up: the state subscription has depth 1, so a controller that fell
  behind answers the newest state. When state k arrives after state j < k - 1, the law is first
  stepped over the k - j - 1 periods it did not see with the last measurement x_j held (the
  commands are discarded), so its filter state xb and estimate thetahat are at t_k when u_k is
  computed. With x held the filter ODE is linear with a constant rate, and each step solves it
  exactly, so the result is the filter advanced over the whole gap. A gap longer than
  ``MAX_CATCH_UP`` (1 s of samples) or a step going backwards (the plant restarted) restarts the
  law from the new state instead. Missed states are counted in ControllerStatus.skipped_states.
- A law that fails (non-finite state, overflow) publishes NaN for that state (the plant falls
  back at once) and restarts from the next; failures are counted in ControllerStatus.law_errors
  and logged through an ``IncidentLog`` (the first ten, then every thousandth with the count).
- Cut off by the plant (``PlantState.controller_cut_off``: the deadline trip, or a second
  commander on /controller/command): the plant applies the safe 0 V to the end, so the node stops
  publishing commands and status (one ERROR says why) instead of stepping a law whose commands
  no longer act (its filter and estimate would run away: thousands of volts).
- One rig per graph: every state's ``run_id`` is checked against the node's (``run_id``
  parameter, or the first run heard from when it is empty); a state of another run makes the
  node fail with ``FOREIGN_TRAFFIC_EXIT`` (5) without answering it. Every ValveCommand and
  ControllerStatus carries the run id.
- Complete bags: ``run`` first waits until /controller/command has ``startup_subscribers +
  startup_observers`` matched readers, /controller/status ``startup_observers`` and
  /controller/command/sampled ``startup_sample_readers`` (a live view; exit 3 after
  ``startup_timeout``), without spinning: a state that arrives meanwhile stays in the
  subscription (depth 1, the newest) and is answered once the loop spins.

Exit codes: 0 stopped, 2 invalid parameters, 3 subscribers not matched at startup, 5 foreign
traffic.
"""

from __future__ import annotations

import gc
import math
import sys
import time
from typing import Any, Sequence

from rclpy.parameter import Parameter

from quarter_car_plant.incident_log import IncidentLog
from quarter_car_plant.model_parameter_specs import model_values
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.sampled_plant import sample_time
from rig_runtime.node_parameters import NodeConfigError, spec_table
from rig_runtime.peer_parameters import PeerNotFound, plant_parameters
from rig_runtime.reader_sampling import ReaderSampling, SampledCopy
from rig_runtime.rig_topics import (
    CONTROLLER_COMMAND,
    CONTROLLER_COMMAND_SAMPLED,
    CONTROLLER_STATUS,
    PLANT_STATE,
)
from rig_runtime.ros_environment import environment_domain_id
from rig_runtime.ros_runtime import (
    SPIN_TIMEOUT,
    LoopLogger,
    RigNode,
    declare_from_specs,
    loop_waiter,
    main_for,
    rig_qos,
    seconds,
    table_validator,
)
from rig_runtime.run_identity import FOREIGN_TRAFFIC_EXIT, RunIdentity
from rig_runtime.shared_parameters import (
    SharedParameter,
    SharedParameterMismatch,
    agree,
    plant_names,
    plant_pipeline_steps,
)
from suspension_controllers.base import Controller, state_components
from suspension_controllers.controller_node_parameters import (
    controller_classes,
    controller_node_specs,
    law_gains,
)
from suspension_controllers.delay_compensation import DelayCompensator
from suspension_controllers.registry import make_controller
from suspension_interfaces.msg import ControllerStatus, PlantState, ValveCommand

STARTUP_EXIT = 3  # the subscribers did not match within startup_timeout (as plant_node)
# [s] longest gap of missed states the law is stepped over; a longer one restarts it (stepping
# costs 50-100 us a period here, so the catch-up stays below ~0.1 s of wall time)
MAX_CATCH_UP = 1.0
PLANT_CHECK_TIMEOUT = 2.0  # [s] to find the plant's parameters at start-up (else not checked)


def _finite_or_none(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


# what the plant must share with this node: its timeline, and what it accepts in a command (a
# declared d other than its own, a profile of other than its substeps: rejected, every step)
SHARED_WITH_PLANT = (
    SharedParameter("rate_hz", "Hz", ("rate_hz",), lambda p: float(p["rate_hz"])),
    SharedParameter("pipeline_steps", "samples", ("mode", "timing", "pipeline_steps"), plant_pipeline_steps,
                    applies=lambda own: bool(own["pipeline_steps"]),
                    hint="the plant rejects commands planned for another delay; 0 declares none"),
    SharedParameter("substeps", "", ("substeps",), lambda p: int(p["substeps"]),
                    applies=lambda own: own["compensation"] == "profile",
                    hint="the plant rejects a profile of another length"),
)


def build_law(name: str, values: dict[str, Any], nominal: PlantParameters, gain_set: str,
              period: float) -> Controller:
    """Law ``name`` as the node runs it: ``values`` are the node's parameters (gains, law_kernel,
    compensation, pipeline_steps, substeps, road_estimate); ValueError for a bad setting."""
    law = make_controller(name, nominal, gain_set, **law_gains(values, name))
    law.law_kernel = values["law_kernel"]  # ValueError for compiled without numba
    compensation = values["compensation"]
    if compensation == "none":
        return law
    # the commands take effect pipeline_steps periods after their state: run the law there
    return DelayCompensator(law, compensation, delay_steps=values["pipeline_steps"],  # type: ignore[return-value]
                            substeps=values["substeps"], period=period, nominal=nominal,
                            road_estimate=values["road_estimate"])


WARM_UP_STEPS = 3  # the compensator's road estimate predicts from its second step on


def warm_up_law(law: Controller, period: float) -> None:
    """Run a throwaway law from the rest state for a few periods: the first evaluations pay for
    lazy imports, caches and numba's dispatch (every compiled entry point a running law calls,
    with the argument types of the loop: the compensator's prediction and road estimate too,
    which its first step does not reach), which a real-time plant must not wait for at its first
    states. Errors are ignored: the real first state is handled (and reported) as any other."""
    try:
        law.reset((0.0,) * 6, 0.0)
        for j in range(WARM_UP_STEPS):
            law.step(j * period, (0.0,) * 6, period)
        law.internal_state()
    except (ValueError, ArithmeticError):
        pass


class ControllerNode(RigNode):
    def __init__(self) -> None:
        super().__init__("controller_node")
        gain_set = self.declare_parameter("gain_set", "paper").value
        try:
            specs = controller_node_specs(gain_set)
        except ValueError as exc:
            raise NodeConfigError(f"controller_node: {exc}") from None
        self.undeclare_parameter("gain_set")  # declared again below, with its descriptor
        self._specs = spec_table(specs)
        self._values = declare_from_specs(self, specs)
        self.add_on_set_parameters_callback(table_validator(self._specs, self._check_change))
        self.add_post_set_parameters_callback(self._note_change)

        self.gain_set: str = gain_set
        self.rate_hz: float = self._values["rate_hz"]
        self.dt = 1.0 / self.rate_hz
        self.max_catch_up = max(1, round(MAX_CATCH_UP * self.rate_hz))  # [samples]
        try:
            self.nominal = PlantParameters().replace(**model_values(self._values, "nominal"))
            self.law = self._build(self._values["controller"], self._values)
        except ValueError as exc:
            raise NodeConfigError(f"controller_node: {exc}") from None
        self._warm_up()
        self._pending_rebuild = False
        self._rolling_back = False  # set while the node sets its own parameters back
        self._started = False
        self._last_step: int | None = None
        self._last_x: tuple[float, ...] | None = None
        self._last_command: ValveCommand | None = None
        self._rate_checked = False
        self.cut_off_at: int | None = None  # the step of the first state saying controller_cut_off
        self._command_msg = ValveCommand()
        self._status_msg = ControllerStatus()
        self.identity = RunIdentity(self._values["run_id"])
        logger = self.get_logger()
        loop_logger = LoopLogger(logger, "controller_node loop")  # 10 us a line, rclpy's 0.6-5 ms
        self.law_failures = IncidentLog(loop_logger, "law failure", level="error")
        self.gaps = IncidentLog(loop_logger, "states skipped", level="info")
        self.skipped_states = 0

        qos = rig_qos()
        self.command_pub = self.create_publisher(ValveCommand, CONTROLLER_COMMAND, qos)
        self.status_pub = self.create_publisher(ControllerStatus, CONTROLLER_STATUS, qos)
        # its 100 Hz sample for a live view (rig_topics.SAMPLED_COPIES): nothing goes out unread
        self.command_sample = SampledCopy(
            self.create_publisher(ValveCommand, CONTROLLER_COMMAND_SAMPLED, qos))
        # every step for a recorder, a sim-time grid while only a live view samples it
        self._status_sampling = ReaderSampling(self, self.status_pub)
        self.state_sub: Any = None  # created in run(), once the readers of our topics matched
        self.get_logger().info(
            f"{self.law.name} with gain set {self.gain_set} at {self.rate_hz:g} Hz "
            f"(law_kernel {self._values['law_kernel']}: {self.law.kernel_note()}): {self.law.gains}"
        )

    def _warm_up(self) -> None:
        """A throwaway copy of the law, warmed (``warm_up_law``) before the plant can start."""
        warm_up_law(self._build(self._values["controller"], self._values), self.dt)

    # --- the loop: subscribers first (complete bags), then answer states ---
    def run(self, executor: Any) -> int:
        observers = self._values["startup_observers"]
        wanted = [(self.command_pub, self._values["startup_subscribers"] + observers),
                  (self.status_pub, observers),
                  (self.command_sample.publisher, self._values["startup_sample_readers"])]
        lacking = self.wait_for_matches(executor, wanted, self._values["startup_timeout"])
        if lacking:
            domain = environment_domain_id()
            self.fail(STARTUP_EXIT, f"controller_node: {lacking}; are plant_node (and the recorder) running "
                                    f"on ROS_DOMAIN_ID {domain}?")
            return self.exit_code()
        if self._values["startup_subscribers"]:
            self._check_plant(executor)  # the plant is up: it subscribed to our commands
        # the start-up's garbage now, before the plant can start: a full collection of the imports'
        # objects takes 20-60 ms here, 20-60 late commands if it fell in the run's first periods
        gc.collect()
        # Subscribing only now is the signal the plant waits for: it counts /plant/state readers
        # before step 0, so it cannot start while our command and status readers (a recorder)
        # are still unmatched. depth 1: a controller that fell behind answers the newest state and
        # skips the backlog (the plant has moved on; in lockstep there is never more than one state
        # in flight); the law is stepped over the skipped periods (_catch_up)
        self.state_sub = self.create_subscription(
            PlantState, PLANT_STATE, self._on_state, rig_qos(depth=self._values["pipeline_steps"] + 1)
        )
        waiter = loop_waiter(executor, [self.state_sub], list(self.services))
        if waiter is executor:
            return super().run(executor)
        # wait=set: states from the wait set; the executor serves parameter changes between them
        while self.running():
            waiter.spin_once(timeout_sec=SPIN_TIMEOUT)
            waiter.serve(executor)
        return self.exit_code()

    def _check_plant(self, executor: Any) -> None:
        """Refuse to start (NodeConfigError: exit 2, one line) when the plant would reject this
        node's commands or runs another timeline; a /plant/state publisher that is not a plant_node
        (no such parameters: a test's or a player's) is not checked."""
        try:
            # a moment, not the whole start-up timeout: the plant is up (it subscribed to our commands)
            plant, values = plant_parameters(self, executor, plant_names(SHARED_WITH_PLANT),
                                             PLANT_CHECK_TIMEOUT)
        except PeerNotFound as exc:
            self.get_logger().warning(f"shared parameters not checked: {exc}")
            return
        try:
            agree("controller_node", plant, self._values, values, SHARED_WITH_PLANT)
        except SharedParameterMismatch as exc:
            raise NodeConfigError(str(exc)) from None

    # --- laws from parameter values (pure: used by validation too) ---
    def _build(self, name: str, values: dict[str, Any]) -> Controller:
        return build_law(name, values, self.nominal, self.gain_set, self.dt)

    def _check_change(self, changes: dict[str, Any]) -> str | None:
        proposed = {**self._values, **changes}
        laws = {proposed["controller"]} | {n.split(".", 1)[0] for n in changes if "." in n}
        for law in sorted(laws & set(controller_classes())):
            try:
                cls = controller_classes()[law]
                cls.gains_type.from_set(self.gain_set, **law_gains(proposed, law))
            except ValueError as exc:
                return str(exc)
            failure = self._trial(law, proposed)
            if failure:
                return failure
        return None

    def _trial(self, name: str, values: dict[str, Any]) -> str:
        """Run a throwaway copy of law ``name`` with ``values`` once, as a switch would start it: on
        the last state received (the rest state before the first), with the running law's filter
        state and estimate. "" if it gives a finite command, else why not. Side-effect free: the
        running law is only read."""
        x = self._last_x if self._last_x is not None else (0.0,) * 6
        t = sample_time(self._last_step or 0, self.rate_hz)
        try:
            law = self._build(name, values)
            handover = self.law.internal_state() if self._started else {}
            xb = _finite_or_none(handover.get("xb_next"))
            theta_hat = _finite_or_none(handover.get("theta_hat_next")) if law.adaptive else None
            if theta_hat is None and law.adaptive:
                theta_hat = values["theta_hat_scale"] * self.nominal.theta
            law.reset(x, t, xb=xb, theta_hat=theta_hat)
            u = law.step(t, x, self.dt)
        except (ValueError, ArithmeticError, RuntimeError) as exc:
            return f"{name} with these gains fails on the {'last' if self._last_x else 'rest'} state: " \
                   f"{type(exc).__name__}: {exc}"
        commands = u if isinstance(u, tuple) else (u,)
        if not all(math.isfinite(float(v)) for v in commands):
            return (f"{name} with these gains gives a non-finite command ({u!r}) on the "
                    f"{'last' if self._last_x else 'rest'} state; refused")
        return ""

    def _note_change(self, params: Sequence[Any]) -> None:
        changed = [p.name for p in params if p.name in self._specs]
        for p in params:
            if p.name in self._specs:
                self._values[p.name] = self._specs[p.name].coerce(p.value)
        if self._rolling_back:
            return  # the parameters are being set back to the running law: nothing to switch
        # gains of a law that is not running are only stored: used when it is switched to
        running = self._values["controller"] + "."
        if any(name == "controller" or name.startswith(running) for name in changed):
            self._pending_rebuild = True

    def _switch(self, x: tuple[float, ...], t: float) -> Any:
        """Switch to the law (or gains) the parameters now name, carrying the internal state, and
        return its first command; on failure roll the parameters back and return None (the
        running law is untouched and answers the state)."""
        old = self.law
        try:
            new = self._build(self._values["controller"], self._values)
            handover = old.internal_state() if self._started else {}
            xb = _finite_or_none(handover.get("xb_next"))
            theta_hat = _finite_or_none(handover.get("theta_hat_next")) if new.adaptive else None
            if theta_hat is None and new.adaptive and not self._started:
                theta_hat = self._values["theta_hat_scale"] * self.nominal.theta
            new.reset(x, t, xb=xb, theta_hat=theta_hat)
            u = new.step(t, x, self.dt)
        except (ValueError, ArithmeticError, RuntimeError) as exc:
            self._roll_back(old, t, f"{type(exc).__name__}: {exc}")
            return None
        self.law = new
        self._started = True
        self.get_logger().info(
            f"t={t:.4f} s: now {new.name} {new.gains} (xb {'carried' if xb is not None else 'from x3'}, "
            f"thetahat {'carried' if theta_hat is not None else 'nominal/scaled'}, {new.kernel_note()})"
        )
        return u

    def _roll_back(self, running: Controller, t: float, reason: str) -> None:
        """Set ``controller`` and the running law's gains back to what the running law uses."""
        wanted: dict[str, Any] = {"controller": running.name}
        wanted.update({f"{running.name}.{g}": float(v) for g, v in running.gains.as_dict().items()})
        proposed = {name: self._values.get(name) for name in wanted}
        changes = [Parameter(name, value=v) for name, v in wanted.items() if self._values.get(name) != v]
        self._rolling_back = True  # the post-set callback runs inside set_parameters: no new switch
        try:
            result = self.set_parameters_atomically(changes) if changes else None
        finally:
            self._rolling_back = False
        undone = "" if result is None or result.successful else f"; rolling back failed too: {result.reason}"
        asked = ", ".join(f"{n}={v}" for n, v in proposed.items() if v != wanted[n])
        self.get_logger().error(
            f"t={t:.4f} s: switch to {asked or 'new gains'} failed ({reason}); parameters set back: "
            f"{running.name} keeps running with {running.gains}{undone}"
        )

    # --- the answer to each state ---
    def _on_state(self, msg: PlantState) -> None:
        taken_ns = time.perf_counter_ns()  # CLOCK_MONOTONIC: the hop stamps (rig_runtime.hop_trace)
        if self.failure is not None:
            return  # failed (foreign traffic): the loop is ending, answer nothing more
        reason = self.identity.check(msg.run_id, f"{PLANT_STATE} step {msg.step}")
        if reason:
            self.fail(FOREIGN_TRAFFIC_EXIT, f"controller_node: {reason}")
            return
        k = int(msg.step)
        if msg.controller_cut_off or self.cut_off_at is not None:
            if self.cut_off_at is None:
                self.cut_off_at = k
                self.get_logger().error(
                    f"state {k}: the plant has cut this controller off (deadline trip or a second commander; "
                    "it applies the safe 0 V to the end): publishing no more commands")
            return
        if k == self._last_step and self._last_command is not None:
            self.command_pub.publish(self._last_command)  # a re-sent state: same answer
            return
        t = sample_time(k, self.rate_hz)
        if not self._rate_checked:
            self._rate_checked = True
            if abs(seconds(msg.header.stamp) - t) > 0.5 * self.dt:
                self.get_logger().error(
                    f"state {k} is stamped {seconds(msg.header.stamp):.6f} s but k / rate_hz = {t:.6f} s: "
                    f"is rate_hz ({self.rate_hz:g}) the plant's?"
                )
        x = (msg.body_position, msg.body_velocity, msg.wheel_position, msg.wheel_velocity,
             msg.load_pressure, msg.spool_position)
        started = time.perf_counter_ns()
        try:
            u = self._command(k, t, x)
        except (ValueError, ArithmeticError) as exc:  # bad state, or the law diverged/overflowed
            # no valid command: say so with NaN (the plant falls back at once instead of timing
            # out) and start the law afresh from the next state
            self.law_failures(f"step {k}: {self.law.name} failed: {exc}")
            u = math.nan
            self._started = False
        law_done_ns = time.perf_counter_ns()
        compute_time = (law_done_ns - started) * 1e-9
        profile: tuple[float, ...] = ()
        if isinstance(u, tuple):  # compensation profile: the sub-commands of the period it acts in
            profile, u = u, float(u[0])
        u = float(u)
        if k == self._values["test_nan_command_step"]:
            u = math.nan
            profile = ()
        command = self._command_msg  # reused: filling a message costs less than building one
        command.header.stamp = msg.header.stamp
        command.run_id = self.identity.run_id
        command.state_step = k
        command.voltage = u
        command.controller = self.law.name
        command.pipeline_steps = self._values["pipeline_steps"]
        command.profile = list(profile)
        command.state_taken_ns = taken_ns
        command.law_done_ns = law_done_ns
        command.command_sent_ns = time.perf_counter_ns()
        self.command_pub.publish(command)
        self.command_sample.offer(command)
        self._last_step, self._last_x, self._last_command = k, x, command
        self._publish_status(msg, k, u, compute_time)

    def _command(self, k: int, t: float, x: tuple[float, ...]) -> Any:
        """u_k: catch up over skipped states, switch if a change is pending, then step the law."""
        self._catch_up(k)
        if self._pending_rebuild:
            state_components(x)  # a bad state fails here (a law error), the switch waits for the next
            self._pending_rebuild = False
            u = self._switch(x, t)
            if u is not None:
                return u
        if not self._started:
            self._start(x, t)
        return self.law.step(t, x, self.dt)  # a float, or a tuple of sub-commands (profile)

    def _catch_up(self, k: int) -> None:
        """Bring the law's internal state to t_k when states between the last one and k were missed."""
        last = self._last_step
        if last is None:
            return  # the first state: nothing was missed (a controller started late starts here)
        if k < last:
            self.get_logger().warning(f"state {k} after {last}: the plant restarted; resetting")
            self._started = False
            return
        missed = k - last - 1
        if missed <= 0:
            return
        self.skipped_states += missed
        if missed > self.max_catch_up:
            self.get_logger().warning(
                f"state {k} after {last}: {missed} states missed (more than {MAX_CATCH_UP:g} s); "
                "restarting the law from this state"
            )
            self._started = False
            return
        self.gaps(f"state {k} after {last}: the law advanced over {missed} missed periods "
                  f"(total {self.skipped_states})")
        if not self._started or self._last_x is None:
            return  # the law restarts from x_k anyway
        for j in range(last + 1, k):  # x_last held, as the law itself holds x over a period
            self.law.step(sample_time(j, self.rate_hz), self._last_x, self.dt)

    def _start(self, x: tuple[float, ...], t: float) -> None:
        theta_hat = self._values["theta_hat_scale"] * self.nominal.theta if self.law.adaptive else None
        self.law.reset(x, t, theta_hat=theta_hat)
        self._started = True

    def _status_wanted(self, stamp: Any) -> bool:
        """Whether the status of the state stamped ``stamp`` goes out (``rig_runtime.reader_sampling``:
        every step for a recorder, a sim-time grid while only a live view samples it; none without
        readers: a publish costs even without one)."""
        return self._status_sampling.wanted(stamp)

    def _publish_status(self, state: PlantState, k: int, u: float, compute_time: float) -> None:
        if not self._status_wanted(state.header.stamp):
            return
        status = self._status_msg
        status.header.stamp = state.header.stamp
        status.run_id = self.identity.run_id
        status.state_step = k
        status.controller = self.law.name
        status.gain_set = self.gain_set
        status.pipeline_steps = self._values["pipeline_steps"]
        status.compensation = self._values["compensation"]
        status.command = u
        status.compute_time = compute_time
        status.law_errors = self.law_failures.count
        status.skipped_states = self.skipped_states
        if self._started:
            internal = self.law.internal_state()
            status.filter_state = float(internal["xb"])
            status.theta_hat = float(internal["theta_hat"])
            status.error_names = list(self.law.error_names)
            status.error_coordinates = [float(internal[n]) for n in self.law.error_names]
        else:
            status.filter_state = math.nan
            status.theta_hat = math.nan
            status.error_names = []
            status.error_coordinates = []
        self.status_pub.publish(status)


def main(args: Sequence[str] | None = None) -> int:
    return main_for(ControllerNode, args, __doc__ or "", controller_node_specs)


if __name__ == "__main__":
    sys.exit(main())
