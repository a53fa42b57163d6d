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
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import io
import json
import os
import re
import shutil
import struct
import sys
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, ChunkIndex, Message, MessageIndex, Metadata, Schema, Statistics
from mcap.stream_reader import breakup_chunk, get_chunk_data_stream
from mcap.writer import CompressionType, IndexType, Writer

try:
    from zstandard import ZstdError as _ZstdError
except ImportError:  # without zstandard, mcap raises UnsupportedCompressionError (a McapError)

    class _ZstdError(Exception):  # type: ignore[no-redef]
        pass


METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
SCHEMA_ENCODING = "ros2msg"
MCAP_PROFILE = "ros2"
MCAP_MAGIC = b"\x89MCAP0\r\n"
DEFINITION_SEPARATOR = "=" * 80
# RMW_DURATION_INFINITE {9223372036 s, 854775807 ns}: what DDS reports for "no deadline" etc.
INFINITE_DURATION_NS = 9223372036 * 1_000_000_000 + 854775807
DEFAULT_CHUNK_SIZE = 256 * 1024

_PRIMITIVE_TYPES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string".split()
)
# rosbag2's MSG_FIELD_TYPE_REGEX: the field type at the start of every definition line.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$")


class BagFormatError(Exception):
    """A bag that is missing, unreadable or incomplete; the message says which and what to do."""


# ---------------------------------------------------------------------------------------------
# Message definitions (schema text) and type hashes from the installed interface packages


def share_directories() -> list[Path]:
    """Install prefixes' ``share`` dirs to search: AMENT_PREFIX_PATH, then this Python's prefix."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix, os.environ.get("VIRTUAL_ENV", "")]
    seen: list[Path] = []
    for prefix in prefixes:
        if not prefix:
            continue
        share = Path(prefix) / "share"
        if share.is_dir() and share not in seen:
            seen.append(share)
    return seen


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (package, namespace, Type); ValueError otherwise."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise ValueError(f"not a ROS 2 type name (expected pkg/msg/Type): {type_name!r}")
    package, namespace, name = match.groups()
    return package, namespace or "msg", name


def _interface_file(type_name: str, extension: str) -> Path | None:
    package, namespace, name = split_type_name(type_name)
    for share in share_directories():
        candidate = share / package / namespace / f"{name}{extension}"
        if candidate.is_file():
            return candidate
    return None


def message_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text, as rosbag2 finds them (sorted, unique)."""
    found: set[str] = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVE_TYPES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


def message_definition(type_name: str, load: Callable[[str], str] | None = None) -> str:
    """The full ros2msg schema text of ``type_name`` with its dependencies, like rosbag2.

    ``load(type_name) -> .msg text`` defaults to reading the installed ``share/<pkg>/msg`` files;
    a type whose .msg cannot be found raises ``BagFormatError`` naming it.
    """
    loader = load or _load_installed_msg
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagFormatError(f"message definition of {type_name} nests too deeply at {name}")
        text = loader(name)
        package = split_type_name(name)[0]
        result = text
        for dependency in message_dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                result += f"\n{DEFINITION_SEPARATOR}\nMSG: {dependency}\n" + append(dependency, depth - 1)
        return result

    return append(type_name, 50)


def _load_installed_msg(type_name: str) -> str:
    path = _interface_file(type_name, ".msg")
    if path is None:
        searched = ", ".join(str(s) for s in share_directories()) or "(no share directories)"
        raise BagFormatError(f"no .msg definition found for {type_name} (searched {searched})")
    return path.read_text(encoding="utf-8")


def type_description_hash(type_name: str) -> str:
    """The RIHS01 type hash from the installed ``Type.json``; empty string if not installed."""
    try:
        path = _interface_file(type_name, ".json")
    except ValueError:
        return ""
    if path is None:
        return ""
    try:
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    except (OSError, ValueError):
        return ""
    canonical = "/".join(split_type_name(type_name))
    for entry in hashes:
        if entry.get("type_name") == canonical:
            return str(entry.get("hash_string", ""))
    return ""


_STAMP_FIRST_FIELDS = (
    "std_msgs/Header",
    "std_msgs/msg/Header",
    "Header",
    "builtin_interfaces/Time",
    "builtin_interfaces/msg/Time",
)


def definition_starts_with_stamp(definition: str) -> bool:
    """True if the message's first field is a std_msgs/Header or a builtin_interfaces/Time
    (a stamped message, a Header itself, a Clock): its CDR then starts with the stamp."""
    top = definition.split(DEFINITION_SEPARATOR, 1)[0]
    for line in top.splitlines():
        field = line.split("#", 1)[0].strip()
        if field and "=" not in field:  # constants (NAME=value) may come before the first field
            return field.split()[0] in _STAMP_FIRST_FIELDS
    return False


def header_stamp_ns(data: bytes) -> int:
    """The leading stamp in ns of a CDR message that ``definition_starts_with_stamp``."""
    if len(data) < 12:
        raise ValueError(f"CDR message of {len(data)} bytes is too short for a header stamp")
    little_endian = data[1] & 1
    sec, nanosec = struct.unpack("<iI" if little_endian else ">iI", data[4:12])
    return sec * 1_000_000_000 + nanosec


# ---------------------------------------------------------------------------------------------
# QoS profiles (offered_qos_profiles)

_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"}
_QOS_POLICIES = {
    "history": _HISTORY,
    "reliability": _RELIABILITY,
    "durability": _DURABILITY,
    "liveliness": _LIVELINESS,
}


