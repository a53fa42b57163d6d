"""Ask the plant for the parameters a node shares with it (``shared_parameters``), at start-up.

The plant is the node publishing /plant/state (found in the graph, so no node needs the plant's
name); its values come from its standard parameter service (``get_parameters``), which it answers
while it waits for its peers before step 0.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.node import Node

from rig_runtime.shared_parameters import PLANT_STATE_TOPIC

_VALUE_FIELDS = {
    ParameterType.PARAMETER_BOOL: "bool_value",
    ParameterType.PARAMETER_INTEGER: "integer_value",
    ParameterType.PARAMETER_DOUBLE: "double_value",
    ParameterType.PARAMETER_STRING: "string_value",
}


class PeerNotFound(RuntimeError):
    """The plant did not appear, or did not answer, within the time given (one line)."""


def find_plant(node: Node, executor: Any, timeout: float) -> str:
    """The fully qualified name of the node publishing /plant/state (waits up to ``timeout``)."""
    give_up = time.monotonic() + timeout
    while True:
        infos = [i for i in node.get_publishers_info_by_topic(PLANT_STATE_TOPIC)
                 if i.node_name != node.get_name()]
        if infos:
            info = infos[0]
            return f"{info.node_namespace.rstrip('/')}/{info.node_name}"
        if time.monotonic() > give_up:
            raise PeerNotFound(f"no node publishes {PLANT_STATE_TOPIC} after {timeout:g} s: is plant_node "
                               f"running on this ROS_DOMAIN_ID?")
        executor.spin_once(timeout_sec=0.05)


def fetch_parameters(node: Node, executor: Any, peer: str, names: Sequence[str],
                     timeout: float) -> dict[str, Any]:
    """``names`` of node ``peer`` (its get_parameters service); a name it does not have is left out."""
    client = node.create_client(GetParameters, f"{peer}/get_parameters")
    try:
        give_up = time.monotonic() + timeout
        while not client.service_is_ready():
            if time.monotonic() > give_up:
                raise PeerNotFound(f"{peer} did not offer its parameter service within {timeout:g} s")
            executor.spin_once(timeout_sec=0.05)
        future = client.call_async(GetParameters.Request(names=list(names)))
        while not future.done():
            if time.monotonic() > give_up:
                raise PeerNotFound(f"{peer} did not answer for its parameters {', '.join(names)} "
                                   f"within {timeout:g} s")
            executor.spin_once(timeout_sec=0.05)
        values: dict[str, Any] = {}
        for name, value in zip(names, future.result().values):
            field = _VALUE_FIELDS.get(value.type)
            if field is not None:
                values[name] = getattr(value, field)
        return values
    finally:
        node.destroy_client(client)
