"""``BagReader``: a rosbag2 MCAP bag (directory or .mcap file) read in log-time order, every
failure of a damaged bag a ``BagFormatError``; ``find_mcap_file``: the one lookup from a bag
directory (or .mcap path) to its storage file."""

from __future__ import annotations

import dataclasses
import os
import struct
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, Schema
from mcap.stream_reader import breakup_chunk, get_chunk_data_stream

from suspension_bags.definitions import SCHEMA_ENCODING
from suspension_bags.errors import BagFormatError, _one_line, _repair_hint
from suspension_bags.mcap_records import _CHUNK_FIXED, _MCAP_OR_OS_DAMAGE
from suspension_bags.metadata import (
    METADATA_FILE,
    STORAGE_IDENTIFIER,
    TopicInfo,
    load_metadata,
    read_custom_data,
)
from suspension_bags.qos import parse_qos_profiles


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


def find_mcap_file(bag: Path | str, *, use_metadata: bool = True) -> tuple[Path, Path]:
    """(bag directory, mcap file) for a bag directory or an .mcap path; BagFormatError if none.

    A directory's file is the one its metadata.yaml names; ``use_metadata=False`` (the repair,
    for which metadata.yaml may be the broken part) takes the directory's one .mcap file instead."""
    path = Path(bag)
    if not path.exists():
        raise BagFormatError(f"bag {path} does not exist (give a bag directory or an .mcap file)")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagFormatError(f"{path} is not a bag directory or an .mcap file")
        return path.parent, path
    if not path.is_dir():
        raise BagFormatError(f"{path} is not a bag directory or an .mcap file")
    has_metadata = (path / METADATA_FILE).is_file()
    if has_metadata and use_metadata:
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
        missing = ".mcap file" if has_metadata else "metadata.yaml and no .mcap file"
        raise BagFormatError(f"{path} holds no {missing}: not a bag")
    if len(candidates) > 1:
        which = "(one is needed)" if has_metadata else "and no metadata.yaml"
        raise BagFormatError(f"{path} holds {len(candidates)} .mcap files {which}")
    return path, candidates[0]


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
        except _MCAP_OR_OS_DAMAGE as exc:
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
            except _MCAP_OR_OS_DAMAGE as exc:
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
            except _MCAP_OR_OS_DAMAGE as exc:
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