@dataclasses.dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile in rosbag2's version-9 spelling (policy names, durations in ns)."""

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_DURATION_NS
    lifespan_ns: int = INFINITE_DURATION_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_DURATION_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for policy, names in _QOS_POLICIES.items():
            if getattr(self, policy) not in names.values():
                raise ValueError(
                    f"QoS {policy} {getattr(self, policy)!r} is not one of {sorted(names.values())}"
                )

    @staticmethod
    def policy_name(policy: str, value: int | str) -> str:
        """rmw enum value (int) -> the version-9 name; names pass through after a check."""
        names = _QOS_POLICIES[policy]
        if isinstance(value, str):
            return value if value in names.values() else "unknown"
        return names.get(int(value), "unknown")

    @staticmethod
    def policy_value(policy: str, name: str) -> int:
        """Version-9 name -> rmw enum value."""
        for value, candidate in _QOS_POLICIES[policy].items():
            if candidate == name:
                return value
        raise ValueError(f"unknown QoS {policy} {name!r}")

    def as_dict(self) -> dict[str, Any]:
        """The yaml-cpp node rosbag2 writes for one profile (key order as rosbag2)."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _duration_dict(self.deadline_ns),
            "lifespan": _duration_dict(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _duration_dict(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, item: Mapping[str, Any]) -> QosProfile:
        """Parse a profile written by rosbag2 (version 9 names or older integer values)."""
        return cls(
            history=cls.policy_name("history", item.get("history", 3)),
            depth=int(item.get("depth", 0)),
            reliability=cls.policy_name("reliability", item.get("reliability", 1)),
            durability=cls.policy_name("durability", item.get("durability", 2)),
            deadline_ns=_duration_ns(item.get("deadline")),
            lifespan_ns=_duration_ns(item.get("lifespan")),
            liveliness=cls.policy_name("liveliness", item.get("liveliness", 1)),
            liveliness_lease_duration_ns=_duration_ns(item.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions=bool(item.get("avoid_ros_namespace_conventions", False)),
        )


def _duration_dict(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _duration_ns(item: Mapping[str, Any] | None) -> int:
    if not item:
        return INFINITE_DURATION_NS
    return int(item.get("sec", 0)) * 1_000_000_000 + int(item.get("nsec", 0))


def qos_profiles_yaml(profiles: Sequence[QosProfile]) -> str:
    """The channel metadata ``offered_qos_profiles`` string (``YAML::Dump`` of the list)."""
    if not profiles:
        return "[]"
    return _yaml_lines([p.as_dict() for p in profiles], 0).rstrip("\n")


def parse_qos_profiles(value: str | Sequence[Mapping[str, Any]] | None) -> list[QosProfile]:
    """Offered QoS from a channel's YAML string or metadata.yaml's version-9 list."""
    import yaml

    if value is None or value == "":
        return []
    items = yaml.safe_load(value) if isinstance(value, str) else value
    if not items:
        return []
    if not isinstance(items, list):
        raise BagFormatError(f"offered_qos_profiles is not a list: {value!r}")
    return [QosProfile.from_dict(item) for item in items]


# ---------------------------------------------------------------------------------------------
# metadata.yaml (rosbag2_bagfile_information, version 9), emitted in yaml-cpp's block style

_PLAIN_SCALAR = re.compile(r"^[A-Za-z0-9_/.][A-Za-z0-9_/.\-]*$")
_YAML_SPECIAL = re.compile(
    r"^(?:~|null|true|false|yes|no|on|off|[-+]?(?:\d[\d_]*)?(?:\.\d*)?(?:e[-+]?\d+)?)$", re.IGNORECASE
)


def _yaml_scalar(value: Any) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if _PLAIN_SCALAR.match(text) and not _YAML_SPECIAL.match(text):
        return text
    return json.dumps(text)


def _yaml_lines(node: Any, indent: int) -> str:
    """Block-style YAML with sequences indented under their key, like yaml-cpp writes."""
    pad = " " * indent
    if isinstance(node, dict):
        if not node:
            return pad + "{}\n"
        out = []
        for key, value in node.items():
            if isinstance(value, dict) and value:
                out.append(f"{pad}{key}:\n" + _yaml_lines(value, indent + 2))
            elif isinstance(value, list) and value:
                out.append(f"{pad}{key}:\n" + _yaml_lines(value, indent + 2))
            elif isinstance(value, (dict, list)):
                out.append(f"{pad}{key}: {'{}' if isinstance(value, dict) else '[]'}\n")
            else:
                out.append(f"{pad}{key}: {_yaml_scalar(value)}\n")
        return "".join(out)
    if isinstance(node, list):
        out = []
        for item in node:
            if isinstance(item, (dict, list)) and item:
                body = _yaml_lines(item, indent + 2)
                out.append(pad + "- " + body[indent + 2 :])
            else:
                out.append(f"{pad}- {_yaml_scalar(item) if not isinstance(item, (dict, list)) else '[]'}\n")
        return "".join(out)
    return pad + _yaml_scalar(node) + "\n"


@dataclasses.dataclass
class TopicInfo:
    """A topic of the bag: what rosbag2 stores as ``topic_metadata``."""

    name: str
    type: str
    offered_qos_profiles: list[QosProfile] = dataclasses.field(default_factory=list)
    type_description_hash: str = ""
    serialization_format: str = SERIALIZATION_FORMAT


def bag_metadata(
    *,
    relative_file: str,
    topics: Sequence[TopicInfo],
    message_counts: Mapping[str, int],
    starting_time_ns: int,
    duration_ns: int,
    custom_data: Mapping[str, str] | None = None,
    ros_distro: str | None = None,
) -> dict[str, Any]:
    """The BagMetadata node (without the ``rosbag2_bagfile_information`` wrapper), key order of
    rosbag2's YAML encoder. Chunk compression lives inside MCAP, so the compression fields stay
    empty as rosbag2 writes them for storage-level compression."""
    total = sum(int(message_counts.get(t.name, 0)) for t in topics)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(starting_time_ns)},
        "message_count": total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": [p.as_dict() for p in t.offered_qos_profiles],
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": int(message_counts.get(t.name, 0)),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [relative_file],
        "files": [
            {
                "path": relative_file,
                "starting_time": {"nanoseconds_since_epoch": int(starting_time_ns)},
                "duration": {"nanoseconds": int(duration_ns)},
                "message_count": total,
            }
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro or os.environ.get("ROS_DISTRO") or "jazzy",
    }


def metadata_yaml_text(metadata: Mapping[str, Any]) -> str:
    """The text of ``metadata.yaml`` for a BagMetadata node."""
    return _yaml_lines({"rosbag2_bagfile_information": dict(metadata)}, 0)


def write_metadata_yaml(bag_dir: Path, metadata: Mapping[str, Any]) -> Path:
    """Write ``metadata.yaml`` atomically (a reader never sees half a file)."""
    path = Path(bag_dir) / METADATA_FILE
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(metadata_yaml_text(metadata), encoding="utf-8")
    tmp.replace(path)
    return path


# ---------------------------------------------------------------------------------------------
# Writer


class _UnbufferedFile:
    """File sink for mcap.Writer that hands every record group straight to the OS.

    mcap.Writer writes a whole chunk (and then its message indexes) in one call, so with no
    user-space buffer a SIGKILL can only cut the chunk being written, never a finished one.
    """

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._offset = 0

    def write(self, data: bytes | memoryview) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        self._offset += len(data)
        return len(data)

    def tell(self) -> int:
        return self._offset

    def flush(self) -> None:
        """Data is already with the OS after each write; nothing is buffered here."""

    def close(self) -> None:
        os.close(self._fd)


def default_bag_name(now: _dt.datetime | None = None) -> str:
    """rosbag2's default bag directory name ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return (now or _dt.datetime.now()).strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


