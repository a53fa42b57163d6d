"""Repair: keep every undamaged chunk (skip a damaged one and go on), rebuild the summary and
metadata.yaml. rosbag2's ``ros2 bag reindex`` only rebuilds metadata.yaml from intact storage
files; this also salvages files whose writer was killed or whose bytes were damaged."""

from __future__ import annotations

import dataclasses
import json
import shutil
import struct
from pathlib import Path
from typing import Any

from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, ChunkIndex, Message, MessageIndex, Metadata, Schema, Statistics
from mcap.stream_reader import breakup_chunk

from suspension_bags.errors import BagFormatError, BagWriteError
from suspension_bags.mcap_records import _MCAP_DAMAGE, MCAP_MAGIC, _chunk_record_end, _stream_of
from suspension_bags.metadata import (
    METADATA_FILE,
    REPAIRED_KEY,
    VERDICT_KEY,
    VERDICT_REASONS_KEY,
    TopicInfo,
    bag_metadata,
    load_metadata,
    read_custom_data,
    serialized_custom_data,
    write_metadata_yaml,
)
from suspension_bags.qos import parse_qos_profiles
from suspension_bags.reader import find_mcap_file
from suspension_bags.writer import BagWriter

_KNOWN_OPCODES = frozenset(int(o) for o in Opcode)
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
    lost: str | None = None  # what custom_data ``rig.repaired`` now says (None: nothing lost)
    repaired_from: Path | None = None  # ``out``: the bag read (left as it was); bag_dir is the new one


def _write_error(exc: OSError, fallback: Path, out: Path | None) -> BagWriteError:
    cause = exc.strerror or str(exc) or type(exc).__name__
    hint = ("choose a destination with room for it" if out is not None
            else "repair into another directory with `rig repair BAG --out DIR`; the bag is unchanged")
    return BagWriteError(f"cannot write {exc.filename or fallback}: {cause}; {hint}")


def lost_data_text(chunks_lost: int, messages_lost: int | None) -> str | None:
    """What a repair lost, for custom_data ``rig.repaired``; None when it lost nothing."""
    if chunks_lost == 0 and messages_lost == 0:
        return None
    messages = "an unknown number of messages" if messages_lost is None else f"{messages_lost} messages"
    return f"lost {chunks_lost} chunk(s), {messages}"


def mark_lost_data(custom: dict[str, str], lost: str) -> dict[str, str]:
    """custom_data of a bag a repair lost data of: ``rig.repaired`` says what (after what an earlier
    repair lost), and a stored verdict turns invalid with the loss as a reason, since the verdict
    was given on the complete bag and every reader (info, compare, the report) shows it."""
    out = dict(custom)
    earlier = out.get(REPAIRED_KEY, "").strip()
    out[REPAIRED_KEY] = f"{lost}; before that {earlier}" if earlier else lost
    if VERDICT_KEY in out:
        try:
            reasons = json.loads(out.get(VERDICT_REASONS_KEY) or "[]")
        except ValueError:
            reasons = None
        if not isinstance(reasons, list):
            reasons = [out.get(VERDICT_REASONS_KEY, "")]  # kept as text: nothing is dropped
        out[VERDICT_KEY] = "invalid"
        out[VERDICT_REASONS_KEY] = json.dumps([*reasons, f"repair {lost}"])
    return out


def _surviving_custom_data(bag_dir: Path, scan: McapScan) -> tuple[dict[str, str], str, str]:
    """custom_data for the rebuilt metadata.yaml: the old metadata.yaml's when it still reads
    (it has what was annotated after the recording), else the MCAP's ``rosbag2`` metadata record
    (what the recorder knew at close). Returns (custom_data, state of metadata.yaml, source)."""
    state = "missing"
    if (bag_dir / METADATA_FILE).is_file():
        try:
            return read_custom_data(bag_dir), "ok", METADATA_FILE
        except BagFormatError as exc:
            state = "broken (" + str(exc).split(" ", 1)[1].split(";", 1)[0] + ")"
    serialized = scan.metadata_records.get("rosbag2", {}).get("serialized_metadata")
    custom = serialized_custom_data(serialized) if serialized else None
    if custom is not None:
        return custom, state, "the MCAP's rosbag2 record"
    return {}, state, "none"


