"""Deterministic content of a bag: what two runs of the same lockstep scenario must share
(messages and types without the fields that measure the wall clock or name the run), found by
walking each message's CDR with the schema stored in the bag."""

from __future__ import annotations

import dataclasses
import hashlib
import struct
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

from mcap.opcode import Opcode
from mcap.records import Chunk
from mcap.stream_reader import get_chunk_data_stream

from rig_runtime.rig_topics import PLANT_TIMING
from suspension_bags.definitions import DEFINITION_SEPARATOR
from suspension_bags.errors import BagFormatError, _one_line
from suspension_bags.mcap_records import _MCAP_OR_OS_DAMAGE, _chunk_record_end, _stream_of
from suspension_bags.reader import BagReader

# Topics and fields that measure the wall clock or name the run, not the simulation: a rerun of an
# unchanged scenario differs in them and nothing else (docs/bags.md lists them).
VOLATILE_TOPICS = frozenset({PLANT_TIMING})
VOLATILE_FIELDS: Mapping[str, frozenset[str]] = {
    "*": frozenset({"run_id"}),  # a fresh random id per run (every rig message)
    "suspension_interfaces/msg/ControllerStatus": frozenset({"compute_time"}),  # wall time in the law
    # the hop stamps: CLOCK_MONOTONIC of the controller's machine, different in every run
    "suspension_interfaces/msg/ValveCommand": frozenset({"state_taken_ns", "law_done_ns", "command_sent_ns"}),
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
        except _MCAP_OR_OS_DAMAGE as exc:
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