class BagWriter:
    """Write a rosbag2 MCAP bag directory message by message.

    ``add_topic`` before the first message of a topic; ``write`` the CDR bytes; ``close``
    writes the summary, the ``rosbag2`` metadata record and ``metadata.yaml``. A chunk is closed
    (and handed to the OS) when its uncompressed size passes ``chunk_size`` or on ``flush``.
    """

    def __init__(
        self,
        bag_dir: Path | str,
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "zstd",
        custom_data: Mapping[str, str] | None = None,
        definition_loader: Callable[[str], str] | None = None,
        file_name: str | None = None,
    ) -> None:
        if chunk_size < 1024:
            raise ValueError(f"chunk_size must be at least 1024 bytes, got {chunk_size}")
        compressions = {
            "zstd": CompressionType.ZSTD,
            "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE,
        }
        if compression not in compressions:
            raise ValueError(f"compression must be one of {sorted(compressions)}, got {compression!r}")
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and (not self.bag_dir.is_dir() or any(self.bag_dir.iterdir())):
            raise BagFormatError(f"output bag directory {self.bag_dir} already exists and is not empty")
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.file_name = file_name or f"{self.bag_dir.name}_0.mcap"
        self.path = self.bag_dir / self.file_name
        self._sink = _UnbufferedFile(self.path)
        # The writer's own threshold is set out of reach: this class decides when a chunk closes.
        self._writer = Writer(
            self._sink,  # type: ignore[arg-type]
            chunk_size=1 << 62,
            compression=compressions[compression],
            index_types=IndexType.ALL,
            enable_crcs=True,
        )
        self._writer.start(profile=MCAP_PROFILE, library="suspension_rig bag_format (mcap-python)")
        self._chunk_size = chunk_size
        self._pending_bytes = 0
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, TopicInfo] = {}
        self._definitions: dict[str, str] = {}
        self.message_counts: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._custom_data = dict(custom_data or {})
        self._loader = definition_loader
        self._closed = False

    @property
    def topics(self) -> dict[str, TopicInfo]:
        return dict(self._topics)

    @property
    def message_count(self) -> int:
        return sum(self.message_counts.values())

    def has_topic(self, name: str) -> bool:
        return name in self._channels

    def definition(self, type_name: str) -> str:
        """Schema text of a registered (or installable) type."""
        if type_name not in self._definitions:
            self._definitions[type_name] = message_definition(type_name, self._loader)
        return self._definitions[type_name]

    def add_topic(
        self,
        topic: TopicInfo,
        definition: str | None = None,
        channel_metadata: Mapping[str, str] | None = None,
    ) -> int:
        """Register a topic (schema + channel). ``definition`` overrides the installed .msg text,
        ``channel_metadata`` the channel metadata (used when copying a bag)."""
        if self._closed:
            raise BagFormatError("bag writer is closed")
        if topic.name in self._channels:
            raise ValueError(f"topic {topic.name} is already registered")
        if topic.type not in self._schemas:
            text = definition if definition is not None else self.definition(topic.type)
            self._definitions.setdefault(topic.type, text)
            self._schemas[topic.type] = self._writer.register_schema(
                name=topic.type, encoding=SCHEMA_ENCODING, data=text.encode("utf-8")
            )
        metadata = (
            dict(channel_metadata)
            if channel_metadata is not None
            else {
                "offered_qos_profiles": qos_profiles_yaml(topic.offered_qos_profiles),
                "topic_type_hash": topic.type_description_hash,
            }
        )
        channel_id = self._writer.register_channel(
            topic=topic.name,
            message_encoding=topic.serialization_format,
            schema_id=self._schemas[topic.type],
            metadata=metadata,
        )
        self._channels[topic.name] = channel_id
        self._topics[topic.name] = topic
        self.message_counts[topic.name] = 0
        return channel_id

    def write(
        self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None, sequence: int = 0
    ) -> None:
        """Append one serialized message (log time = receive time, publish time = send time)."""
        channel_id = self._channels.get(topic)
        if channel_id is None:
            raise ValueError(f"topic {topic} was not registered with add_topic")
        if log_time_ns < 0:
            raise ValueError(f"negative log time {log_time_ns} ns on {topic}")
        self._writer.add_message(
            channel_id=channel_id,
            log_time=int(log_time_ns),
            data=data,
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=sequence & 0xFFFFFFFF,
        )
        self.message_counts[topic] += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
        # 31 bytes of message record overhead; indexes add 16 per message.
        self._pending_bytes += len(data) + 47
        if self._pending_bytes >= self._chunk_size:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS (no fsync)."""
        if self._closed:
            return
        self._writer.flush()
        self._pending_bytes = 0

    def metadata(self) -> dict[str, Any]:
        start = self._start_ns or 0
        return bag_metadata(
            relative_file=self.file_name,
            topics=list(self._topics.values()),
            message_counts=self.message_counts,
            starting_time_ns=start,
            duration_ns=(self._end_ns or 0) - start,
            custom_data=self._custom_data,
        )

    def close(self) -> dict[str, Any]:
        """Finish the MCAP file (summary, metadata record) and write metadata.yaml."""
        if self._closed:
            return self.metadata()
        metadata = self.metadata()
        self._writer.flush()
        self._writer.add_metadata("rosbag2", {"serialized_metadata": _yaml_lines(metadata, 0)})
        self._writer.finish()
        self._sink.close()
        self._closed = True
        write_metadata_yaml(self.bag_dir, metadata)
        return metadata

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------------------------
# Reader


@dataclasses.dataclass(frozen=True)
class BagMessage:
    """One stored message: CDR bytes and its times in ns."""

    topic: str
    log_time: int
    publish_time: int
    data: bytes
    sequence: int = 0


@dataclasses.dataclass
class BagTopic:
    info: TopicInfo
    message_count: int
    definition: str
    channel_metadata: dict[str, str]


# What a damaged MCAP file raises inside the mcap library and its decompressors: a record that
# ends early (EndOfFile is a McapError; struct.error, EOFError), a bad chunk CRC (CRCValidationError
# is a ValueError), bytes that are no UTF-8 name (UnicodeDecodeError, a ValueError), a payload that
# does not decompress (zstandard.ZstdError; lz4.frame raises RuntimeError), an id or offset that
# leads nowhere (KeyError, IndexError). Caught only around calls into mcap, never around our code.
_MCAP_DAMAGE: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    EOFError,
    ValueError,
    _ZstdError,
    RuntimeError,
    KeyError,
    IndexError,
    OverflowError,  # a damaged length or offset too large for a seek or a read
)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or "no detail"
    return f"{type(exc).__name__}: {text[:160]}"


def _repair_hint(bag_dir: Path) -> str:
    return f"run `rig repair {bag_dir}`"


def load_metadata(bag_dir: Path | str) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` node of ``bag_dir/metadata.yaml``.

    BagFormatError (naming the file and the fix) when it cannot be read, is not UTF-8, is not YAML
    or is not shaped like rosbag2 metadata (a mapping with ``relative_file_paths`` a list of names
    and ``custom_data`` a mapping or empty)."""
    import yaml

    bag_dir = Path(bag_dir)
    path = bag_dir / METADATA_FILE

    def broken(reason: str) -> BagFormatError:
        return BagFormatError(f"{path} {reason}; {_repair_hint(bag_dir)} to rebuild it from the MCAP file")

    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise broken(f"is not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise broken(f"cannot be read ({exc.strerror or exc})") from None
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise broken(f"is not valid YAML ({problem}{where})") from None
    info = document.get("rosbag2_bagfile_information") if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise broken("is not rosbag2 metadata (no rosbag2_bagfile_information mapping)")
    files = info.get("relative_file_paths")
    if not isinstance(files, list) or not all(isinstance(f, str) and f for f in files):
        raise broken("is not rosbag2 metadata (relative_file_paths is not a list of file names)")
    custom = info.get("custom_data")
    if custom is not None and not isinstance(custom, dict):
        raise broken("is not rosbag2 metadata (custom_data is not a mapping)")
    return info


def find_mcap_file(bag: Path | str) -> tuple[Path, Path]:
    """(bag directory, mcap file) for a bag directory or an .mcap path; BagFormatError if none."""
    path = Path(bag)
    if not path.exists():
        raise BagFormatError(f"bag {path} does not exist (give a bag directory or an .mcap file)")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagFormatError(f"{path} is not a bag directory or an .mcap file")
        return path.parent, path
    if not path.is_dir():
        raise BagFormatError(f"{path} is not a bag directory or an .mcap file")
    if (path / METADATA_FILE).is_file():
        info = load_metadata(path)
        files = [path / Path(f).name for f in info["relative_file_paths"]]
        if info.get("storage_identifier") != STORAGE_IDENTIFIER:
            raise BagFormatError(
                f"bag {path} uses storage {info.get('storage_identifier')!r}, only mcap is supported"
            )
        if len(files) != 1:
            raise BagFormatError(
                f"bag {path} has {len(files)} storage files; only single-file bags are supported"
            )
        if not files[0].is_file():
            raise BagFormatError(
                f"bag {path}: storage file {files[0].name} named in metadata.yaml is missing"
            )
        return path, files[0]
    candidates = sorted(path.glob("*.mcap"))
    if not candidates:
        if not any(path.iterdir()):
            raise BagFormatError(f"{path} is an empty directory, not a bag (no metadata.yaml, no .mcap file)")
        raise BagFormatError(f"{path} holds no metadata.yaml and no .mcap file: not a bag")
    if len(candidates) > 1:
        raise BagFormatError(f"{path} holds {len(candidates)} .mcap files and no metadata.yaml")
    return path, candidates[0]


def read_custom_data(bag_dir: Path) -> dict[str, str]:
    """``custom_data`` of a bag's metadata.yaml ({} if there is no metadata.yaml)."""
    if not (Path(bag_dir) / METADATA_FILE).is_file():
        return {}
    info = load_metadata(bag_dir)
    return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}


