"""Markdown parameter tables generated from the nodes' ``ParamSpec`` tables (the one source).

``rig graph params`` prints them; docs/parameters.md is this module's output for every node with
every parameter (``./rig graph params --all --write docs/parameters.md``), and a test fails when
the file drifts from the tables or a `node.parameter` named in the docs does not exist (the README
and docs/nodes.md describe none by hand: they link here).
"""

from __future__ import annotations

from typing import Iterable

from rig_runtime.node_parameters import ParamSpec, spec_table
from suspension_bags.player_node_parameters import PLAYER_NODE, PLAYER_NODE_PARAMETERS
from suspension_bags.recorder_node_parameters import RECORDER_NODE, RECORDER_NODE_PARAMETERS

# the bag nodes: not configured by scenarios, documented with the graph's nodes
BAG_NODES: dict[str, tuple[ParamSpec, ...]] = {
    RECORDER_NODE: RECORDER_NODE_PARAMETERS,
    PLAYER_NODE: PLAYER_NODE_PARAMETERS,
}

GENERATED_NOTE = ("<!-- Generated from the nodes' ParamSpec tables by "
                  "`./rig graph params --all --write docs/parameters.md`; do not edit. -->")


def _hidden_namespaces(node: str) -> set[str]:
    """Long per-law / per-profile / model tables are summarised unless every row is asked for."""
    from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE

    if node == PLANT_NODE:
        return {"model"}
    if node == CONTROLLER_NODE:
        from suspension_controllers.registry import CONTROLLERS

        return {"nominal", *CONTROLLERS}
    if node == ROAD_NODE:
        from road_profile.registry import PROFILES

        return set(PROFILES)
    return set()


def reference_nodes() -> tuple[str, ...]:
    """Every node docs/parameters.md holds: the scenario's, then the bag nodes."""
    from suspension_rig.scenario import NODES

    return (*NODES, *BAG_NODES)


def node_table(node: str, gain_set: str = "paper", every_row: bool = False) -> str:
    """One node's table: parameter, default, unit, description (with range or choices)."""
    from suspension_rig.scenario import node_specs

    specs = spec_table(BAG_NODES[node]) if node in BAG_NODES else node_specs(node, gain_set)
    hidden = set() if every_row else _hidden_namespaces(node)
    lines = [f"## {node}", "", "| parameter | default | unit | description |", "| --- | --- | --- | --- |"]
    for spec in specs.values():
        if spec.name.split(".", 1)[0] in hidden:
            continue
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        text = spec.describe(with_unit=False).replace("|", "/")
        if spec.read_only:
            text += " (read-only)"
        lines.append(f"| `{spec.name}` | {default} | {spec.unit} | {text} |")
    return "\n".join(lines) + "\n"


def parameter_reference(nodes: Iterable[str], gain_set: str = "paper") -> str:
    """docs/parameters.md: every parameter of every node."""
    tables = "\n".join(node_table(n, gain_set, every_row=True) for n in nodes)
    return (f"# Node parameters (reference)\n\n{GENERATED_NOTE}\n\nEvery ROS parameter of the rig's "
            f"nodes, from the tables the nodes declare them from (gain defaults: the `{gain_set}` "
            "gain set). The prose around them, and what they mean together, is docs/nodes.md.\n\n"
            + tables)
