"""Processes from outside the rig, for `rig faults`: a second commander and a parameter client.

Each is its own process on the run's domain, as an outsider's would be (nothing shared with the
rig but DDS). It prints one ``PROBE {json}`` line to stdout with what it did.

- ``commander``: joins as a node named ``intruder`` that only listens (a passive observer, which a
  launcher's domain probe allows), reads the run's ``run_id`` and newest step from /plant/state, and
  on a line ``go`` on stdin starts publishing on ``--topic`` (/controller/command: ValveCommand with
  ``controller`` "evil" answering the newest state; /road: RoadSample for it), cycling through
  ``--values`` every ``--period`` seconds, until stdin closes or SIGTERM.
- ``set-parameters``: calls ``NODE/set_parameters`` once per ``name=value`` (as ``ros2 param set``
  does), then ``get_parameters``, and reports every answer (successful, reason, value after).

Run: ``python -m suspension_rig.fault_probes commander --topic /controller/command`` or
``python -m suspension_rig.fault_probes set-parameters /controller_node ii.p1=1e308``.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import sys
import time
from typing import Any, Sequence

from rig_runtime.rig_topics import CONTROLLER_COMMAND, PLANT_STATE, ROAD

SERVICE_TIMEOUT = 20.0  # [s] for the node's parameter services to appear
CALL_TIMEOUT = 30.0  # [s] for one answer (a node answers once it spins, after its set-up)


def _parse_value(text: str) -> Any:
    try:
        return float(text)
    except ValueError:
        return text


def _stdin_line() -> str | None:
    """A line from stdin if one is ready, "" if none yet, None at end of file."""
    ready, _w, _x = select.select([sys.stdin], [], [], 0.0)
    if not ready:
        return ""
    line = sys.stdin.readline()
    return None if line == "" else line.strip()


def run_commander(topic: str, values: Sequence[float], period: float, max_seconds: float) -> dict[str, Any]:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from rig_runtime.ros_environment import default_rig_dds
    from rig_runtime.ros_runtime import rig_qos
    from suspension_interfaces.msg import PlantState, RoadSample, ValveCommand

    default_rig_dds()
    rclpy.init()
    node = rclpy.create_node("intruder")
    seen: dict[str, Any] = {"run_id": "", "step": -1}

    def on_state(msg: PlantState) -> None:
        seen["run_id"] = msg.run_id
        seen["step"] = max(seen["step"], int(msg.step))

    node.create_subscription(PlantState, PLANT_STATE, on_state,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_a: stop.update(now=True))
    report: dict[str, Any] = {"topic": topic, "sent": 0, "run_id": "", "first_step": None, "last_step": None}
    publisher: Any = None
    give_up = time.monotonic() + max_seconds
    next_send = time.monotonic()
    try:
        while not stop["now"] and time.monotonic() < give_up:
            rclpy.spin_once(node, timeout_sec=min(period, 0.01))
            line = _stdin_line()
            if line is None:
                break
            if line == "go" and publisher is None:
                msg_type = ValveCommand if topic == CONTROLLER_COMMAND else RoadSample
                publisher = node.create_publisher(msg_type, topic, rig_qos())
            if publisher is None or not seen["run_id"] or time.monotonic() < next_send:
                continue
            next_send = time.monotonic() + period
            value = float(values[report["sent"] % len(values)])
            if topic == CONTROLLER_COMMAND:
                msg = ValveCommand(run_id=seen["run_id"], state_step=max(0, seen["step"]), voltage=value,
                                   controller="evil")
            else:
                msg = RoadSample(run_id=seen["run_id"], step=max(0, seen["step"]), height=value,
                                 height_rate=0.0)
            publisher.publish(msg)
            report["sent"] += 1
            report["run_id"] = seen["run_id"]
            report["first_step"] = seen["step"] if report["first_step"] is None else report["first_step"]
            report["last_step"] = seen["step"]
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return report


def run_set_parameters(node_name: str, assignments: Sequence[str]) -> dict[str, Any]:
    import rclpy
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.parameter import Parameter

    from rig_runtime.ros_environment import default_rig_dds

    default_rig_dds()
    rclpy.init()
    node = rclpy.create_node("parameter_probe")
    results: list[dict[str, Any]] = []
    report: dict[str, Any] = {"node": node_name, "results": results, "error": ""}
    try:
        set_client = node.create_client(SetParameters, f"{node_name}/set_parameters")
        get_client = node.create_client(GetParameters, f"{node_name}/get_parameters")
        if not (set_client.wait_for_service(timeout_sec=SERVICE_TIMEOUT)
                and get_client.wait_for_service(timeout_sec=SERVICE_TIMEOUT)):
            report["error"] = f"{node_name}'s parameter services did not appear within {SERVICE_TIMEOUT:g} s"
            return report

        def call(client: Any, request: Any) -> Any:
            future = client.call_async(request)
            rclpy.spin_until_future_complete(node, future, timeout_sec=CALL_TIMEOUT)
            if not future.done():
                raise TimeoutError(f"no answer from {node_name} within {CALL_TIMEOUT:g} s")
            return future.result()

        for assignment in assignments:
            name, _eq, text = assignment.partition("=")
            value = _parse_value(text)
            request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
            answer = call(set_client, request).results[0]
            got = call(get_client, GetParameters.Request(names=[name])).values[0]
            after = Parameter.from_parameter_msg(ParameterMsg(name=name, value=got)).value
            results.append({"name": name, "value": value, "successful": bool(answer.successful),
                            "reason": answer.reason, "after": after})
    except TimeoutError as exc:
        report["error"] = str(exc)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return report


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="fault_probes", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="probe", required=True)
    commander = sub.add_parser("commander", help="a second publisher on a rig input, on 'go'")
    commander.add_argument("--topic", default=CONTROLLER_COMMAND, choices=(CONTROLLER_COMMAND, ROAD))
    commander.add_argument("--values", default="1e30,-1e30,1e308,-5",
                           help="comma-separated values sent in turn [V] or [m]")
    commander.add_argument("--period", type=float, default=0.0005, help="[s] between messages")
    commander.add_argument("--max-seconds", type=float, default=60.0, help="[s] at most, then exit")
    setter = sub.add_parser("set-parameters", help="set parameters one by one, report the answers")
    setter.add_argument("node", help="the node's name, e.g. /controller_node")
    setter.add_argument("assignments", nargs="+", help="name=value")
    args = parser.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.probe == "commander":
        values = [float(v) for v in args.values.split(",")]
        report = run_commander(args.topic, values, args.period, args.max_seconds)
    else:
        report = run_set_parameters(args.node, args.assignments)
    print("PROBE " + json.dumps(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