def annotate_bag(bag_dir: Path | str, entries: Mapping[str, str]) -> None:
    """Add ``entries`` to the ``custom_data`` of a complete bag's metadata.yaml (written
    atomically; other entries and the MCAP file are untouched). BagFormatError if the bag has no
    readable metadata.yaml."""
    bag_dir = Path(bag_dir)
    if not (bag_dir / METADATA_FILE).is_file():
        raise BagFormatError(f"bag {bag_dir} has no {METADATA_FILE} to annotate; {_repair_hint(bag_dir)}")
    info = load_metadata(bag_dir)
    custom = {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
    custom.update({str(k): str(v) for k, v in entries.items()})
    info["custom_data"] = custom
    write_metadata_yaml(bag_dir, info)


def parse_custom_data(items: Iterable[str]) -> dict[str, str]:
    """``["key=value", ...]`` -> dict; ValueError naming a malformed entry."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"custom data {item!r} is not of the form key=value")
        out[key.strip()] = value
    return out


class BagReader:
    """Read a rosbag2 MCAP bag (directory or .mcap file) in log-time order.

    Every failure of a damaged bag (metadata.yaml, summary, a chunk read while iterating) is a
    ``BagFormatError`` naming the file and saying what to do; ``verify`` checks every chunk."""

    def __init__(self, bag: Path | str) -> None:
        self.bag_dir, self.path = find_mcap_file(bag)
        self.custom_data = read_custom_data(self.bag_dir)
        try:
            self._stream = open(self.path, "rb")
        except OSError as exc:
            raise BagFormatError(
                f"bag {self.bag_dir}: cannot open {self.path.name} ({exc.strerror})"
            ) from None
        try:
            self._reader = make_reader(self._stream, validate_crcs=True)
            summary = self._reader.get_summary()
            if summary is None or summary.statistics is None:
                self._stream.close()
                raise BagFormatError(
                    f"bag {self.bag_dir}: {self.path.name} is incomplete or corrupt (no summary: the "
                    f"writer did not finish); {_repair_hint(self.bag_dir)} to recover its chunks"
                )
            self._summary = summary
            self._check_chunk_headers()
            stats = summary.statistics
            self.message_count = stats.message_count
            self.start_time = stats.message_start_time
            self.end_time = stats.message_end_time
            self.topics: dict[str, BagTopic] = {}
            for channel in summary.channels.values():
                schema = summary.schemas.get(channel.schema_id)
                info = TopicInfo(
                    name=channel.topic,
                    type=schema.name if schema else "",
                    offered_qos_profiles=parse_qos_profiles(channel.metadata.get("offered_qos_profiles")),
                    type_description_hash=channel.metadata.get("topic_type_hash", ""),
                    serialization_format=channel.message_encoding,
                )
                self.topics[channel.topic] = BagTopic(
                    info=info,
                    message_count=stats.channel_message_counts.get(channel.id, 0),
                    definition=schema.data.decode("utf-8") if schema else "",
                    channel_metadata=dict(channel.metadata),
                )
        except (*_MCAP_DAMAGE, OSError) as exc:
            self._stream.close()
            raise BagFormatError(
                f"bag {self.bag_dir}: {self.path.name} is incomplete or corrupt ({_one_line(exc)}); "
                f"{_repair_hint(self.bag_dir)} to recover its chunks"
            ) from None

    @property
    def duration(self) -> int:
        return self.end_time - self.start_time if self.message_count else 0

    @property
    def chunk_count(self) -> int:
        return len(self._summary.chunk_indexes)

    def _check_chunk_headers(self) -> None:
        """Every chunk the summary indexes lies in the file and its length fields agree: a damaged
        length would make mcap seek or allocate wildly (a few small reads per chunk)."""
        size = os.fstat(self._stream.fileno()).st_size
        for index in self._summary.chunk_indexes:
            start, length = index.chunk_start_offset, index.chunk_length
            if not (8 <= start and length >= 9 + _CHUNK_FIXED + 8 and start + length <= size):
                raise ValueError(f"chunk index points outside the file (offset {start})")
            self._stream.seek(start)
            head = self._stream.read(9 + _CHUNK_FIXED + 8 + 8)
            opcode, record_length = struct.unpack_from("<BQ", head)
            (compression_length,) = struct.unpack_from("<I", head, 9 + _CHUNK_FIXED - 4)
            if opcode != Opcode.CHUNK or record_length != length - 9 or compression_length > 8:
                raise ValueError(f"chunk at byte {start} has damaged lengths")
            (records_length,) = struct.unpack_from("<Q", head, 9 + _CHUNK_FIXED + compression_length)
            if _CHUNK_FIXED + compression_length + 8 + records_length != record_length:
                raise ValueError(f"chunk at byte {start} has damaged lengths")

    def _damaged(self, what: str, exc: BaseException) -> BagFormatError:
        return BagFormatError(
            f"bag {self.bag_dir}: {self.path.name} has a damaged chunk ({what}: {_one_line(exc)}); "
            f"{_repair_hint(self.bag_dir)} to recover its undamaged chunks"
        )

    def verify(self) -> int:
        """Read, decompress and CRC-check every chunk (what ``rig info`` does before it answers);
        the number of chunks, or BagFormatError naming the first damaged one."""
        indexes = sorted(self._summary.chunk_indexes, key=lambda ci: ci.chunk_start_offset)
        for number, index in enumerate(indexes, start=1):
            try:
                self._stream.seek(index.chunk_start_offset)
                opcode, _length = struct.unpack("<BQ", self._stream.read(9))
                if opcode != Opcode.CHUNK:
                    raise ValueError(f"opcode {opcode:#04x} where the index puts a chunk")
                chunk = Chunk.read(ReadDataStream(self._stream))
                if chunk.uncompressed_crc:  # the CRC covers every record: no need to parse them
                    get_chunk_data_stream(chunk, validate_crc=True)
                else:
                    breakup_chunk(chunk)
            except (*_MCAP_DAMAGE, OSError) as exc:
                raise self._damaged(
                    f"chunk {number} of {len(indexes)} at byte {index.chunk_start_offset}", exc
                ) from None
        return len(indexes)

    def require_topics(self, names: Iterable[str]) -> None:
        missing = [n for n in names if n not in self.topics]
        if missing:
            have = ", ".join(sorted(self.topics)) or "none"
            raise BagFormatError(f"bag {self.bag_dir} has no topic {', '.join(missing)} (topics: {have})")

    def messages(
        self, topics: Iterable[str] | None = None, start_time: int | None = None, end_time: int | None = None
    ) -> Iterator[BagMessage]:
        """Messages in log-time order (file order among equal times), optionally filtered to
        ``start_time <= log_time < end_time`` [ns]."""
        selected = None if topics is None else list(topics)
        if selected is not None:
            self.require_topics(selected)
        iterator = self._reader.iter_messages(
            topics=selected, starting_at=start_time, ending_before=end_time, log_time_order=True
        )
        while True:
            try:
                item = next(iterator)
            except StopIteration:
                return
            except (*_MCAP_DAMAGE, OSError) as exc:
                raise self._damaged("while reading messages", exc) from None
            _schema, channel, message = item
            yield BagMessage(
                channel.topic, message.log_time, message.publish_time, bytes(message.data), message.sequence
            )

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[BagMessage, Any]]:
        """(message, decoded object) pairs, decoded with the schema stored in the bag."""
        from mcap_ros2.decoder import DecoderFactory

        factory = DecoderFactory()
        decoders: dict[str, Callable[[bytes], Any]] = {}
        for message in self.messages(topics):
            decoder = decoders.get(message.topic)
            if decoder is None:
                topic = self.topics[message.topic]
                # mcap_ros2 caches decoders by schema id: give every topic its own.
                schema = Schema(
                    id=len(decoders) + 1,
                    name=topic.info.type,
                    encoding=SCHEMA_ENCODING,
                    data=topic.definition.encode("utf-8"),
                )
                try:
                    decoder = factory.decoder_for(topic.info.serialization_format, schema)
                except (McapError, ValueError, KeyError, IndexError) as exc:  # an unparseable schema text
                    raise BagFormatError(
                        f"bag {self.bag_dir}: the schema of {message.topic} cannot be read ({_one_line(exc)})"
                    ) from None
                if decoder is None:
                    raise BagFormatError(
                        f"cannot decode {message.topic}: encoding {topic.info.serialization_format}"
                    )
                decoders[message.topic] = decoder
            try:
                value = decoder(message.data)
            except (struct.error, ValueError, IndexError, EOFError) as exc:
                raise BagFormatError(
                    f"bag {self.bag_dir}: a message on {message.topic} at {message.log_time} ns does not "
                    f"match its schema ({_one_line(exc)})"
                ) from None
            yield message, value

    def close(self) -> None:
        self._stream.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------------------------
# Repair: keep every undamaged chunk (skip a damaged one and go on), rebuild the summary and
# metadata.yaml. rosbag2's `ros2 bag reindex` only rebuilds metadata.yaml from intact storage
# files; this also salvages files whose writer was killed or whose bytes were damaged.

_KNOWN_OPCODES = frozenset(int(o) for o in Opcode)
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4  # start, end, uncompressed size, crc, compression length
_DATA_END_RECORD = bytes([Opcode.DATA_END]) + struct.pack("<Q", 4)


@dataclasses.dataclass
class McapScan:
    """What ``scan_mcap`` found in an MCAP file's bytes."""

    schemas: dict[int, Schema] = dataclasses.field(default_factory=dict)
    channels: dict[int, Channel] = dataclasses.field(default_factory=dict)
    messages: list[Message] = dataclasses.field(default_factory=list)
    chunks_recovered: int = 0
    chunks_damaged: int = 0  # chunk records found damaged (bad CRC, no decompression, bad lengths)
    damaged_messages: int | None = 0  # messages the damaged chunks held (None: not known)
    damaged_ranges: list[tuple[int, int]] = dataclasses.field(default_factory=list)
    complete: bool = False  # the footer was reached
    metadata_records: dict[str, dict[str, str]] = dataclasses.field(default_factory=dict)
    indexed_chunks: int | None = None  # chunk indexes in the file's summary (None: no summary)
    indexed_messages: int | None = None  # message count of the file's summary statistics

    @property
    def bytes_discarded(self) -> int:
        return sum(end - start for start, end in self.damaged_ranges)

    @property
    def intact(self) -> bool:
        return self.complete and not self.damaged_ranges


def _stream_of(body: bytes) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(body))


