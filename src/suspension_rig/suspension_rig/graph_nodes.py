"""The rig graph's nodes: which processes a run starts, in what order, with which extra parameters,
and in what stages they are stopped.

The one definition the run plan (``run_plan.plan_run``) takes its nodes from, and so both ways of
starting the graph: the launcher (``launcher.run``, processes of its own) and the launch file
(``launch_plan`` -> ``rig.launch.py``, processes of ``ros2 launch``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

# the launcher spells a node's extra parameters as `-p name:=value` by the rig's one rule, which
# `rig record` and `rig play` use too (floats keep their point, strings are quoted: a host "::1"
# or a path of digits stays a string)
from rig_runtime.node_parameters import ros_arguments as ros_arguments
from suspension_bags.recorder_node_parameters import RECORDER_NODE as RECORDER_NODE
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE

NODE_MODULES = {
    ROAD_NODE: "road_profile.road_node",
    PLANT_NODE: "quarter_car_plant.plant_node",
    CONTROLLER_NODE: "suspension_controllers.controller_node",
}
RECORDER_MODULE = "suspension_bags.recorder_node"
VIEW_NODE = "view_node"  # the Foxglove live view: a passive observer
VIEW_MODULE = "suspension_view.view_node"

# the plant last: its startup wait finds the others already subscribing
START_ORDER = (ROAD_NODE, CONTROLLER_NODE, RECORDER_NODE, VIEW_NODE, PLANT_NODE)
# the recorder last: the nodes wait for its acknowledgements of their last messages before they
# exit, and it drains what DDS still holds only after its SIGINT
LAST_TO_STOP = (RECORDER_NODE,)
SIGINT_TIMEOUT = 8.0  # [s] for every node to stop after SIGINT (the recorder drains and writes)
SIGTERM_TIMEOUT = 3.0  # [s] after SIGTERM until SIGKILL


@dataclass(frozen=True)
class GraphNode:
    """One node process: ``python -m <module>`` or ``ros2 run <package> <executable>``, with the
    scenario's params file and ``parameters`` on top."""

    name: str
    module: str
    parameters: Mapping[str, Any] = field(default_factory=dict)

    @property
    def package(self) -> str:
        # every node module is <package>.<executable> with a console script <executable> = module:main
        return self.module.partition(".")[0]

    @property
    def executable(self) -> str:
        return self.module.partition(".")[2]


def graph_nodes(record_dir: str | Path | None = None,
                view_parameters: Mapping[str, Any] | None = None,
                controller: bool = True) -> tuple[GraphNode, ...]:
    """The run's nodes in start order: road, controller, plant; the recorder writing ``record_dir``
    (its bag stamped on sim time) when given; the live view with ``view_parameters`` when given.
    ``controller`` False: no controller node (an external one is the device under test)."""
    extra: dict[str, GraphNode] = {}
    if record_dir:
        extra[RECORDER_NODE] = GraphNode(RECORDER_NODE, RECORDER_MODULE,
                                         {"output": str(record_dir), "use_sim_time": True})
    if view_parameters is not None:
        extra[VIEW_NODE] = GraphNode(VIEW_NODE, VIEW_MODULE, dict(view_parameters))
    nodes = {**{name: GraphNode(name, module) for name, module in NODE_MODULES.items()}, **extra}
    if not controller:
        del nodes[CONTROLLER_NODE]
    return tuple(nodes[name] for name in START_ORDER if name in nodes)


def stop_stages(names: Sequence[str]) -> list[tuple[str, ...]]:
    """The stop order of ``names``: everything but the recorder, then the recorder (empty stages
    left out)."""
    first = tuple(n for n in names if n not in LAST_TO_STOP)
    last = tuple(n for n in names if n in LAST_TO_STOP)
    return [stage for stage in (first, last) if stage]
