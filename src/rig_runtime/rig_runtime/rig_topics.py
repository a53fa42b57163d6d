"""The rig's topics and their message types (docs/architecture.md, "Topics")."""

from __future__ import annotations

ROAD = "/road"
PLANT_STATE = "/plant/state"
PLANT_TIMING = "/plant/timing"
CLOCK = "/clock"
CONTROLLER_COMMAND = "/controller/command"
CONTROLLER_STATUS = "/controller/status"
RUN_VERDICT = "/rig/verdict"  # once per run, transient local (plant_node.VERDICT_TOPIC)

RIG_TOPIC_TYPES: dict[str, str] = {
    ROAD: "suspension_interfaces/msg/RoadSample",
    PLANT_STATE: "suspension_interfaces/msg/PlantState",
    PLANT_TIMING: "suspension_interfaces/msg/RigTiming",
    CLOCK: "rosgraph_msgs/msg/Clock",
    CONTROLLER_COMMAND: "suspension_interfaces/msg/ValveCommand",
    CONTROLLER_STATUS: "suspension_interfaces/msg/ControllerStatus",
    RUN_VERDICT: "suspension_interfaces/msg/RunVerdict",
}

# ROS-internal topics a recorder of "everything" leaves out unless asked for by name.
INTERNAL_TOPICS = ("/rosout", "/parameter_events")
