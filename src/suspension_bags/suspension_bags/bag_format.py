"""rosbag2 bags in MCAP storage, written and read exactly the way rosbag2 (Jazzy) does.

A bag is a directory holding ``metadata.yaml`` (rosbag2 metadata version 9) and one ``.mcap``
file. Inside the MCAP file (profile ``ros2``):

- one schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data = the ``.msg``
  text followed by every dependency depth first, each once, after a line of 80 ``=`` and a line
  ``MSG: <type as written in the field>`` (rosbag2's ``LocalMessageDefinitionSource``);
- one channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles`` (the
  yaml-cpp dump of the publishers' QoS, version 9 spelling) and ``topic_type_hash``;
- messages in zstd-compressed chunks with message indexes, a summary section and a ``rosbag2``
  metadata record (``serialized_metadata``), as the rosbag2 MCAP storage plugin writes them.

Every completed chunk is written to the operating system at once, so a writer killed with
SIGKILL leaves a file whose complete chunks ``repair_bag`` recovers. No rclpy here: messages are
CDR bytes, decoded (when needed) from the schema text stored in the bag itself.

This module is the stable import for users (scripts, notebooks, ``docs/bags.md``): it re-exports
the public names of the modules that implement the format, one concept each (rosbag2 and rosbags
split it the same way): ``definitions`` (schema text, type hashes, header stamps), ``qos``
(offered QoS profiles), ``metadata`` (metadata.yaml and custom_data), ``writer`` (``BagWriter``),
``reader`` (``BagReader``, ``find_mcap_file``), ``repair`` (scan and repair), ``fingerprint``
(deterministic content), with ``errors``, ``yaml_style`` and ``mcap_records`` under them. The
rig's own code imports the defining modules, so a module's imports show which concept it uses.
"""

from __future__ import annotations

from suspension_bags.definitions import (
    DEFINITION_SEPARATOR,
    SCHEMA_ENCODING,
    definition_starts_with_stamp,
    header_stamp_ns,
    message_definition,
    message_dependencies,
    share_directories,
    split_type_name,
    type_description_hash,
)
from suspension_bags.errors import (
    BagFormatError,
    BagWriteError,
)
from suspension_bags.fingerprint import (
    VOLATILE_CUSTOM_DATA,
    VOLATILE_FIELDS,
    VOLATILE_TOPICS,
    ContentFingerprint,
    content_difference,
    content_fingerprint,
    fingerprint_difference,
    parse_schema_fields,
    same_deterministic_content,
)
from suspension_bags.mcap_records import (
    MCAP_MAGIC,
)
from suspension_bags.metadata import (
    METADATA_FILE,
    METADATA_VERSION,
    REPAIRED_KEY,
    SERIALIZATION_FORMAT,
    STORAGE_IDENTIFIER,
    VERDICT_KEY,
    VERDICT_REASONS_KEY,
    TopicInfo,
    annotate_bag,
    bag_metadata,
    load_metadata,
    metadata_yaml_text,
    parse_custom_data,
    read_custom_data,
    serialized_custom_data,
    serialized_metadata_text,
    write_metadata_yaml,
)
from suspension_bags.qos import (
    INFINITE_DURATION_NS,
    QosProfile,
    parse_qos_profiles,
    qos_profiles_yaml,
)
from suspension_bags.reader import (
    BagMessage,
    BagReader,
    BagTopic,
    find_mcap_file,
)
from suspension_bags.repair import (
    McapScan,
    RepairReport,
    lost_data_text,
    mark_lost_data,
    repair_bag,
    scan_mcap,
    scan_records,
)
from suspension_bags.writer import (
    DEFAULT_CHUNK_SIZE,
    MCAP_PROFILE,
    BagWriter,
    default_bag_name,
)

__all__ = [
    "BagFormatError",
    "BagWriteError",
    "BagMessage",
    "BagReader",
    "BagTopic",
    "BagWriter",
    "ContentFingerprint",
    "DEFAULT_CHUNK_SIZE",
    "DEFINITION_SEPARATOR",
    "INFINITE_DURATION_NS",
    "MCAP_MAGIC",
    "MCAP_PROFILE",
    "METADATA_FILE",
    "METADATA_VERSION",
    "McapScan",
    "QosProfile",
    "REPAIRED_KEY",
    "RepairReport",
    "SCHEMA_ENCODING",
    "SERIALIZATION_FORMAT",
    "STORAGE_IDENTIFIER",
    "TopicInfo",
    "VERDICT_KEY",
    "VERDICT_REASONS_KEY",
    "VOLATILE_CUSTOM_DATA",
    "VOLATILE_FIELDS",
    "VOLATILE_TOPICS",
    "annotate_bag",
    "bag_metadata",
    "content_difference",
    "content_fingerprint",
    "default_bag_name",
    "definition_starts_with_stamp",
    "find_mcap_file",
    "fingerprint_difference",
    "header_stamp_ns",
    "load_metadata",
    "lost_data_text",
    "mark_lost_data",
    "message_definition",
    "message_dependencies",
    "metadata_yaml_text",
    "parse_custom_data",
    "parse_qos_profiles",
    "parse_schema_fields",
    "qos_profiles_yaml",
    "read_custom_data",
    "repair_bag",
    "same_deterministic_content",
    "scan_mcap",
    "scan_records",
    "serialized_custom_data",
    "serialized_metadata_text",
    "share_directories",
    "split_type_name",
    "type_description_hash",
    "write_metadata_yaml",
]
