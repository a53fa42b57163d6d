"""The player node's ROS parameters (pure table; the node, ``rig play`` and the docs use it)."""

from __future__ import annotations

from parameter_schema.spec import ParamSpec
from rig_runtime.common_parameters import run_id
from rig_runtime.rig_topics import CLOCK, PLANT_STATE, ROAD

PLAYER_NODE = "player"  # the node's ROS name

PLAYER_NODE_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("bag", "", "", "bag directory or .mcap file to play (required)", read_only=True),
    ParamSpec("rate", 1.0, "1", "playback speed factor: a message logged at log_time goes out "
              "(log_time - bag_start - start_offset) / rate after the start",
              minimum=0.0, exclusive_minimum=True, read_only=True),
    ParamSpec("loop", False, "", "start again at the end", read_only=True),
    ParamSpec("start_offset", 0.0, "s", "skip this much of the bag's beginning (not past its end)",
              minimum=0.0, read_only=True),
    ParamSpec("topics", (), "", "topics to play; empty: all (a topic the bag lacks is an error)",
              array_of="str", read_only=True),
    ParamSpec("remap", (), "", "/from:=/to entries: publish a bag topic under another name",
              array_of="str", read_only=True),
    ParamSpec("clock", False, "",
              f"publish {CLOCK} with the bag's time (the bag's own {CLOCK} is then not played)",
              read_only=True),
    ParamSpec("clock_rate", 0.0, "Hz",
              f"with clock: {CLOCK} ticks per wall second; 0: one tick before every message with a new time",
              minimum=0.0, read_only=True),
    ParamSpec("wait_for_subscribers", 0, "1",
              "before the first message, wait until every played topic has this many matched subscribers "
              f"(a message sent before a reader matched is lost to it); road_from_bag: at least 1 on {ROAD} "
              "(the plant), without a time limit",
              minimum=0, maximum=100, read_only=True),
    ParamSpec("wait_timeout", 30.0, "s", "playback: how long to wait for them before giving up (exit 2)",
              minimum=0.0, exclusive_minimum=True, read_only=True),
    ParamSpec("start_delay", 0.5, "s", "playback: wall time between the subscribers matching and the first "
              "message, for their other endpoints to finish discovery",
              minimum=0.0, maximum=3600.0, read_only=True),
    ParamSpec("road_from_bag", False, "",
              f"road replay instead of playback: act as the rig's road node and answer every {PLANT_STATE} "
              "with the bag's recorded road at that state's stamp (same step and stamp)",
              read_only=True),
    ParamSpec("road_topic", ROAD, "", "road_from_bag: the bag's topic of RoadSample messages",
              read_only=True),
    run_id("road_from_bag: the run this node belongs to, as road_node's: states of another run are "
           "foreign traffic (exit 5); empty: follow the first run heard from"),
)
