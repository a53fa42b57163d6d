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

from rig_runtime.rig_topics import PLANT_STATE  # the plant is the node publishing it

_VALUE_FIELDS = {
    ParameterType.PARAMETER_BOOL: "bool_value",
    ParameterType.PARAMETER_INTEGER: "integer_value",
    ParameterType.PARAMETER_DOUBLE: "double_value",
    ParameterType.PARAMETER_STRING: "string_value",
}


class PeerNotFound(RuntimeError):
    """The plant did not appear, or did not answer, within the time given (one line)."""


def plant_parameters(node: Node, executor: Any, names: Sequence[str],
                     timeout: float) -> tuple[str, dict[str, Any]]:
    """(the plant's name, its ``names``): the first node publishing /plant/state that has them all.
    ``PeerNotFound`` when every publisher was asked and none has them (a checker or a player, not
    a plant_node), or none appeared within ``timeout``."""
    give_up = time.monotonic() + timeout
    asked: set[str] = set()
    while True:
        publishers = set()
        for info in node.get_publishers_info_by_topic(PLANT_STATE):
            if info.node_name == node.get_name() or info.node_name.startswith("_NODE_NAME_UNKNOWN"):
                continue  # itself, or a node whose name discovery has not brought yet
            name = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            publishers.add(name)
            if name in asked:
                continue
            asked.add(name)
            values = fetch_parameters(node, executor, name, names, max(0.1, give_up - time.monotonic()))
            if set(names) <= set(values):
                return name, values
        if (publishers and publishers <= asked) or time.monotonic() > give_up:
            others = f" ({', '.join(sorted(asked))} has not)" if asked else ""
            raise PeerNotFound(f"no node publishing {PLANT_STATE} has the parameters "
                               f"{', '.join(names)}{others}: is plant_node running on this ROS_DOMAIN_ID?")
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
