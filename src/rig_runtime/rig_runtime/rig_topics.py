"""The rig's topics and their message types (docs/architecture.md, "Topics")."""

from __future__ import annotations

ROAD = "/road"
PLANT_STATE = "/plant/state"
PLANT_TIMING = "/plant/timing"
CLOCK = "/clock"
CONTROLLER_COMMAND = "/controller/command"
CONTROLLER_STATUS = "/controller/status"
RUN_VERDICT = "/rig/verdict"  # once per run, transient local (the plant publishes it)

RIG_TOPIC_TYPES: dict[str, str] = {
    ROAD: "suspension_interfaces/msg/RoadSample",
    PLANT_STATE: "suspension_interfaces/msg/PlantState",
    PLANT_TIMING: "suspension_interfaces/msg/RigTiming",
    CLOCK: "rosgraph_msgs/msg/Clock",
    CONTROLLER_COMMAND: "suspension_interfaces/msg/ValveCommand",
    CONTROLLER_STATUS: "suspension_interfaces/msg/ControllerStatus",
    RUN_VERDICT: "suspension_interfaces/msg/RunVerdict",
}

# 100 Hz (sim time) samples of the two per-step loop topics, for the live view: the plant and the
# controller publish the first message of each 10 ms cell there, and only while it has a reader
# (rig_runtime.reader_sampling.GridCell), so a viewer costs the loop one publish in ten steps and
# the view process reads 200 messages per second instead of 2000. Copies, not data: a recorder of
# "everything" leaves them out (recorder_node's exclude).
PLANT_STATE_SAMPLED = "/plant/state/sampled"
CONTROLLER_COMMAND_SAMPLED = "/controller/command/sampled"
SAMPLED_COPIES: dict[str, str] = {PLANT_STATE: PLANT_STATE_SAMPLED,
                                   CONTROLLER_COMMAND: CONTROLLER_COMMAND_SAMPLED}

# ROS-internal topics a recorder of "everything" leaves out unless asked for by name.
INTERNAL_TOPICS = ("/rosout", "/parameter_events")
