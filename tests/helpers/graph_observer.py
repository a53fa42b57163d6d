"""A lockstep rig graph run in a background thread with an observer node in the test process
(tests/integration/test_graph.py and test_plant_kernel.py)."""

from __future__ import annotations

import re
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("suspension_interfaces.msg")

from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from quarter_car_plant.parameters import PlantParameters  # noqa: E402
from quarter_car_plant.servovalve import COMMAND_LIMIT  # noqa: E402
from rig_runtime.ros_runtime import rig_qos  # noqa: E402
from road_profile.registry import make_profile  # noqa: E402
from suspension_controllers.registry import make_controller  # noqa: E402
from suspension_interfaces.msg import ControllerStatus, PlantState, RigTiming  # noqa: E402
from suspension_rig.launcher import GraphRunResult, run_scenario  # noqa: E402
from suspension_sim.simulator import simulate  # noqa: E402

RATE_HZ = 2000.0
DURATION = 0.2  # [s] sim time: the bump below is over by then
PARAMETER_TEST_DURATION = 0.5  # [s] room for parameter service calls while the graph runs
BUMP = {"amplitude": 0.04, "start": 0.02, "duration": 0.1}
WIDE_COMMAND_LIMIT = 1000.0  # [V] an amplifier that does not saturate at the laws' 2 kHz commands
STATE_FIELDS = ("body_position", "body_velocity", "wheel_position", "wheel_velocity", "load_pressure",
                "spool_position")


def graph_overrides(**extra: Any) -> dict[str, Any]:
    """A short run with an early bump; the observer is the third subscriber the plant waits for."""
    overrides: dict[str, Any] = {
        "rate_hz": RATE_HZ,
        "duration": DURATION,
        "plant_node.substeps": 10,
        "plant_node.startup_subscribers": 3,
        "plant_node.startup_observers": 1,
        # the observer matches /controller/status before it subscribes to the plant, but only from its
        # side: the controller publishes status only once it sees the reader too, so settle a little
        # (without it the controller sometimes skipped the first ~100 statuses under load)
        "plant_node.startup_settle": 0.5,
        # and the controller answers no state before it has matched the observer's status reader
        # (it reads no commands: the plant is the one reader /controller/command must have)
        "controller_node.startup_subscribers": 0,
        "controller_node.startup_observers": 1,
        # the test bump is four times as steep as the paper's: every law passes the 8 cm travel limit
        # by 0.2-4 mm (offline too); these tests are about the graph, not about that
        "plant_node.verdict.allow_limit_exceeded": True,
        **{f"road_node.bump.{k}": v for k, v in BUMP.items()},
    }
    overrides.update(extra)
    return overrides