def _chunk_record_end(data: bytes, pos: int) -> int | None:
    """End offset of a chunk record at ``pos`` whose length fields agree with each other and the
    file (a cheap test before the CRC), else None."""
    size = len(data)
    if pos + 9 + _CHUNK_FIXED > size or data[pos] != Opcode.CHUNK:
        return None
    (length,) = struct.unpack_from("<Q", data, pos + 1)
    end = pos + 9 + length
    if end > size or length < _CHUNK_FIXED + 8:
        return None
    (compression_length,) = struct.unpack_from("<I", data, pos + 9 + _CHUNK_FIXED - 4)
    if compression_length > 8 or pos + 9 + _CHUNK_FIXED + compression_length + 8 > end:
        return None
    start = pos + 9 + _CHUNK_FIXED
    if data[start : start + compression_length] not in (b"", b"zstd", b"lz4"):
        return None
    (records_length,) = struct.unpack_from("<Q", data, start + compression_length)
    if _CHUNK_FIXED + compression_length + 8 + records_length != length:
        return None
    return end


def _read_chunk(data: bytes, pos: int, end: int) -> list[Any]:
    """The records of the chunk record at [pos, end), CRC checked; raises on any damage."""
    chunk = Chunk.read(_stream_of(data[pos + 9 : end]))
    return breakup_chunk(chunk, validate_crc=True)


def _next_good_chunk(data: bytes, start: int) -> int | None:
    """The next offset >= start where an undamaged chunk record begins (or the data end record,
    after which the summary may still hold the schemas and channels), else None."""
    pos = data.find(bytes([Opcode.CHUNK]), start)
    data_end = data.find(_DATA_END_RECORD, start)
    while pos != -1 and (data_end == -1 or pos < data_end):
        end = _chunk_record_end(data, pos)
        if end is not None:
            try:
                _read_chunk(data, pos, end)
                return pos
            except _MCAP_DAMAGE:
                pass
        pos = data.find(bytes([Opcode.CHUNK]), pos + 1)
    return data_end if data_end != -1 else None


def scan_mcap(data: bytes) -> McapScan:
    """Read an MCAP file's records in file order, skipping damage: a chunk whose CRC, compression
    or lengths are wrong is counted and stepped over (by its own length when that leads to a
    record, else by searching for the next undamaged chunk), so every undamaged chunk after it is
    kept. A file cut short ends the scan. BagFormatError if the bytes are no MCAP file at all."""
    if len(data) < 8 or data[:8] != MCAP_MAGIC:
        raise BagFormatError("not an MCAP file (bad magic)")
    scan = McapScan()
    pos = 8
    size = len(data)
    after_damaged_chunk = False  # message indexes right after a damaged chunk count its messages
    chunk_ends: dict[int, int] = {}  # offset -> end of every undamaged chunk (to check the summary)

    def damaged(at: int) -> int | None:
        resume = _next_good_chunk(data, at + 1)
        scan.damaged_ranges.append((at, size if resume is None else resume))
        return resume

    while pos + 9 <= size:
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        end = pos + 9 + length
        if opcode not in _KNOWN_OPCODES or end > size:
            if opcode == Opcode.CHUNK:
                scan.chunks_damaged += 1
                scan.damaged_messages = None  # a cut or mis-sized chunk: its count is unknown
            resume = damaged(pos)
            if resume is None:
                break
            pos, after_damaged_chunk = resume, False
            continue
        body = data[pos + 9 : end]
        try:
            if opcode == Opcode.CHUNK:
                try:
                    records = _read_chunk(data, pos, end) if _chunk_record_end(data, pos) == end else None
                except _MCAP_DAMAGE:
                    records = None
                if records is None:
                    scan.chunks_damaged += 1
                    scan.damaged_ranges.append((pos, end))
                    after_damaged_chunk = True
                    if end < size and data[end] not in _KNOWN_OPCODES:  # its length is wrong too
                        if scan.damaged_messages is not None:
                            scan.damaged_messages = None
                        scan.damaged_ranges.pop()
                        resume = damaged(pos)
                        if resume is None:
                            break
                        pos, after_damaged_chunk = resume, False
                        continue
                    pos = end
                    continue
                scan.chunks_recovered += 1
                chunk_ends[pos] = end
                after_damaged_chunk = False
                for item in records:
                    _keep_record(scan, item)
            elif opcode == Opcode.MESSAGE_INDEX:
                if after_damaged_chunk and scan.damaged_messages is not None:
                    scan.damaged_messages += len(MessageIndex.read(_stream_of(body)).records)
            else:
                after_damaged_chunk = False
                if opcode == Opcode.SCHEMA:
                    _keep_record(scan, Schema.read(_stream_of(body)))
                elif opcode == Opcode.CHANNEL:
                    _keep_record(scan, Channel.read(_stream_of(body)))
                elif opcode == Opcode.MESSAGE:
                    _keep_record(scan, Message.read(_stream_of(body), length))
                elif opcode == Opcode.METADATA:
                    record = Metadata.read(_stream_of(body))
                    scan.metadata_records[record.name] = dict(record.metadata)
                elif opcode == Opcode.CHUNK_INDEX:
                    scan.indexed_chunks = (scan.indexed_chunks or 0) + 1
                    index = ChunkIndex.read(_stream_of(body))
                    if (
                        chunk_ends.get(index.chunk_start_offset)
                        != index.chunk_start_offset + index.chunk_length
                    ):
                        raise ValueError("chunk index does not point at a chunk")  # a damaged summary
                elif opcode == Opcode.STATISTICS:
                    scan.indexed_messages = Statistics.read(_stream_of(body)).message_count
                elif opcode == Opcode.FOOTER:
                    scan.complete = True
                    break
        except _MCAP_DAMAGE:  # a damaged record outside chunks: skip to the next good chunk
            resume = damaged(pos)
            if resume is None:
                break
            pos, after_damaged_chunk = resume, False
            continue
        pos = end
    if not scan.complete and pos < size and not (scan.damaged_ranges and scan.damaged_ranges[-1][1] == size):
        scan.damaged_ranges.append((pos, size))  # a record cut by the end of the file
    return scan


