"""suspension_bags.definitions: schema text as rosbag2 stores it, type hashes, header stamps."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from bag_fixtures import ARRAY, CLOCK, HEADER, header_message
from suspension_bags.definitions import (
    _interface_file,
    definition_starts_with_stamp,
    header_stamp_ns,
    message_definition,
    share_directories,
    type_description_hash,
)
from suspension_bags.errors import BagFormatError


def test_message_definition_has_dependencies_depth_first_once() -> None:
    texts = {
        "pkg/msg/Top": "pkg/B b\nother/C c\nfloat64 x\n",
        "pkg/B": "D d\nuint8 y\n",
        "other/C": "pkg/D d2\nstring s\n",
        "pkg/D": "int32 z\n",
    }
    text = message_definition("pkg/msg/Top", load=lambda name: texts[name])
    separator = "\n" + "=" * 80 + "\n"
    parts = text.split(separator)
    # rosbag2 order: dependencies sorted, each followed at once by its own (depth first), D once.
    assert parts[0] == texts["pkg/msg/Top"]
    assert [p.splitlines()[0] for p in parts[1:]] == ["MSG: other/C", "MSG: pkg/D", "MSG: pkg/B"]
    assert parts[2] == "MSG: pkg/D\n" + texts["pkg/D"]
    assert text.count("MSG: pkg/D") == 1


def test_installed_definition_of_header_includes_time() -> None:
    text = message_definition(HEADER)
    assert text.startswith(Path(_interface_file(HEADER, ".msg")).read_text())
    assert "\n" + "=" * 80 + "\nMSG: builtin_interfaces/Time\n" in text
    assert "int32 sec" in text and "uint32 nanosec" in text
    assert type_description_hash(HEADER).startswith("RIHS01_")


def test_unknown_type_is_a_clear_error() -> None:
    with pytest.raises(BagFormatError, match="no .msg definition found for nope_msgs/msg/Nothing"):
        message_definition("nope_msgs/msg/Nothing")


def test_stamp_detection_and_parsing() -> None:
    assert definition_starts_with_stamp(message_definition(HEADER))
    assert definition_starts_with_stamp(message_definition(CLOCK))
    assert definition_starts_with_stamp("# c\nuint8 A=1\nstd_msgs/Header header\nfloat64 x\n")
    assert not definition_starts_with_stamp(message_definition(ARRAY))
    assert header_stamp_ns(header_message(1234)) == 1_234_000_000


def test_share_directories_are_the_ament_prefixes_then_this_python_and_the_venv(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    first, second, empty, venv = (tmp_path / n for n in ("first", "second", "empty", "venv"))
    for prefix in (first, second, venv):
        (prefix / "share").mkdir(parents=True)
    empty.mkdir()  # a prefix without share/ is skipped
    ament = os.pathsep.join(map(str, (second, tmp_path / "missing", empty, first, second)))
    monkeypatch.setenv("AMENT_PREFIX_PATH", ament)
    monkeypatch.setenv("VIRTUAL_ENV", str(venv))
    python_share = Path(sys.prefix) / "share"
    after = [python_share] if python_share.is_dir() else []
    assert share_directories() == [second / "share", first / "share", *after, venv / "share"]
    # the pip/venv setup: no AMENT_PREFIX_PATH, the venv's share is still searched
    monkeypatch.delenv("AMENT_PREFIX_PATH")
    assert share_directories() == [*after, venv / "share"]
    monkeypatch.setenv("AMENT_PREFIX_PATH", "")
    assert share_directories() == [*after, venv / "share"]
