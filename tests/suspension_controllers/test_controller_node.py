"""controller_node under faults, as a real process over DDS fed by a plant stand-in in the test.

The test process publishes PlantState messages one at a time (the lockstep handshake: it waits
for the answer to each) and reads /controller/command, /controller/status and the parameter
services. What is checked: skipped states are caught up (the law's filter state and estimate
equal a reference that advanced over the missed periods, not one that advanced once), a too long
gap restarts the law, a failed switch is rolled back (the parameter names the running law), a
failing law is counted and its errors are rate-limited, foreign traffic stops the node, and the
node answers nothing before its readers are matched (state 0 waits, is not lost), or gives up (exit 3).
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("suspension_interfaces.msg")

from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from quarter_car_plant.incident_log import LOG_FIRST  # noqa: E402
from quarter_car_plant.parameters import PlantParameters  # noqa: E402
from rig_runtime.ros_runtime import rig_qos, stamp_for_step  # noqa: E402
from rig_runtime.run_identity import FOREIGN_TRAFFIC_EXIT  # noqa: E402
from ros_env import python_module, ros_args  # noqa: E402
from suspension_controllers.registry import make_controller  # noqa: E402
from suspension_interfaces.msg import ControllerStatus, PlantState, ValveCommand  # noqa: E402

RATE_HZ = 100.0  # a slow rate: the filter moves visibly in a few periods
NODE = "suspension_controllers.controller_node"


def state_at(k: int) -> tuple[float, ...]:
    """A made-up but physical state sequence; x3 moves, so the filter xb lags behind it."""
    return (0.004 * math.sin(0.3 * k), 0.05 * math.cos(0.3 * k), 0.003 * k, 0.1, 2e5 + 1e4 * k, 1e-4)


def start_controller(ros_processes: Any, **params: Any) -> Any:
    # The test is the only reader: no plant subscriber; it is the one observer (command + status),
    # so the controller answers only once it has matched both of the test's subscriptions.
    settings = {"rate_hz": RATE_HZ, "startup_subscribers": 0, "startup_observers": 1, **params}
    return ros_processes.start("controller", python_module(NODE, *ros_args(settings)))


class PlantStandIn:
    """Publishes states, collects commands and statuses, calls the controller's parameter services."""

    def __init__(self, context: Any, subscribe_command: bool = True) -> None:
        self.node = rclpy.create_node("controller_fault_test", context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.state_pub = self.node.create_publisher(PlantState, "/plant/state", rig_qos())
        self.commands: dict[int, list[ValveCommand]] = {}
        self.statuses: dict[int, ControllerStatus] = {}
        self.status_sub = self.node.create_subscription(
            ControllerStatus, "/controller/status", lambda m: self.statuses.__setitem__(m.state_step, m),
            rig_qos(),
        )
        self.command_sub = None
        if subscribe_command:
            self.subscribe_command()
        self.set_client = self.node.create_client(SetParameters, "/controller_node/set_parameters")
        self.get_client = self.node.create_client(GetParameters, "/controller_node/get_parameters")

    def subscribe_command(self) -> None:
        self.command_sub = self.node.create_subscription(
            ValveCommand, "/controller/command",
            lambda m: self.commands.setdefault(m.state_step, []).append(m), rig_qos(),
        )

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_controller(self, timeout: float = 30.0) -> None:
        self.spin_until(lambda: self.state_pub.get_subscription_count() >= 1, timeout,
                        "the controller's state subscription")

    def send(self, k: int, x: tuple[float, ...] | None = None, run_id: str = "",
             cut_off: bool = False) -> None:
        msg = PlantState()
        msg.controller_cut_off = cut_off
        msg.header.stamp = stamp_for_step(k, RATE_HZ)
        msg.run_id = run_id
        msg.step = k
        (msg.body_position, msg.body_velocity, msg.wheel_position, msg.wheel_velocity, msg.load_pressure,
         msg.spool_position) = state_at(k) if x is None else x
        self.state_pub.publish(msg)

    def answer(self, k: int, x: tuple[float, ...] | None = None, run_id: str = "",
               timeout: float = 20.0) -> tuple[ValveCommand, ControllerStatus]:
        """Send state k and wait for its command and status (the controller sends both)."""
        self.send(k, x, run_id)
        self.spin_until(lambda: k in self.commands and k in self.statuses, timeout,
                        f"the answer to state {k}")
        return self.commands[k][-1], self.statuses[k]

    def set_parameters(self, values: dict[str, Any]) -> list[Any]:
        self.spin_until(self.set_client.service_is_ready, 20.0, "the set_parameters service")
        request = SetParameters.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        future = self.set_client.call_async(request)
        self.spin_until(future.done, 10.0, "the set_parameters answer")
        return list(future.result().results)

    def get_parameters(self, names: list[str]) -> list[Any]:
        self.spin_until(self.get_client.service_is_ready, 20.0, "the get_parameters service")
        future = self.get_client.call_async(GetParameters.Request(names=names))
        self.spin_until(future.done, 10.0, "the get_parameters answer")
        return [Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
                for n, v in zip(names, future.result().values)]

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.fixture
def plant(rclpy_context: Any) -> Any:
    stand_in = PlantStandIn(rclpy_context)
    yield stand_in
    stand_in.close()


def reference(law_name: str, steps: list[int], catch_up: bool,
              states: dict[int, tuple[float, ...]] | None = None) -> tuple[float, dict[str, Any]]:
    """The pure law fed the states ``steps`` (``states`` replaces some of ``state_at``); with
    ``catch_up`` stepped over the missing periods with the last state held (what the node must
    do), else advanced once per received state."""

    def state_at(k: int) -> tuple[float, ...]:
        return (states or {}).get(k) or globals()["state_at"](k)

    nominal = PlantParameters()
    law = make_controller(law_name, nominal, "paper")
    dt = 1.0 / RATE_HZ
    previous = None
    u = math.nan
    for k in steps:
        if previous is None:
            law.reset(state_at(k), 0.0, theta_hat=nominal.theta if law.adaptive else None)
        elif catch_up:
            for j in range(previous + 1, k):
                law.step(j * dt, state_at(previous), dt)
        u = law.step(k * dt, state_at(k), dt)
        previous = k
    return u, law.internal_state()


def test_skipped_states_advance_the_law_over_the_missed_periods(ros_processes: Any, plant: Any) -> None:
    start_controller(ros_processes, controller="adaptive_ii")
    plant.wait_for_controller()
    for k in (0, 1, 2):
        command, status = plant.answer(k, run_id="run-a")
        assert status.skipped_states == 0
    command, status = plant.answer(5, run_id="run-a")

    u_caught_up, caught_up = reference("adaptive_ii", [0, 1, 2, 5], catch_up=True)
    u_once, once = reference("adaptive_ii", [0, 1, 2, 5], catch_up=False)
    assert status.skipped_states == 2
    assert status.law_errors == 0
    got = {"xb": status.filter_state, "theta_hat": status.theta_hat, "u": command.voltage}
    want = {"xb": caught_up["xb"], "theta_hat": caught_up["theta_hat"], "u": u_caught_up}
    wrong = {"xb": once["xb"], "theta_hat": once["theta_hat"], "u": u_once}
    for name in got:
        assert got[name] == pytest.approx(want[name], rel=1e-12, abs=0.0), name
        # the two references are far apart (tens of percent for xb): the node is not the other one
        assert abs(got[name] - wrong[name]) > 1e-3 * abs(want[name]), name
    # the node had no run id: it adopted the states' one and stamps it on what it sends
    assert command.run_id == status.run_id == "run-a"

    # a gap of more than 1 s of samples restarts the law from the new state: xb = x3 there
    far = 5 + int(RATE_HZ) + 20
    command, status = plant.answer(far, run_id="run-a")
    assert status.skipped_states == 2 + (far - 5 - 1)
    assert status.filter_state == state_at(far)[2]
    assert math.isfinite(command.voltage)
    assert "restarting the law" in ros_processes.output("controller")


def test_absurd_gains_are_refused_at_set_time_and_a_switch_failing_later_is_rolled_back(
    ros_processes: Any, plant: Any
) -> None:
    start_controller(ros_processes, controller="ii")
    plant.wait_for_controller()
    for k in (0, 1, 2):
        plant.answer(k)
    # beyond its bound: refused where it is set, with the bound and its reason; nothing stored
    (result,) = plant.set_parameters({"backstepping.c1": 1e300})
    assert not result.successful and "c1 must be <= 1e+06 (a rate above" in result.reason, result.reason
    assert plant.get_parameters(["backstepping.c1"]) == [200.0]

    # within every bound and fine on the last state (travel inside phi's dead band), but a tiny
    # m2 overflows phi once the travel leaves it: the trial passes, the switch fails on state 3
    results = plant.set_parameters({"controller": "backstepping", "backstepping.m2": 1e-80})
    assert all(r.successful for r in results), [r.reason for r in results]
    far = (0.004, 0.05, 0.2, 0.1, 2e5, 1e-4)  # 20 cm of travel: far outside the dead band
    command, status = plant.answer(3, x=far)
    u_ii, _ = reference("ii", [0, 1, 2, 3], catch_up=True, states={3: far})
    assert command.controller == status.controller == "ii"
    assert command.voltage == pytest.approx(u_ii, rel=1e-12, abs=0.0)  # the running law, undisturbed
    assert plant.get_parameters(["controller", "backstepping.m2"]) == ["ii", 1e-80]
    errors = [line for line in ros_processes.output("controller").splitlines() if "ERROR" in line]
    assert len(errors) == 1, errors
    assert "switch to controller=backstepping failed" in errors[0]
    assert status.law_errors == 0

    # now the last state is the far one: the same switch is refused at set time, with the reason
    (result,) = plant.set_parameters({"controller": "backstepping"})
    assert not result.successful and "backstepping with these gains" in result.reason, result.reason
    assert plant.get_parameters(["controller"]) == ["ii"]
    command, _ = plant.answer(4)
    assert command.controller == "ii"
    assert ros_processes.output("controller").count("now backstepping") == 0

    # with a sane m2 the switch is accepted and happens at the next state
    results = plant.set_parameters({"backstepping.m2": 0.005, "controller": "backstepping"})
    assert all(r.successful for r in results), [r.reason for r in results]
    command, status = plant.answer(5)
    assert command.controller == status.controller == "backstepping"
    assert math.isfinite(command.voltage)
    assert plant.get_parameters(["controller"]) == ["backstepping"]


def test_a_controller_cut_off_by_the_plant_publishes_nothing_more(ros_processes: Any, plant: Any) -> None:
    start_controller(ros_processes, controller="ii")
    plant.wait_for_controller()
    for k in (0, 1, 2):
        plant.answer(k)
    plant.send(3, cut_off=True)
    plant.spin_for(0.5)  # one at a time: the node reads the newest state (depth 1)
    plant.send(4, cut_off=True)
    plant.spin_for(0.5)
    assert 3 not in plant.commands and 4 not in plant.commands
    assert 3 not in plant.statuses and 4 not in plant.statuses
    errors = [line for line in ros_processes.output("controller").splitlines() if "ERROR" in line]
    assert len(errors) == 1 and "state 3: the plant has cut this controller off" in errors[0], errors
    plant.send(5)  # latched: a later state without the flag gets no answer either
    plant.spin_for(0.5)
    assert 5 not in plant.commands


def test_failing_law_is_counted_and_its_errors_rate_limited(ros_processes: Any, plant: Any) -> None:
    start_controller(ros_processes, controller="ii")
    plant.wait_for_controller()
    plant.answer(0)
    failing = 3 * LOG_FIRST
    bad = (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(1, failing + 1):
        command, status = plant.answer(k, x=bad)
        assert math.isnan(command.voltage)
        assert status.law_errors == k
    command, status = plant.answer(failing + 1)  # a good state: the law restarts from it
    assert math.isfinite(command.voltage)
    assert status.law_errors == failing
    errors = [line for line in ros_processes.output("controller").splitlines() if "law failure" in line]
    assert len(errors) == LOG_FIRST, errors
    assert f"law failure #{LOG_FIRST}:" in errors[-1] and "not finite" in errors[0]


def test_foreign_state_stops_the_node_without_an_answer(ros_processes: Any, plant: Any) -> None:
    process = start_controller(ros_processes, controller="ii", run_id="run-a")
    plant.wait_for_controller()
    command, status = plant.answer(0, run_id="run-a")
    assert command.run_id == status.run_id == "run-a"
    plant.send(1, run_id="run-b")
    plant.spin_until(lambda: process.poll() is not None, 20.0, "the controller to exit")
    assert process.returncode == FOREIGN_TRAFFIC_EXIT
    assert 1 not in plant.commands
    assert "foreign traffic" in ros_processes.output("controller")
    assert "run-b" in ros_processes.output("controller")


def test_no_state_subscription_until_the_readers_are_matched(ros_processes: Any, rclpy_context: Any) -> None:
    # The controller subscribes to /plant/state only once its command (and status) readers are
    # matched: a plant, which counts its state readers before step 0, then cannot start while a
    # recorder is still unmatched on the controller's topics.
    start_controller(ros_processes, controller="ii")
    plant = PlantStandIn(rclpy_context, subscribe_command=False)
    try:
        plant.spin_until(lambda: plant.status_sub.get_publisher_count() >= 1, 20.0, "the status publisher")
        plant.spin_for(2.0)  # discovery both ways
        assert plant.state_pub.get_subscription_count() == 0  # not yet: /controller/command has no reader
        plant.subscribe_command()
        plant.wait_for_controller()  # now it subscribes
        plant.send(0)
        plant.spin_until(lambda: 0 in plant.commands and 0 in plant.statuses, 20.0, "the answer to state 0")
        assert len(plant.commands[0]) == 1
        assert plant.commands[0][0].voltage == pytest.approx(reference("ii", [0], True)[0], rel=1e-12)
    finally:
        plant.close()


def test_startup_timeout_exits_3_with_one_line(ros_processes: Any) -> None:
    process = start_controller(ros_processes, startup_subscribers=1, startup_observers=0, startup_timeout=1.0)
    assert ros_processes.wait("controller", 30.0) == 3
    lines = [line for line in ros_processes.output("controller").splitlines() if "ERROR" in line]
    assert len(lines) == 1, lines
    assert "after 1 s: /controller/command has 0 of 1 subscribers" in lines[0]
    assert "Traceback" not in ros_processes.output("controller")
    assert process.returncode == 3


def test_taking_states_from_a_wait_set_still_answers_stamps_and_serves_parameters(
    ros_processes: Any, plant: Any
) -> None:
    # wait=set (the realtime preset): states come from the wait set, parameters from the executor
    settings = {"rate_hz": RATE_HZ, "startup_subscribers": 0, "startup_observers": 1, "controller": "ii"}
    ros_processes.start("controller", python_module(NODE, *ros_args(settings)),
                        env={"RIG_PROCESS_TUNING": "wait=set"})
    plant.wait_for_controller()
    for k in (0, 1, 2):
        command, _ = plant.answer(k)
        assert command.controller == "ii"
        assert 0 < command.state_taken_ns <= command.law_done_ns <= command.command_sent_ns
    results = plant.set_parameters({"controller": "backstepping"})
    assert all(r.successful for r in results), [r.reason for r in results]
    assert plant.get_parameters(["controller"]) == ["backstepping"]
    command, status = plant.answer(3)
    assert command.controller == status.controller == "backstepping"
    assert "wait=set" in ros_processes.output("controller")
