"""Message definitions (ros2msg schema text) and type hashes from the installed interface packages,
and the leading header stamp of a stamped message's CDR.

The schema text is what rosbag2's ``LocalMessageDefinitionSource`` stores: the ``.msg`` text
followed by every dependency depth first, each once, after a line of 80 ``=`` and a line
``MSG: <type as written in the field>``.
"""

from __future__ import annotations

import json
import os
import re
import struct
import sys
from pathlib import Path
from typing import Callable

from suspension_bags.errors import BagFormatError

SCHEMA_ENCODING = "ros2msg"
DEFINITION_SEPARATOR = "=" * 80
_PRIMITIVE_TYPES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string".split()
)
# rosbag2's MSG_FIELD_TYPE_REGEX: the field type at the start of every definition line.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$")


def _ament_prefixes() -> list[str]:
    """AMENT_PREFIX_PATH's prefixes as the ament index reads them; none when it is unset or empty."""
    try:
        from ament_index_python.search_paths import get_search_paths
    except ImportError:  # it comes with rclpy; the bag format itself works without ROS
        return []
    try:
        return get_search_paths()
    except OSError:  # EnvironmentError: AMENT_PREFIX_PATH unset or empty
        return []


def share_directories() -> list[Path]:
    """Install prefixes' ``share`` dirs to search: AMENT_PREFIX_PATH, then this Python's prefix.

    The pip/venv setup installs the interface packages into the venv without sourcing a ROS
    setup file, so AMENT_PREFIX_PATH may be unset there: this Python's prefix and VIRTUAL_ENV
    are searched after it."""
    prefixes = [*_ament_prefixes(), sys.prefix, os.environ.get("VIRTUAL_ENV", "")]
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
