"""``BagWriter``: a rosbag2 MCAP bag directory written message by message, as rosbag2's MCAP
storage plugin writes it (profile ``ros2``, zstd chunks with message indexes, a summary and a
``rosbag2`` metadata record), every completed chunk handed to the OS at once."""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path
from typing import Any, Callable, Mapping

from mcap.writer import CompressionType, IndexType, Writer

from suspension_bags.definitions import SCHEMA_ENCODING, message_definition
from suspension_bags.errors import BagFormatError
from suspension_bags.metadata import TopicInfo, bag_metadata, serialized_metadata_text, write_metadata_yaml
from suspension_bags.qos import qos_profiles_yaml

MCAP_PROFILE = "ros2"
DEFAULT_CHUNK_SIZE = 256 * 1024


class _UnbufferedFile:
    """File sink for mcap.Writer that hands every record group straight to the OS.

    mcap.Writer writes a whole chunk (and then its message indexes) in one call, so with no
    user-space buffer a SIGKILL can only cut the chunk being written, never a finished one.
    """

    def __init__(self, path: Path) -> None:
        self._path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._offset = 0

    def write(self, data: bytes | memoryview) -> int:
        view = memoryview(data)
        while view:
            try:
                written = os.write(self._fd, view)
            except OSError as exc:  # a full disk, a read-only file system: the error names the file
                raise OSError(exc.errno, exc.strerror, str(self._path)) from None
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
        self._writer.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata_text(metadata)})
        self._writer.finish()
        self._sink.close()
        self._closed = True
        write_metadata_yaml(self.bag_dir, metadata)
        return metadata

    def abandon(self) -> None:
        """Close the file as it is, writing nothing more (after a write error: a full disk, a
        read-only destination). Every chunk handed to the OS before is in it; ``rig repair``
        rebuilds the summary and metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        try:
            self._sink.close()
        except OSError:
            pass  # the descriptor is released whatever close reports (a deferred write error)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
