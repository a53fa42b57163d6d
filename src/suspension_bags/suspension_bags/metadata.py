"""metadata.yaml (``rosbag2_bagfile_information``, version 9): built from the topics and counts,
written atomically, and loaded: the one place a bag's metadata.yaml is parsed. Also the
``custom_data`` entries (read, annotate after the recording, parse ``key=value``)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from suspension_bags.errors import BagFormatError, _repair_hint
from suspension_bags.qos import QosProfile
from suspension_bags.yaml_style import dump_yaml

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
# custom_data keys of the rig's runs: the launcher's verdict, and what a repair lost (a bag that
# lost data is no complete record of its run, whatever the verdict said before)
VERDICT_KEY = "rig.verdict"
VERDICT_REASONS_KEY = "rig.verdict_reasons"
REPAIRED_KEY = "rig.repaired"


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
    return dump_yaml({"rosbag2_bagfile_information": dict(metadata)})


def serialized_metadata_text(metadata: Mapping[str, Any]) -> str:
    """The ``serialized_metadata`` of the MCAP's ``rosbag2`` metadata record: the same node
    without the wrapper."""
    return dump_yaml(dict(metadata))


def write_metadata_yaml(bag_dir: Path, metadata: Mapping[str, Any]) -> Path:
    """Write ``metadata.yaml`` atomically (a reader never sees half a file)."""
    path = Path(bag_dir) / METADATA_FILE
    tmp = path.with_suffix(".yaml.tmp")
    try:
        tmp.write_text(metadata_yaml_text(metadata), encoding="utf-8")
        tmp.replace(path)
    except OSError:
        try:
            tmp.unlink(missing_ok=True)  # a full disk: no half file left behind
        except OSError:
            pass  # a read-only destination: nothing was written either
        raise
    return path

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

def serialized_custom_data(text: str) -> dict[str, str] | None:
    """``custom_data`` of a ``serialized_metadata`` text (the MCAP's ``rosbag2`` record), None when
    the text is no YAML mapping with a custom_data mapping (a damaged or foreign record)."""
    import yaml

    try:
        node = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    custom = node.get("custom_data") if isinstance(node, dict) else None
    if not isinstance(custom, dict):
        return None
    return {str(k): str(v) for k, v in custom.items()}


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