def scan_records(path: Path) -> tuple[list[Schema], list[Channel], list[Message], int, int, bool]:
    """``scan_mcap`` of a file in the older tuple form: (schemas, channels, messages of the
    undamaged chunks in file order, undamaged chunks, offset where the unreadable tail starts
    (the file size when none), footer found)."""
    data = Path(path).read_bytes()
    scan = scan_mcap(data)
    tail = (
        scan.damaged_ranges[-1][0]
        if scan.damaged_ranges and scan.damaged_ranges[-1][1] == len(data)
        else len(data)
    )
    return (
        list(scan.schemas.values()),
        list(scan.channels.values()),
        scan.messages,
        scan.chunks_recovered,
        tail,
        scan.complete,
    )


def _keep_record(scan: McapScan, item: Any) -> None:
    if isinstance(item, Schema):
        scan.schemas.setdefault(item.id, item)
    elif isinstance(item, Channel):
        scan.channels.setdefault(item.id, item)
    elif isinstance(item, Message):
        scan.messages.append(item)


@dataclasses.dataclass(frozen=True)
class RepairReport:
    bag_dir: Path
    mcap_file: Path
    was_complete: bool  # the file was intact: it is kept byte for byte, only metadata.yaml written
    chunks_recovered: int
    messages_recovered: int
    bytes_discarded: int
    backup: Path | None
    chunks_lost: int = 0
    messages_lost: int | None = 0  # None: not known (a chunk cut by the end of the file)
    metadata_before: str = "ok"  # ok | missing | broken (reason)
    custom_data_source: str = "metadata.yaml"  # metadata.yaml | the MCAP's rosbag2 record | none


def _repair_target(bag: Path | str) -> tuple[Path, Path]:
    path = Path(bag)
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagFormatError(f"{path} is not an .mcap file or a bag directory; nothing to repair")
        return path.parent, path
    if not path.exists():
        raise BagFormatError(f"bag {path} does not exist (give a bag directory or an .mcap file)")
    if not path.is_dir():
        raise BagFormatError(f"{path} is not an .mcap file or a bag directory; nothing to repair")
    candidates = sorted(path.glob("*.mcap"))
    if not candidates:
        what = "is an empty directory" if not any(path.iterdir()) else "holds no .mcap file"
        raise BagFormatError(f"{path} {what}: nothing to repair")
    if len(candidates) > 1:
        raise BagFormatError(f"{path} must hold exactly one .mcap file to repair, found {len(candidates)}")
    return path, candidates[0]


def _surviving_custom_data(bag_dir: Path, scan: McapScan) -> tuple[dict[str, str], str, str]:
    """custom_data for the rebuilt metadata.yaml: the old metadata.yaml's when it still reads
    (it has what was annotated after the recording), else the MCAP's ``rosbag2`` metadata record
    (what the recorder knew at close). Returns (custom_data, state of metadata.yaml, source)."""
    import yaml

    state = "missing"
    if (bag_dir / METADATA_FILE).is_file():
        try:
            return read_custom_data(bag_dir), "ok", METADATA_FILE
        except BagFormatError as exc:
            state = "broken (" + str(exc).split(" ", 1)[1].split(";", 1)[0] + ")"
    serialized = scan.metadata_records.get("rosbag2", {}).get("serialized_metadata")
    if serialized:
        try:
            node = yaml.safe_load(serialized)
            custom = node.get("custom_data") if isinstance(node, dict) else None
            if isinstance(custom, dict):
                return {str(k): str(v) for k, v in custom.items()}, state, "the MCAP's rosbag2 record"
        except yaml.YAMLError:
            pass
    return {}, state, "none"


def _topic_infos(scan: McapScan) -> dict[int, tuple[TopicInfo, str, dict[str, str]]]:
    """channel id -> (topic, schema text, channel metadata) for every channel with its schema."""
    out = {}
    for channel_id in sorted(scan.channels):
        channel = scan.channels[channel_id]
        schema = scan.schemas.get(channel.schema_id)
        if schema is None:
            continue
        info = TopicInfo(
            name=channel.topic,
            type=schema.name,
            offered_qos_profiles=parse_qos_profiles(channel.metadata.get("offered_qos_profiles")),
            type_description_hash=channel.metadata.get("topic_type_hash", ""),
            serialization_format=channel.message_encoding,
        )
        out[channel_id] = (info, schema.data.decode("utf-8", errors="replace"), dict(channel.metadata))
    return out