class Observer:
    """Collects /plant/state, /plant/timing and /controller/status; calls parameter services.

    The plant starts stepping once the observer subscribes (it is the third subscriber the plant
    waits for), so a test that changes parameters first waits for the controller's services and
    subscribes after: the run cannot be over before the first call can be made.
    """

    def __init__(self, context: Any) -> None:
        self.node = rclpy.create_node("graph_test_observer", context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.states: dict[int, PlantState] = {}
        self.statuses: dict[int, ControllerStatus] = {}
        self.timings: dict[int, RigTiming] = {}
        self.set_client = self.node.create_client(SetParameters, "/controller_node/set_parameters")
        self.get_client = self.node.create_client(GetParameters, "/controller_node/get_parameters")

    def subscribe(self, timeout: float = 60.0) -> None:
        qos = rig_qos(depth=5000)
        status = self.node.create_subscription(
            ControllerStatus, "/controller/status", lambda m: self.statuses.__setitem__(m.state_step, m), qos
        )
        # the plant does not wait for this one: match it before the plant's topics release the run
        self.spin_until(lambda: status.get_publisher_count() > 0, timeout, "the controller's status")
        for msg_type, topic, store in (
            (PlantState, "/plant/state", self.states),
            (RigTiming, "/plant/timing", self.timings),
        ):
            self.node.create_subscription(msg_type, topic, lambda m, d=store: d.setdefault(m.step, m), qos)
        self.node.create_subscription(Clock, "/clock", lambda _m: None, qos)

    def wait_for_parameter_services(self, timeout: float = 60.0) -> None:
        for client in (self.set_client, self.get_client):
            self.spin_until(client.service_is_ready, timeout, f"service {client.srv_name}")

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)

    def _call(self, client: Any, request: Any, timeout: float = 10.0) -> Any:
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f"the answer of {client.srv_name}")
        return future.result()

    def set_parameters(self, values: dict[str, Any]) -> list[Any]:
        request = SetParameters.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return list(self._call(self.set_client, request).results)

    def get_parameters(self, names: list[str]) -> list[Any]:
        values = self._call(self.get_client, GetParameters.Request(names=names)).values
        return [
            Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value for n, v in zip(names, values)
        ]

    def state_array(self) -> np.ndarray:
        steps = sorted(self.states)
        assert steps == list(range(len(steps))), f"missing states: got {len(steps)} of 0..{steps[-1]}"
        return np.array([[getattr(self.states[k], f) for f in STATE_FIELDS] for k in steps])

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


class GraphThread(threading.Thread):
    """run_scenario in the background, so the test thread can spin the observer meanwhile."""

    def __init__(self, domain_id: int, log_dir: Path, overrides: dict[str, Any],
                 scenario: str = "paper_case1_nominal", process_tuning: Any = None) -> None:
        super().__init__(daemon=True)
        self.kwargs = {"domain_id": domain_id, "log_dir": log_dir, "overrides": overrides,
                       "process_tuning": process_tuning}
        self.scenario = scenario
        self.duration = float(overrides.get("duration", DURATION))
        self.messages: list[str] = []
        self.result: GraphRunResult | None = None
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            self.result = run_scenario(self.scenario, progress=self.messages.append, **self.kwargs)
        except BaseException as exc:  # handed to the test thread
            self.error = exc

    def pid_of(self, node: str) -> int:
        for message in self.messages:
            match = re.fullmatch(rf"started {node} \(pid (\d+)\)", message)
            if match:
                return int(match.group(1))
        raise AssertionError(f"{node} was not started: {self.messages}")


def run_observed(
    context: Any, domain_id: int, tmp_path: Path, overrides: dict[str, Any],
    during: Callable[[Observer, GraphThread], None] | None = None, process_tuning: Any = None,
) -> tuple[Observer, GraphThread]:
    observer = Observer(context)
    graph = GraphThread(domain_id, tmp_path / "logs", overrides, process_tuning=process_tuning)
    graph.start()
    try:
        if during is not None:
            observer.wait_for_parameter_services()
        observer.subscribe()
        if during is not None:
            during(observer, graph)
        observer.spin_until(lambda: not graph.is_alive(), 120.0, "the graph run to end")
        # the last messages may still be in flight when the plant exits
        last = round(graph.duration * RATE_HZ)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and not (last in observer.states and last - 1 in observer.statuses):
            observer.executor.spin_once(timeout_sec=0.05)
    except BaseException:
        graph.join(timeout=60)
        observer.close()
        raise
    return observer, graph


def offline(
    controller: str, alpha_scale: float = 1.0, theta_hat_scale: float | None = None,
    duration: float = DURATION, command_limit: float = COMMAND_LIMIT,
) -> Any:
    nominal = PlantParameters()
    law = make_controller(controller, nominal, "paper")
    theta0 = theta_hat_scale * nominal.theta if theta_hat_scale is not None else None
    return simulate(law, make_profile("bump", **BUMP), plant_alpha_scale=alpha_scale, theta_hat0=theta0,
                    rate_hz=RATE_HZ, duration=duration, substeps=10, command_limit=command_limit)
