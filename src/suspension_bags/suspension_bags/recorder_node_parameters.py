"""The recorder node's ROS parameters (pure table; the node, ``rig record`` and the docs use it)."""

from __future__ import annotations

from parameter_schema.spec import ParamSpec
from rig_runtime.rig_topics import (
    CONTROLLER_COMMAND,
    INTERNAL_TOPICS,
    PLANT_STATE,
    PLANT_TIMING,
    ROAD,
    SAMPLED_COPIES,
)
from suspension_bags.writer import DEFAULT_CHUNK_SIZE

RECORDER_NODE = "recorder"  # the node's ROS name
STAMP_SOURCES = ("auto", "header", "receipt")
COMPRESSIONS = ("zstd", "lz4", "none")  # what BagWriter accepts
# the recorder's side of the launcher protocol (its log's stdout lines)
EXIT_WRITE_ERROR = 7  # the bag could not be written (a full disk, a read-only destination, an I/O error)
WRITE_ERROR_MARK = "RIG write_error"  # + {"file": ..., "error": one line naming the file and the cause}
RECEIVED_MARK = "RIG received"  # + {topic: messages received so far}
# The plant counts a recorder as present (startup_observers) by its readers of /plant/timing and
# /clock, which only observers read. The recorder creates its /plant/timing reader only once it
# hears a publisher of each plant input it records (PLANT_INPUTS), so a plant cannot start while
# the recorder would still miss the first commands of a controller it has not matched yet (an
# external controller does not wait for the recorder as the rig's does). Nothing is lost by the
# wait: only the plant publishes /plant/timing, and it has not started.
PLANT_INPUTS = (ROAD, CONTROLLER_COMMAND)

RECORDER_NODE_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("output", "", "",
              "bag directory to create (it must not exist, or be empty); empty: rosbag2_YYYY_MM_DD-HH_MM_SS "
              "in the working directory, as ros2 bag record names it",
              read_only=True),
    ParamSpec("topics", (), "",
              "topics to record; empty: every discovered topic but those in exclude. The rig's topics are "
              "subscribed at once (their types are known), so a lockstep run that starts before discovery "
              "finished loses no first steps",
              array_of="str", read_only=True),
    ParamSpec("exclude", INTERNAL_TOPICS + tuple(SAMPLED_COPIES.values()), "",
              "left out of every-discovered-topic (ROS-internal topics, and the live view's sampled copies "
              f"of {PLANT_STATE} and {CONTROLLER_COMMAND}); a topic named in topics is recorded",
              array_of="str", read_only=True),
    ParamSpec("discovery_period", 0.5, "s", "wall time between looks for new topics",
              minimum=0.0, exclusive_minimum=True, maximum=3600.0, read_only=True),
    ParamSpec("flush_period", 0.5, "s",
              "the open chunk is closed (written to the file) at least this often: the most a SIGKILL or "
              "power cut can lose; 0 closes one per spin",
              minimum=0.0, maximum=3600.0, read_only=True),
    ParamSpec("chunk_size", DEFAULT_CHUNK_SIZE, "bytes",
              "a chunk also closes at this uncompressed size (below 1 KiB the chunk index would outweigh "
              "the messages)",
              minimum=1024, read_only=True),
    ParamSpec("compression", "zstd", "", "chunk compression", choices=COMPRESSIONS, read_only=True),
    ParamSpec("stamp_source", "auto", "",
              "log time of a stamped message: header = its header stamp, receipt = the clock at receipt, "
              "auto = header under use_sim_time (the bag's timeline is the simulation's), else receipt",
              choices=STAMP_SOURCES, read_only=True),
    ParamSpec("queue_depth", 20000, "messages",
              "subscription history per topic: how far the recorder may fall behind without losing a "
              "message (memory is used only while it is behind)",
              minimum=1, read_only=True),
    ParamSpec("input_match_timeout", 20.0, "s",
              f"the longest the recorder holds back its reader of {PLANT_TIMING} (by which a plant counts "
              f"it among its startup_observers) until it hears a publisher of "
              f"{' and '.join(PLANT_INPUTS)}; then it subscribes anyway and says so (a bag short of "
              "messages is then invalid by the completeness check); 0: no wait",
              minimum=0.0, maximum=3600.0, read_only=True),
    ParamSpec("status_period", 0.0, "s", "log the message counts this often; 0: never",
              minimum=0.0, read_only=True),
    ParamSpec("custom_data", (), "",
              "key=value entries for metadata.yaml's custom_data (the values stay text)",
              array_of="str", read_only=True),
)