def _recorded_message_count(bag_dir: Path) -> int | None:
    """The message count metadata.yaml gives (written when the bag was closed), None if unknown."""
    try:
        count = load_metadata(bag_dir).get("message_count")
    except BagFormatError:
        return None
    return count if isinstance(count, int) and count >= 0 else None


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


def repair_bag(bag: Path | str, *, keep_backup: bool = True, out: Path | str | None = None) -> RepairReport:
    """Recover a bag whose writer died or whose file is damaged: every undamaged chunk is kept
    (a damaged chunk is skipped and the scan goes on), the MCAP file is rewritten with a new
    summary and indexes, and metadata.yaml is rebuilt (custom_data kept from the old one, else
    from the MCAP's rosbag2 record). An intact file is kept byte for byte and only gets a new
    metadata.yaml. BagFormatError when nothing can be recovered.

    ``out``: write the repaired bag into this new (or empty) directory and leave ``bag`` as it is
    (a full disk or a read-only medium, where nothing more can be written). ``BagWriteError``, one
    line naming the file and the cause, when the repaired bag cannot be written."""
    out_dir = Path(out) if out is not None else None
    if out_dir is not None and out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise BagWriteError(f"--out {out_dir} exists and is not an empty directory: choose a new one")
    try:
        return _repair(bag, keep_backup, out_dir)
    except OSError as exc:
        raise _write_error(exc, out_dir or Path(bag), out_dir) from None


def _copy_intact(mcap_path: Path, out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / mcap_path.name
    shutil.copyfile(mcap_path, target)
    return target


def _repair(bag: Path | str, keep_backup: bool, out_dir: Path | None) -> RepairReport:
    try:  # the .mcap file itself: metadata.yaml may be the part that is broken
        bag_dir, mcap_path = find_mcap_file(bag, use_metadata=False)
    except BagFormatError as exc:
        raise BagFormatError(f"{exc}; nothing to repair") from None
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
    recorded = _recorded_message_count(bag_dir) if metadata_before == "ok" else None
    if recorded is not None and recorded > len(usable) and not scan.intact:
        # a file cut between chunks shows no damaged chunk, but metadata.yaml counted more
        messages_lost = max(messages_lost or 0, recorded - len(usable))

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
        if out_dir is not None:
            target = _copy_intact(mcap_path, out_dir)
            write_metadata_yaml(out_dir, metadata)
            return RepairReport(out_dir, target, True, scan.chunks_recovered, len(usable), 0, None, 0, 0,
                                metadata_before, source, repaired_from=bag_dir)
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

    lost = lost_data_text(chunks_lost, messages_lost)
    if lost is not None:
        custom = mark_lost_data(custom, lost)
    if out_dir is not None:
        metadata = _write_messages(out_dir, mcap_path.name, custom, topics, usable).close()
        return RepairReport(out_dir, out_dir / mcap_path.name, False, scan.chunks_recovered, len(usable),
                            scan.bytes_discarded, None, chunks_lost, messages_lost, metadata_before, source,
                            lost, repaired_from=bag_dir)
    tmp_dir = bag_dir / f".{mcap_path.stem}.repair"
    if tmp_dir.exists():
        shutil.rmtree(tmp_dir)
    try:
        writer = _write_messages(tmp_dir, mcap_path.name, custom, topics, usable)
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
        lost,
    )


def _write_messages(
    bag_dir: Path, file_name: str, custom: dict[str, str],
    topics: dict[int, tuple[TopicInfo, str, dict[str, str]]], usable: list[Message],
) -> BagWriter:
    """A new bag in ``bag_dir`` holding ``usable`` (not yet closed)."""
    writer = BagWriter(bag_dir, file_name=file_name, custom_data=custom)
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
    return writer
