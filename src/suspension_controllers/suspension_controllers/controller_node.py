"""controller_node: answers every /plant/state with the valve command for that step.

The controller is sampled by the plant: each PlantState k gives u_k = law.step(t_k, x_k, dt)
with dt = 1 / rate_hz, published as ValveCommand(state_step = k) together with the law's
internal state as ControllerStatus. A state that was already answered (the plant re-sends a
state while waiting) gets the same command again without stepping the law twice.

Parameters changed at run time are validated without side effects (the on-set callback builds
the gains it would use and rejects the change with the reason if they are invalid) and applied
at the next state: a new law, or new gains, starts from the running law's filter state xb and,
for adaptive laws, its estimate thetahat (bumpless; never NaN, it seeds from the state if the
running law has nothing finite to hand over).
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, Sequence

from quarter_car_plant.node_parameters import NodeConfigError, model_values, spec_table
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.ros_runtime import (
    RigNode,
    declare_from_specs,
    main_for,
    rig_qos,
    seconds,
    table_validator,
)
from quarter_car_plant.sampled_plant import sample_time
from suspension_controllers.base import Controller
from suspension_controllers.controller_node_parameters import (
    controller_classes,
    controller_node_specs,
    law_gains,
)
from suspension_controllers.registry import make_controller
from suspension_interfaces.msg import ControllerStatus, PlantState, ValveCommand


def _finite_or_none(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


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
        try:
            self.nominal = PlantParameters().replace(**model_values(self._values, "nominal"))
            self.law = self._build(self._values["controller"], self._values)
        except ValueError as exc:
            raise NodeConfigError(f"controller_node: {exc}") from None
        self._warm_up()
        self._pending_rebuild = False
        self._started = False
        self._last_step: int | None = None
        self._last_command: ValveCommand | None = None
        self._rate_checked = False
        self._command_msg = ValveCommand()
        self._status_msg = ControllerStatus()

        qos = rig_qos()
        self.command_pub = self.create_publisher(ValveCommand, "/controller/command", qos)
        self.status_pub = self.create_publisher(ControllerStatus, "/controller/status", qos)
        # depth 1: a controller that fell behind answers the newest state and skips the backlog
        # (the plant has moved on; in lockstep there is never more than one state in flight)
        self.state_sub = self.create_subscription(
            PlantState, "/plant/state", self._on_state, rig_qos(depth=1)
        )
        self.get_logger().info(
            f"{self.law.name} with gain set {self.gain_set} at {self.rate_hz:g} Hz: {self.law.gains}"
        )

    def _warm_up(self) -> None:
        """Run a throwaway copy of the law once: the first evaluation pays for lazy imports and
        caches, which a real-time plant must not wait for at its first state."""
        law = self._build(self._values["controller"], self._values)
        try:
            law.reset((0.0,) * 6, 0.0)
            law.step(0.0, (0.0,) * 6, self.dt)
            law.internal_state()
        except (ValueError, ArithmeticError):
            pass  # only a warm-up: the real first state is handled (and reported) as any other

    # --- laws from parameter values (pure: used by validation too) ---
    def _build(self, name: str, values: dict[str, Any]) -> Controller:
        return make_controller(name, self.nominal, self.gain_set, **law_gains(values, name))

    def _check_change(self, changes: dict[str, Any]) -> str | None:
        proposed = {**self._values, **changes}
        laws = {proposed["controller"]} | {n.split(".", 1)[0] for n in changes if "." in n}
        for law in laws & set(controller_classes()):
            try:
                cls = controller_classes()[law]
                cls.gains_type.from_set(self.gain_set, **law_gains(proposed, law))
            except ValueError as exc:
                return str(exc)
        return None

    def _note_change(self, params: Sequence[Any]) -> None:
        changed = [p.name for p in params if p.name in self._specs]
        for p in params:
            if p.name in self._specs:
                self._values[p.name] = self._specs[p.name].coerce(p.value)
        # gains of a law that is not running are only stored: used when it is switched to
        running = self._values["controller"] + "."
        if any(name == "controller" or name.startswith(running) for name in changed):
            self._pending_rebuild = True

    def _rebuild(self, x: tuple[float, ...], t: float) -> None:
        """Switch to the law (or gains) the parameters now name, carrying the internal state."""
        old = self.law
        new = self._build(self._values["controller"], self._values)
        handover = old.internal_state() if self._started else {}
        xb = _finite_or_none(handover.get("xb_next"))
        theta_hat = _finite_or_none(handover.get("theta_hat_next")) if new.adaptive else None
        if theta_hat is None and new.adaptive and not self._started:
            theta_hat = self._values["theta_hat_scale"] * self.nominal.theta
        new.reset(x, t, xb=xb, theta_hat=theta_hat)
        self.law = new
        self._started = True
        self.get_logger().info(
            f"t={t:.4f} s: now {new.name} {new.gains} (xb {'carried' if xb is not None else 'from x3'}, "
            f"thetahat {'carried' if theta_hat is not None else 'nominal/scaled'})"
        )

    # --- the answer to each state ---
    def _on_state(self, msg: PlantState) -> None:
        k = int(msg.step)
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
        if self._last_step is not None and k < self._last_step:
            self.get_logger().warning(f"state {k} after {self._last_step}: the plant restarted; resetting")
            self._started = False
        started = time.perf_counter()
        try:
            if self._pending_rebuild:
                self._pending_rebuild = False
                self._rebuild(x, t)
            elif not self._started:
                self._start(x, t)
            u = float(self.law.step(t, x, self.dt))
        except (ValueError, ArithmeticError) as exc:  # bad state, or the law diverged/overflowed
            # no valid command: say so with NaN (the plant falls back at once instead of timing
            # out) and start the law afresh from the next state
            self.get_logger().error(f"step {k}: {self.law.name} failed: {exc}")
            u = math.nan
            self._started = False
        compute_time = time.perf_counter() - started
        if k == self._values["test_nan_command_step"]:
            u = math.nan
        command = self._command_msg  # reused: filling a message costs less than building one
        command.header.stamp = msg.header.stamp
        command.state_step = k
        command.voltage = u
        command.controller = self.law.name
        self.command_pub.publish(command)
        self._last_step, self._last_command = k, command
        self._publish_status(msg, k, u, compute_time)

    def _start(self, x: tuple[float, ...], t: float) -> None:
        theta_hat = self._values["theta_hat_scale"] * self.nominal.theta if self.law.adaptive else None
        self.law.reset(x, t, theta_hat=theta_hat)
        self._started = True

    def _publish_status(self, state: PlantState, k: int, u: float, compute_time: float) -> None:
        if not self.status_pub.get_subscription_count():
            return  # a publish costs even without a reader (recorders subscribe before step 0)
        status = self._status_msg
        status.header.stamp = state.header.stamp
        status.state_step = k
        status.controller = self.law.name
        status.gain_set = self.gain_set
        status.command = u
        status.compute_time = compute_time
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