def repair_bag(bag: Path | str, *, keep_backup: bool = True) -> RepairReport:
    """Recover a bag whose writer died or whose file is damaged: every undamaged chunk is kept
    (a damaged chunk is skipped and the scan goes on), the MCAP file is rewritten with a new
    summary and indexes, and metadata.yaml is rebuilt (custom_data kept from the old one, else
    from the MCAP's rosbag2 record). An intact file is kept byte for byte and only gets a new
    metadata.yaml. BagFormatError when nothing can be recovered."""
    bag_dir, mcap_path = _repair_target(bag)
    try:
        data = mcap_path.read_bytes()
    except OSError as exc:
        raise BagFormatError(f"cannot read {mcap_path} ({exc.strerror})") from None
    try:
        scan = scan_mcap(data)
    except BagFormatError as exc:
        raise BagFormatError(f"{mcap_path} is {exc}; nothing to repair") from None
    custom, metadata_before, source = _surviving_custom_data(bag_dir, scan)
    topics = _topic_infos(scan)
    usable = [m for m in scan.messages if m.channel_id in topics]
    orphaned = len(scan.messages) - len(usable)  # their channel was only in a damaged chunk
    if scan.indexed_messages is not None:
        messages_lost: int | None = max(scan.indexed_messages - len(usable), 0)
    else:
        messages_lost = None if scan.damaged_messages is None else scan.damaged_messages + orphaned
    chunks_lost = scan.chunks_damaged
    if scan.indexed_chunks is not None:
        chunks_lost = max(scan.indexed_chunks - scan.chunks_recovered, chunks_lost)

    if scan.intact:
        counts = {info.name: 0 for info, _d, _m in topics.values()}
        names = {cid: t[0].name for cid, t in topics.items()}
        for message in usable:
            counts[names[message.channel_id]] += 1
        times = [m.log_time for m in usable]
        metadata = bag_metadata(
            relative_file=mcap_path.name,
            topics=[t[0] for t in topics.values()],
            message_counts=counts,
            starting_time_ns=min(times) if times else 0,
            duration_ns=(max(times) - min(times)) if times else 0,
            custom_data=custom,
        )
        write_metadata_yaml(bag_dir, metadata)
        return RepairReport(
            bag_dir,
            mcap_path,
            True,
            scan.chunks_recovered,
            len(usable),
            0,
            None,
            0,
            0,
            metadata_before,
            source,
        )
    if scan.messages and not usable:
        raise BagFormatError(
            f"{mcap_path}: the {len(scan.messages)} messages of {scan.chunks_recovered} undamaged chunks "
            "have no channel (their schemas and channels were in a damaged chunk and the summary is "
            "lost); nothing to repair"
        )
    if not usable:
        raise BagFormatError(
            f"{mcap_path}: no undamaged chunk to recover ({scan.chunks_damaged} damaged, "
            f"{scan.bytes_discarded} of {len(data)} bytes unreadable); nothing to repair"
        )

    tmp_dir = bag_dir / f".{mcap_path.stem}.repair"
    if tmp_dir.exists():
        shutil.rmtree(tmp_dir)
    try:
        writer = BagWriter(tmp_dir, file_name=mcap_path.name, custom_data=custom)
        for info, definition, channel_metadata in topics.values():
            if not writer.has_topic(info.name):
                writer.add_topic(info, definition=definition, channel_metadata=channel_metadata)
        for message in usable:
            writer.write(
                topics[message.channel_id][0].name,
                message.log_time,
                bytes(message.data),
                message.publish_time,
                message.sequence,
            )
        metadata = writer.close()
        backup = None
        if keep_backup:
            backup = mcap_path.with_name(mcap_path.name + ".damaged")
            mcap_path.replace(backup)
        (tmp_dir / writer.file_name).replace(mcap_path)
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    write_metadata_yaml(bag_dir, metadata)
    return RepairReport(
        bag_dir,
        mcap_path,
        False,
        scan.chunks_recovered,
        len(usable),
        scan.bytes_discarded,
        backup,
        chunks_lost,
        messages_lost,
        metadata_before,
        source,
    )


# ---------------------------------------------------------------------------------------------
# Deterministic content: what two runs of the same lockstep scenario must share

# Topics and fields that measure the wall clock or name the run, not the simulation: a rerun of an
# unchanged scenario differs in them and nothing else (docs/bags.md lists them).
VOLATILE_TOPICS = frozenset({"/plant/timing"})
VOLATILE_FIELDS: Mapping[str, frozenset[str]] = {
    "*": frozenset({"run_id"}),  # a fresh random id per run (every rig message)
    "suspension_interfaces/msg/ControllerStatus": frozenset({"compute_time"}),  # wall time in the law
}
VOLATILE_CUSTOM_DATA = frozenset({"run_wall_time", "run_steps_per_second", "rig.run_id"})

_CDR_SIZES = {
    "bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
    "int32": 4, "uint32": 4, "float32": 4, "int64": 8, "uint64": 8, "float64": 8,
}  # fmt: skip


@dataclasses.dataclass(frozen=True)
class _CdrField:
    name: str
    base: str  # a primitive, "string", or a canonical "pkg/Type"
    array: int | None  # None: scalar; -1: sequence; n: fixed array of n


def _canonical_type(name: str, package: str) -> str:
    name = name.split("<=", 1)[0]
    if name in ("Header",):
        return "std_msgs/Header"
    if "/" not in name:
        return f"{package}/{name}"
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}"


def parse_schema_fields(type_name: str, definition: str) -> dict[str, list[_CdrField]]:
    """canonical ``pkg/Type`` -> fields, for the top type and every ``MSG:`` section of a
    ros2msg schema text (constants and comments dropped)."""
    sections = definition.split(f"\n{DEFINITION_SEPARATOR}\n")
    out: dict[str, list[_CdrField]] = {}
    for index, section in enumerate(sections):
        if index == 0:
            name, body = type_name, section
        else:
            first, _, body = section.partition("\n")
            name = first.removeprefix("MSG:").strip()
        package = name.split("/", 1)[0]
        fields = []
        for line in body.splitlines():
            text = line.split("#", 1)[0].strip()
            if not text:
                continue
            parts = text.split()
            if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
                continue  # a constant (NAME=value) or no field at all
            field_type, array = parts[0], None
            if "[" in field_type:
                field_type, bound = field_type.split("[", 1)
                bound = bound.rstrip("]")
                array = int(bound) if bound.isdigit() else -1
            base = field_type.split("<=", 1)[0]
            if base not in _CDR_SIZES and base not in ("string", "wstring"):
                base = _canonical_type(base, package)
            fields.append(_CdrField(parts[1], base, array))
        out[_canonical_type(name, package)] = fields or [_CdrField("_empty", "uint8", None)]
    return out


