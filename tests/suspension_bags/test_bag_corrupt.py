"""Corrupt bags: one line on stderr and exit 2 in `rig info`, `compare`, `play` (and `repair` when
it cannot repair), never a traceback; the reader raises BagFormatError naming the file and the fix."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader

from bag_fixtures import load_definition, write_simulation_bag
from quarter_car_plant.parameters import PlantParameters
from suspension_bags.errors import BagFormatError
from suspension_bags.metadata import read_custom_data
from suspension_bags.reader import BagReader
from suspension_bags.writer import BagWriter
from suspension_controllers.registry import make_controller
from suspension_rig.cli import main
from suspension_sim.simulator import simulate

READ_VERBS = ("info", "compare", "play")


def small_chunk_copy(source: Path, target: Path, chunk_size: int = 4096) -> Path:
    """``source`` rewritten with small chunks (many chunks from a short run), custom_data kept."""
    with BagReader(source) as reader:
        writer = BagWriter(
            target, chunk_size=chunk_size, custom_data=reader.custom_data, definition_loader=load_definition
        )
        for topic in reader.topics.values():
            writer.add_topic(topic.info, definition=topic.definition, channel_metadata=topic.channel_metadata)
        for message in reader.messages():
            writer.write(message.topic, message.log_time, message.data, message.publish_time)
        writer.close()
    return target


@pytest.fixture(scope="module")
def rig_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A rig bag of a short backstepping run in 12+ zstd chunks."""
    root = tmp_path_factory.mktemp("corrupt")
    result = simulate(make_controller("backstepping", PlantParameters(), gain_set="rig_1khz"), duration=0.3)
    write_simulation_bag(root / "source", result, custom_data={"case": "corrupt"})
    bag = small_chunk_copy(root / "source", root / "bag")
    with BagReader(bag) as reader:
        assert reader.chunk_count >= 12
    return bag


def copy_bag(source: Path, target: Path) -> Path:
    shutil.copytree(source, target)
    return target


def mcap_of(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def chunk_offsets(path: Path) -> list[tuple[int, int]]:
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    return sorted((ci.chunk_start_offset, ci.chunk_length) for ci in summary.chunk_indexes)


def flip_byte_in_chunk(bag: Path, chunk: int) -> int:
    """Flip one byte in the middle of the compressed payload of chunk ``chunk`` (0-based)."""
    path = mcap_of(bag)
    start, length = chunk_offsets(path)[chunk]
    data = bytearray(path.read_bytes())
    where = start + length - length // 3  # inside the compressed records, past the chunk header
    data[where] ^= 0x5A
    path.write_bytes(bytes(data))
    return where


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line(code: int, err: str, verb: str, *needles: str) -> str:
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith(f"rig {verb}: error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def every_read_verb(capsys, bag: Path, out: Path, *needles: str) -> None:
    for verb in READ_VERBS:
        extra = ["--out", str(out)] if verb == "compare" else []
        code, _out, err = run_cli(capsys, verb, str(bag), *extra)
        assert_one_line(code, err, verb, *needles)


def test_the_intact_bag_reads_in_every_verb(capsys, rig_bag: Path, tmp_path: Path) -> None:
    code, out, err = run_cli(capsys, "info", str(rig_bag))
    assert code == 0 and "Messages:" in out, err
    code, out, err = run_cli(capsys, "compare", str(rig_bag), "--out", str(tmp_path / "o"))
    assert code == 0 and "| backstepping | unknown |" in out, out + err  # an old bag: no verdict


def test_a_damaged_chunk_is_found_by_info_compare_and_play(capsys, rig_bag: Path, tmp_path: Path) -> None:
    bag = copy_bag(rig_bag, tmp_path / "damaged")
    flip_byte_in_chunk(bag, 6)
    # the summary is intact, so only reading the chunk finds the damage: info checks every chunk
    with BagReader(bag) as reader:
        with pytest.raises(BagFormatError, match=r"damaged chunk \(chunk 7 of"):
            reader.verify()
        with pytest.raises(BagFormatError, match="rig repair"):
            list(reader.messages())
    every_read_verb(capsys, bag, tmp_path / "o", mcap_of(bag).name, f"rig repair {bag}", "damaged chunk")


def test_a_truncated_mcap(capsys, rig_bag: Path, tmp_path: Path) -> None:
    bag = copy_bag(rig_bag, tmp_path / "cut")
    path = mcap_of(bag)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    every_read_verb(capsys, bag, tmp_path / "o", "incomplete or corrupt", f"rig repair {bag}")


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"rosbag2_bagfile_information:\n  version: 9\n  custom_data:\n    note: caf\xe9\n", "is not UTF-8"),
        (b"rosbag2_bagfile_information: [unclosed\n", "is not valid YAML"),
        (b"- just\n- a list\n", "is not rosbag2 metadata"),
        (b"rosbag2_bagfile_information:\n  relative_file_paths: 7\n", "relative_file_paths"),
        (
            b"rosbag2_bagfile_information:\n  relative_file_paths: [bag_0.mcap]\n  custom_data: [1, 2]\n",
            "custom_data is not a mapping",
        ),
        (b"", "is not rosbag2 metadata"),
    ],
)
def test_broken_metadata_yaml(capsys, rig_bag: Path, tmp_path: Path, content: bytes, needle: str) -> None:
    bag = copy_bag(rig_bag, tmp_path / "meta")
    (bag / "metadata.yaml").write_bytes(content)
    every_read_verb(capsys, bag, tmp_path / "o", "metadata.yaml", needle, f"rig repair {bag}")
    with pytest.raises(BagFormatError, match=needle):
        read_custom_data(bag)


def test_an_empty_directory_and_a_missing_path(capsys, tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    every_read_verb(capsys, empty, tmp_path / "o", "is an empty directory")
    code, _out, err = run_cli(capsys, "repair", str(empty))
    assert_one_line(code, err, "repair", "empty directory", "nothing to repair")
    missing = tmp_path / "missing"
    every_read_verb(capsys, missing, tmp_path / "o", "does not exist")
    code, _out, err = run_cli(capsys, "repair", str(missing))
    assert_one_line(code, err, "repair", "does not exist")


def test_repair_refuses_what_it_cannot_repair(capsys, rig_bag: Path, tmp_path: Path) -> None:
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "garbage_0.mcap").write_bytes(b"not an mcap file" * 20)
    code, _out, err = run_cli(capsys, "repair", str(garbage))
    assert_one_line(code, err, "repair", "not an MCAP file", "nothing to repair")
    # the header survives, every chunk is cut or damaged: nothing to recover
    first = tmp_path / "first"
    first.mkdir()
    data = mcap_of(rig_bag).read_bytes()
    start, length = chunk_offsets(mcap_of(rig_bag))[0]
    (first / "bag_0.mcap").write_bytes(data[: start + length // 2])
    code, _out, err = run_cli(capsys, "repair", str(first))
    assert_one_line(code, err, "repair", "no undamaged chunk", "nothing to repair")
    assert (first / "bag_0.mcap").stat().st_size == start + length // 2  # left as it was
