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
import json
import os
import re
import struct
import sys
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
SCHEMA_ENCODING = "ros2msg"
MCAP_PROFILE = "ros2"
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


def find_mcap_file(bag: Path | str) -> tuple[Path, Path]:
    """(bag directory, mcap file) for a bag directory or an .mcap path; BagFormatError if none."""
    path = Path(bag)
    if not path.exists():
        raise BagFormatError(f"bag {path} does not exist")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagFormatError(f"{path} is not a bag directory or an .mcap file")
        return path.parent, path
    metadata_path = path / METADATA_FILE
    if metadata_path.is_file():
        import yaml

        try:
            info = yaml.safe_load(metadata_path.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
            files = [path / Path(f).name for f in info["relative_file_paths"]]
        except (yaml.YAMLError, KeyError, TypeError) as exc:
            raise BagFormatError(f"{metadata_path} is not rosbag2 metadata ({exc})") from None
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
        raise BagFormatError(f"{path} holds no metadata.yaml and no .mcap file: not a bag")
    if len(candidates) > 1:
        raise BagFormatError(f"{path} holds {len(candidates)} .mcap files and no metadata.yaml")
    return path, candidates[0]


def read_custom_data(bag_dir: Path) -> dict[str, str]:
    """``custom_data`` of a bag's metadata.yaml ({} if there is none)."""
    import yaml

    path = Path(bag_dir) / METADATA_FILE
    if not path.is_file():
        return {}
    try:
        info = yaml.safe_load(path.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagFormatError(f"{path} is not rosbag2 metadata ({exc})") from None
    return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}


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
    """Read a rosbag2 MCAP bag (directory or .mcap file) in log-time order."""

    def __init__(self, bag: Path | str) -> None:
        self.bag_dir, self.path = find_mcap_file(bag)
        self._stream = open(self.path, "rb")
        try:
            self._reader = make_reader(self._stream)
            summary = self._reader.get_summary()
        except (McapError, struct.error, ValueError, EOFError, OSError) as exc:
            self._stream.close()
            raise BagFormatError(
                f"bag {self.bag_dir}: {self.path.name} is incomplete or corrupt "
                f"({type(exc).__name__}: {exc}); run `rig repair {self.bag_dir}` to recover its chunks"
            ) from None
        if summary is None or summary.statistics is None:
            self._stream.close()
            raise BagFormatError(
                f"bag {self.bag_dir}: {self.path.name} has no summary; run `rig repair {self.bag_dir}`"
            )
        self._summary = summary
        self.custom_data = read_custom_data(self.bag_dir)
        stats = summary.statistics
        self.message_count = stats.message_count
        self.start_time = stats.message_start_time
        self.end_time = stats.message_end_time
        self.topics: dict[str, BagTopic] = {}
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            type_name = schema.name if schema else ""
            info = TopicInfo(
                name=channel.topic,
                type=type_name,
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

    @property
    def duration(self) -> int:
        return self.end_time - self.start_time if self.message_count else 0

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
        try:
            for _schema, channel, message in self._reader.iter_messages(
                topics=selected, starting_at=start_time, ending_before=end_time, log_time_order=True
            ):
                yield BagMessage(
                    channel.topic,
                    message.log_time,
                    message.publish_time,
                    bytes(message.data),
                    message.sequence,
                )
        except (McapError, struct.error, EOFError) as exc:
            raise BagFormatError(
                f"bag {self.bag_dir}: corrupt chunk ({exc}); run `rig repair {self.bag_dir}`"
            ) from None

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
                decoder = factory.decoder_for(topic.info.serialization_format, schema)
                if decoder is None:
                    raise BagFormatError(
                        f"cannot decode {message.topic}: encoding {topic.info.serialization_format}"
                    )
                decoders[message.topic] = decoder
            yield message, decoder(message.data)

    def close(self) -> None:
        self._stream.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------------------------
# Repair of a truncated bag (writer killed): keep every complete chunk, rebuild the summary


@dataclasses.dataclass(frozen=True)
class RepairReport:
    bag_dir: Path
    mcap_file: Path
    was_complete: bool
    chunks_recovered: int
    messages_recovered: int
    bytes_discarded: int
    backup: Path | None


def scan_records(path: Path) -> tuple[list[Schema], list[Channel], list[Message], int, int, bool]:
    """Read records until the file ends or breaks: (schemas, channels, messages in file order,
    complete chunks, offset after the last good record, footer found)."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    chunks = 0
    good_end = 0
    complete = False
    with open(path, "rb") as stream:
        reader = StreamReader(stream, emit_chunks=True)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception:  # noqa: BLE001 - any parse failure marks the truncation point
                break
            good_end = stream.tell()
            inner: Sequence[Any] = [record]
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception:  # noqa: BLE001 - a damaged chunk ends the usable data
                    break
                chunks += 1
            for item in inner:
                if isinstance(item, Schema):
                    schemas[item.id] = item
                elif isinstance(item, Channel):
                    channels[item.id] = item
                elif isinstance(item, Message):
                    messages.append(item)
            if isinstance(record, Footer):
                complete = True
                break
    return list(schemas.values()), list(channels.values()), messages, chunks, good_end, complete


def repair_bag(bag: Path | str, *, keep_backup: bool = True) -> RepairReport:
    """Rebuild a bag whose writer died: rewrite the MCAP file from every complete chunk (new
    summary and indexes) and write metadata.yaml. A complete file only gets metadata.yaml."""
    path = Path(bag)
    if path.is_file():
        bag_dir, mcap_path = path.parent, path
    else:
        if not path.is_dir():
            raise BagFormatError(f"bag {path} does not exist")
        candidates = sorted(p for p in path.glob("*.mcap"))
        if len(candidates) != 1:
            raise BagFormatError(
                f"{path} must hold exactly one .mcap file to repair, found {len(candidates)}"
            )
        bag_dir, mcap_path = path, candidates[0]
    size = mcap_path.stat().st_size
    try:
        schemas, channels, messages, chunks, good_end, complete = scan_records(mcap_path)
    except Exception as exc:  # noqa: BLE001 - e.g. bad magic: not an MCAP file at all
        raise BagFormatError(f"{mcap_path} is not an MCAP file ({exc})") from None
    if good_end == 0:
        raise BagFormatError(f"{mcap_path} is not an MCAP file (no readable record)")
    schema_by_id = {s.id: s for s in schemas}
    if complete:
        with BagReader(mcap_path) as reader:
            counts = {name: t.message_count for name, t in reader.topics.items()}
            topics = [t.info for t in reader.topics.values()]
            metadata = bag_metadata(
                relative_file=mcap_path.name,
                topics=topics,
                message_counts=counts,
                starting_time_ns=reader.start_time if reader.message_count else 0,
                duration_ns=reader.duration,
            )
        write_metadata_yaml(bag_dir, metadata)
        return RepairReport(bag_dir, mcap_path, True, chunks, sum(counts.values()), 0, None)

    tmp_dir = bag_dir / f".{mcap_path.stem}.repair"
    if tmp_dir.exists():
        for leftover in tmp_dir.iterdir():
            leftover.unlink()
        tmp_dir.rmdir()
    writer = BagWriter(tmp_dir, file_name=mcap_path.name)
    channel_topics: dict[int, str] = {}
    for channel in channels:
        schema = schema_by_id.get(channel.schema_id)
        if schema is None:
            continue
        info = TopicInfo(
            name=channel.topic,
            type=schema.name,
            offered_qos_profiles=parse_qos_profiles(channel.metadata.get("offered_qos_profiles")),
            type_description_hash=channel.metadata.get("topic_type_hash", ""),
            serialization_format=channel.message_encoding,
        )
        writer.add_topic(info, definition=schema.data.decode("utf-8"), channel_metadata=channel.metadata)
        channel_topics[channel.id] = channel.topic
    recovered = 0
    for message in messages:
        topic = channel_topics.get(message.channel_id)
        if topic is None:
            continue
        writer.write(topic, message.log_time, bytes(message.data), message.publish_time, message.sequence)
        recovered += 1
    metadata = writer.close()
    backup = None
    if keep_backup:
        backup = mcap_path.with_name(mcap_path.name + ".damaged")
        mcap_path.replace(backup)
    (tmp_dir / writer.file_name).replace(mcap_path)
    (tmp_dir / METADATA_FILE).unlink()
    tmp_dir.rmdir()
    write_metadata_yaml(bag_dir, metadata)
    return RepairReport(bag_dir, mcap_path, False, chunks, recovered, size - good_end, backup)