def _skip_strings(data: bytes, pos: int, count: int, size: int, u32: Any) -> int:
    """The end of ``count`` CDR strings from ``pos``: each 4-aligned (offsets after the 4-byte
    encapsulation header), a uint32 length, then length x ``size`` bytes."""
    end = pos
    for _ in range(count):
        end = 4 + (-(-(end - 4) // 4)) * 4
        end += 4 + u32(data, end)[0] * size
    return end


class _CdrWalker:
    """Cuts a CDR message into the byte values of its fields without the named top-level fields,
    so two messages differing only in those compare equal. Nested messages are flattened into
    leaf operations once; the walk stops after the last excluded field and keeps the rest of the
    message raw (with its alignment phase, so a shorter excluded string shifting the padding after
    it reads as a difference, never as a false match)."""

    def __init__(self, type_name: str, definition: str, excluded: frozenset[str]) -> None:
        self._types = parse_schema_fields(type_name, definition)
        top = _canonical_type(type_name, type_name.split("/", 1)[0])
        if top not in self._types:
            raise ValueError(f"schema of {type_name} has no definition of {top}")
        self._ops: list[tuple[str, int, int, bool, Any]] = []
        for item in self._types[top]:
            self._flatten(item, item.name in excluded, self._ops, depth=0)
        flagged = [i for i, op in enumerate(self._ops) if op[3]]
        self._stop = flagged[-1] + 1 if flagged else 0

    def _flatten(
        self, item: _CdrField, skip: bool, ops: list[tuple[str, int, int, bool, Any]], depth: int
    ) -> None:
        if depth > 50:
            raise ValueError("message definitions nest too deeply")
        size = _CDR_SIZES.get(item.base)
        is_string = item.base in ("string", "wstring")
        width = 1 if item.base == "string" else 4
        count = 1 if item.array is None else item.array
        if size is not None:
            ops.append(("seq" if item.array == -1 else "prim", size, count, skip, None))
        elif is_string:
            ops.append(("seqstr" if item.array == -1 else "str", width, count, skip, None))
        else:
            fields = self._types.get(item.base)
            if fields is None:
                raise ValueError(f"no definition of {item.base} in the schema")
            sub: list[tuple[str, int, int, bool, Any]] = []
            for child in fields:
                self._flatten(child, skip, sub, depth + 1)
            if item.array is None:
                ops.extend(sub)
            else:
                ops.append(("seqmsg" if item.array == -1 else "msgs", 0, count, skip, sub))

    def values(self, data: bytes) -> bytes:
        if not self._stop:
            return data
        u32 = struct.Struct("<I" if (len(data) < 2 or data[1] & 1) else ">I").unpack_from
        parts: list[bytes] = []
        pos = self._walk(self._ops[: self._stop], data, 4, parts, u32)
        if pos > len(data):
            raise ValueError(f"CDR message of {len(data)} bytes ends inside its fields")
        parts.append(bytes([(pos - 4) % 8]))
        parts.append(data[pos:])
        return b"".join(parts)

    def _walk(
        self,
        ops: Sequence[tuple[str, int, int, bool, Any]],
        data: bytes,
        pos: int,
        parts: list[bytes],
        u32: Any,
    ) -> int:
        for kind, size, count, skip, sub in ops:
            if kind == "prim":
                pos = 4 + (-(-(pos - 4) // size)) * size
                end = pos + size * count
            elif kind == "str":
                end = _skip_strings(data, pos, count, size, u32)
                pos = 4 + (-(-(pos - 4) // 4)) * 4
            else:  # sequences (a uint32 count first) and arrays of messages
                if kind == "msgs":
                    n = count
                else:
                    pos = 4 + (-(-(pos - 4) // 4)) * 4
                    (n,) = u32(data, pos)
                    if not skip:
                        parts.append(data[pos : pos + 4])
                    pos += 4
                if kind == "seq":
                    if n:
                        pos = 4 + (-(-(pos - 4) // size)) * size
                    end = pos + size * n
                elif kind == "seqstr":
                    end = _skip_strings(data, pos, n, size, u32)
                else:
                    sink: list[bytes] = [] if skip else parts
                    for _ in range(n):
                        pos = self._walk(sub, data, pos, sink, u32)
                    continue
            if not skip:
                parts.append(data[pos:end])
            pos = end
        return pos


def _raw_messages(path: Path, chunk_offsets: Sequence[tuple[int, int]]) -> Iterator[tuple[int, int, bytes]]:
    """(channel id, log time, data) of every message of the indexed chunks, in file order: a
    tight loop over the decompressed records (the mcap reader's per-record objects would take
    most of the time of a fingerprint). Raises the mcap/decompressor errors of a damaged chunk."""
    unpack_head = struct.Struct("<BQ").unpack_from
    unpack_message = struct.Struct("<HIQQ").unpack_from
    with open(path, "rb") as stream:
        for start, length in chunk_offsets:
            stream.seek(start)
            record = stream.read(length)
            if _chunk_record_end(record, 0) != len(record):
                raise ValueError(f"chunk at byte {start} has damaged lengths")
            chunk = Chunk.read(_stream_of(record[9:]))
            body, body_length = get_chunk_data_stream(chunk, validate_crc=True)
            data = body.read(body_length)
            pos = 0
            while pos + 9 <= body_length:
                opcode, size = unpack_head(data, pos)
                pos += 9
                if opcode == Opcode.MESSAGE:
                    channel_id, _sequence, log_time, _publish = unpack_message(data, pos)
                    yield channel_id, log_time, data[pos + 22 : pos + size]
                pos += size


@dataclasses.dataclass(frozen=True)
class ContentFingerprint:
    """A bag's deterministic content: topics (type, type hash), per topic the set of message
    digests (log time + field values without the volatile fields; a message re-sent identically
    counts once) and the custom_data entries that describe the run."""

    topics: dict[str, tuple[str, str]]
    messages: dict[str, frozenset[bytes]]
    custom_data: dict[str, str]


def content_fingerprint(bag: Path | str) -> ContentFingerprint:
    """The deterministic content of a bag (see ``VOLATILE_*``); BagFormatError if unreadable."""
    with BagReader(bag) as reader:
        kept = [name for name in reader.topics if name not in VOLATILE_TOPICS]
        topics = {
            name: (reader.topics[name].info.type, reader.topics[name].info.type_description_hash)
            for name in kept
        }
        walkers: dict[int, tuple[str, _CdrWalker | None]] = {}
        for channel in reader._summary.channels.values():
            if channel.topic not in kept:
                continue
            topic = reader.topics[channel.topic]
            excluded = VOLATILE_FIELDS["*"] | VOLATILE_FIELDS.get(topic.info.type, frozenset())
            try:
                walkers[channel.id] = (channel.topic, _CdrWalker(topic.info.type, topic.definition, excluded))
            except ValueError:
                walkers[channel.id] = (channel.topic, None)  # a schema the walker cannot read: raw bytes
        offsets = sorted((ci.chunk_start_offset, ci.chunk_length) for ci in reader._summary.chunk_indexes)
        digests: dict[str, set[bytes]] = {name: set() for name in kept}
        blake2b = hashlib.blake2b
        pack_time = struct.Struct("<q").pack
        try:
            for channel_id, log_time, data in _raw_messages(reader.path, offsets):
                entry = walkers.get(channel_id)
                if entry is None:
                    continue
                topic_name, walker = entry
                try:
                    body = walker.values(data) if walker else data
                except (ValueError, struct.error, IndexError) as exc:
                    raise BagFormatError(
                        f"bag {reader.bag_dir}: a message on {topic_name} at {log_time} ns does "
                        f"not match its schema ({_one_line(exc)})"
                    ) from None
                digests[topic_name].add(blake2b(pack_time(log_time) + body, digest_size=16).digest())
        except (*_MCAP_DAMAGE, OSError) as exc:
            raise reader._damaged("while reading messages", exc) from None
        custom = {k: v for k, v in reader.custom_data.items() if k not in VOLATILE_CUSTOM_DATA}
    return ContentFingerprint(topics, {k: frozenset(v) for k, v in digests.items()}, custom)


def fingerprint_difference(a: ContentFingerprint, b: ContentFingerprint) -> str:
    """An empty string when the two fingerprints are the same, else the first difference."""
    if set(a.topics) != set(b.topics):
        only_a = ", ".join(sorted(set(a.topics) - set(b.topics))) or "-"
        only_b = ", ".join(sorted(set(b.topics) - set(a.topics))) or "-"
        return f"topics differ (only in the first: {only_a}; only in the second: {only_b})"
    for name in sorted(a.topics):
        if a.topics[name] != b.topics[name]:
            (type_a, hash_a), (type_b, hash_b) = a.topics[name], b.topics[name]
            return f"{name}: type {type_a} ({hash_a}) vs {type_b} ({hash_b})"
        if a.messages[name] != b.messages[name]:
            differ = len(a.messages[name] ^ b.messages[name]) // 2 or 1
            return (
                f"{name}: {len(a.messages[name])} vs {len(b.messages[name])} distinct messages, "
                f"about {differ} differ"
            )
    for key in sorted(set(a.custom_data) | set(b.custom_data)):
        if a.custom_data.get(key) != b.custom_data.get(key):
            return f"custom_data {key}: {a.custom_data.get(key)!r} vs {b.custom_data.get(key)!r}"
    return ""


def content_difference(bag_a: Path | str, bag_b: Path | str) -> str:
    """An empty string when two bags have the same deterministic content, else the first difference."""
    return fingerprint_difference(content_fingerprint(bag_a), content_fingerprint(bag_b))


def same_deterministic_content(bag_a: Path | str, bag_b: Path | str) -> bool:
    """True when two bags hold the same messages on every topic except ``VOLATILE_TOPICS``
    (compared without ``VOLATILE_FIELDS``) and the same custom_data except ``VOLATILE_CUSTOM_DATA``."""
    return not content_difference(bag_a, bag_b)
