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

The code lives in one module per concept (``errors``, ``definitions``, ``qos``, ``yaml_style``,
``metadata``, ``writer``, ``reader``, ``mcap_records``, ``repair``, ``fingerprint``); this module
re-exports every name it held before the split, so existing imports keep working.
"""

from __future__ import annotations

from suspension_bags.definitions import (  # noqa: F401
    _MSG_FIELD_TYPE,
    _PRIMITIVE_TYPES,
    _ROS_NAME,
    _STAMP_FIRST_FIELDS,
    _TYPE_NAME,
    DEFINITION_SEPARATOR,
    SCHEMA_ENCODING,
    _interface_file,
    _load_installed_msg,
    definition_starts_with_stamp,
    header_stamp_ns,
    message_definition,
    message_dependencies,
    share_directories,
    split_type_name,
    type_description_hash,
)
from suspension_bags.errors import (  # noqa: F401
    BagFormatError,
    _one_line,
    _repair_hint,
)
from suspension_bags.fingerprint import (  # noqa: F401
    _CDR_SIZES,
    VOLATILE_CUSTOM_DATA,
    VOLATILE_FIELDS,
    VOLATILE_TOPICS,
    ContentFingerprint,
    _canonical_type,
    _CdrField,
    _CdrWalker,
    _raw_messages,
    _skip_strings,
    content_difference,
    content_fingerprint,
    fingerprint_difference,
    parse_schema_fields,
    same_deterministic_content,
)
from suspension_bags.mcap_records import (  # noqa: F401
    _CHUNK_FIXED,
    _MCAP_DAMAGE,
    MCAP_MAGIC,
    _chunk_record_end,
    _stream_of,
    _ZstdError,
)
from suspension_bags.metadata import (  # noqa: F401
    METADATA_FILE,
    METADATA_VERSION,
    SERIALIZATION_FORMAT,
    STORAGE_IDENTIFIER,
    TopicInfo,
    annotate_bag,
    bag_metadata,
    load_metadata,
    metadata_yaml_text,
    parse_custom_data,
    read_custom_data,
    write_metadata_yaml,
)
from suspension_bags.qos import (  # noqa: F401
    _DURABILITY,
    _HISTORY,
    _LIVELINESS,
    _QOS_POLICIES,
    _RELIABILITY,
    INFINITE_DURATION_NS,
    QosProfile,
    _duration_dict,
    _duration_ns,
    parse_qos_profiles,
    qos_profiles_yaml,
)
from suspension_bags.reader import (  # noqa: F401
    BagMessage,
    BagReader,
    BagTopic,
    find_mcap_file,
)
from suspension_bags.repair import (  # noqa: F401
    _DATA_END_RECORD,
    _KNOWN_OPCODES,
    McapScan,
    RepairReport,
    _keep_record,
    _next_good_chunk,
    _read_chunk,
    _repair_target,
    _surviving_custom_data,
    _topic_infos,
    repair_bag,
    scan_mcap,
    scan_records,
)
from suspension_bags.writer import (  # noqa: F401
    DEFAULT_CHUNK_SIZE,
    MCAP_PROFILE,
    BagWriter,
    _UnbufferedFile,
    default_bag_name,
)
from suspension_bags.yaml_style import (  # noqa: F401
    _PLAIN_SCALAR,
    _YAML_SPECIAL,
    _yaml_lines,
    _yaml_scalar,
)
