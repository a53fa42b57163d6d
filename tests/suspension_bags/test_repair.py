"""`rig repair` recovers every undamaged chunk (a damaged one is skipped and the scan goes on),
says what it recovered and lost, and rebuilds a broken or missing metadata.yaml from the MCAP;
the independent readers rosbags and mcap-ros2-support read every repaired bag."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader

from bag_fixtures import write_test_bag
from suspension_bags.errors import BagFormatError
from suspension_bags.metadata import annotate_bag, read_custom_data
from suspension_bags.reader import BagReader
from suspension_bags.repair import lost_data_text, mark_lost_data, repair_bag
from suspension_rig.cli import main

CHUNK = 2048


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, list[bytes]]]:
    root = tmp_path_factory.mktemp("repair")
    sent = write_test_bag(root / "bag", n=400, chunk_size=CHUNK)
    return root / "bag", sent


def chunks(path: Path) -> list[tuple[int, int, int]]:
    """(offset, length, messages) of every chunk, in file order."""
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    out = []
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        count = len(_chunk_messages(path, ci.chunk_start_offset))
        out.append((ci.chunk_start_offset, ci.chunk_length, count))
    return out


def _chunk_messages(path: Path, offset: int) -> list[tuple[int, int]]:
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    with open(path, "rb") as stream:
        stream.seek(offset)
        record = next(StreamReader(stream, skip_magic=True, emit_chunks=True).records)
    assert isinstance(record, Chunk)
    return [(m.channel_id, m.log_time) for m in breakup_chunk(record) if isinstance(m, Message)]


def copy_of(bag: Path, target: Path) -> Path:
    shutil.copytree(bag, target)
    return target


def independent_read(bag: Path) -> dict[str, list[bytes]]:
    """Every message by topic, read by rosbags; mcap-ros2-support must decode the same count."""
    got: dict[str, list[bytes]] = {}
    with RosbagsReader(bag) as reader:
        for connection, _t, raw in reader.messages():
            got.setdefault(connection.topic, []).append(bytes(raw))
    with open(next(bag.glob("*.mcap")), "rb") as stream:
        decoded = list(make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert len(decoded) == sum(len(v) for v in got.values())
    return got


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_one_flipped_byte_in_chunk_7_of_12_loses_only_that_chunk(capsys, source, tmp_path: Path) -> None:
    bag_dir, sent = source
    layout = chunks(bag_dir / "bag_0.mcap")
    assert len(layout) >= 12
    bag = copy_of(bag_dir, tmp_path / "bag")
    path = bag / "bag_0.mcap"
    offset, length, lost = layout[6]
    data = bytearray(path.read_bytes())
    data[offset + length - length // 3] ^= 0x01  # one bit, inside the compressed records
    path.write_bytes(bytes(data))
    with open(bag_dir / "bag_0.mcap", "rb") as stream:
        topic_of = {c.id: c.topic for c in make_reader(stream).get_summary().channels.values()}
    lost_keys = {(topic_of[c], t) for c, t in _chunk_messages(bag_dir / "bag_0.mcap", offset)}

    code, out, err = run_cli(capsys, "repair", str(bag))
    assert code == 0, err
    total = sum(len(v) for v in sent.values())
    assert f"recovered {total - lost} messages in {len(layout) - 1} complete chunks" in out, out
    assert f"lost 1 damaged or cut chunk(s) with {lost} messages" in out, out
    assert (bag / "bag_0.mcap.damaged").read_bytes() == bytes(data)
    got = independent_read(bag)
    for topic, messages in sent.items():  # every message except the damaged chunk's, in order
        expected = [m for k, m in enumerate(messages) if (topic, k * 1_000_000) not in lost_keys]
        assert got[topic] == expected
    assert sum(len(v) for v in got.values()) == total - lost
    # the bag says it is no complete record any more (a verdict of the run would turn invalid)
    assert read_custom_data(bag) == {"case": "test", "rig.repaired": f"lost 1 chunk(s), {lost} messages"}
    assert "custom_data rig.repaired records the loss: the run reads as invalid" in out, out
    code, out, err = run_cli(capsys, "info", str(bag))
    assert code == 0, err
    assert f"rig.repaired=lost 1 chunk(s), {lost} messages" in out, out


def test_damaged_lengths_and_a_cut_end_are_skipped_too(source, tmp_path: Path) -> None:
    bag_dir, sent = source
    layout = chunks(bag_dir / "bag_0.mcap")
    bag = copy_of(bag_dir, tmp_path / "bag")
    path = bag / "bag_0.mcap"
    data = bytearray(path.read_bytes())
    (first_offset, _l, first_count), (offset3, _l3, count3) = layout[1], layout[3]
    data[first_offset + 1 + 3] ^= 0x40  # the record length of chunk 2: the scan must search onwards
    data[offset3 + 9 + 8 + 8 + 8] ^= 0x10  # the stored CRC of chunk 4: its records fail the check
    last_offset, last_length, last_count = layout[-1]
    path.write_bytes(bytes(data[: last_offset + last_length // 2]))  # and the last chunk cut
    report = repair_bag(bag)
    assert not report.was_complete
    assert report.chunks_recovered == len(layout) - 3
    expected = sum(len(v) for v in sent.values()) - first_count - count3 - last_count
    # the cut chunk's count is not in the file, but metadata.yaml's total says what is gone
    assert report.chunks_lost == 3 and report.messages_lost == first_count + count3 + last_count
    assert report.messages_recovered == expected
    got = independent_read(bag)
    assert sum(len(v) for v in got.values()) == expected
    (bag / "metadata.yaml").unlink()  # without it (a killed recorder), the count is unknown
    shutil.copy(bag / "bag_0.mcap.damaged", path)
    again = repair_bag(bag, keep_backup=False)
    assert again.chunks_lost == 3 and again.messages_lost is None


def test_a_broken_metadata_yaml_is_rebuilt_from_an_intact_mcap(capsys, source, tmp_path: Path) -> None:
    bag_dir, _sent = source
    for name, content in (
        ("non_utf8", b"rosbag2_bagfile_information:\n  custom_data: {x: caf\xe9}\n"),
        ("unparseable", b"rosbag2_bagfile_information: [oops\n"),
        ("wrong_shape", b"rosbag2_bagfile_information: 3\n"),
    ):
        bag = copy_of(bag_dir, tmp_path / name)
        before = (bag / "bag_0.mcap").read_bytes()
        (bag / "metadata.yaml").write_bytes(content)
        code, out, err = run_cli(capsys, "repair", str(bag))
        assert code == 0, err
        assert "complete, every chunk undamaged" in out and "metadata.yaml rebuilt (it was broken" in out, out
        assert "custom_data from the MCAP's rosbag2 record" in out
        assert (bag / "bag_0.mcap").read_bytes() == before  # an intact file is kept byte for byte
        assert read_custom_data(bag) == {"case": "test"}  # what the writer stored
        fresh = yaml.safe_load((bag_dir / "metadata.yaml").read_text())
        rebuilt = yaml.safe_load((bag / "metadata.yaml").read_text())
        assert rebuilt == fresh  # the same metadata the writer wrote
        assert sum(len(v) for v in independent_read(bag).values()) == 1200


def test_annotations_survive_a_repair(source, tmp_path: Path) -> None:
    bag_dir, _sent = source
    bag = copy_of(bag_dir, tmp_path / "annotated")
    annotate_bag(bag, {"rig.verdict": "valid", "rig.verdict_reasons": "[]"})
    path = bag / "bag_0.mcap"
    path.write_bytes(path.read_bytes()[: path.stat().st_size * 2 // 3])
    report = repair_bag(bag, keep_backup=False)
    assert report.backup is None and not (bag / "bag_0.mcap.damaged").exists()
    assert report.lost == f"lost 0 chunk(s), {400 * len(_sent) - report.messages_recovered} messages"
    with BagReader(bag) as reader:  # kept, and the verdict given on the complete bag withdrawn
        assert reader.custom_data == {
            "case": "test",
            "rig.verdict": "invalid",
            "rig.verdict_reasons": json.dumps([f"repair {report.lost}"]),
            "rig.repaired": report.lost,
        }
        assert reader.verify() >= 1 and reader.message_count == report.messages_recovered > 0


def test_each_lossy_repair_is_recorded_and_keeps_the_verdicts_reasons() -> None:
    assert lost_data_text(0, 0) is None
    assert lost_data_text(2, None) == "lost 2 chunk(s), an unknown number of messages"
    first = mark_lost_data({"rig.verdict": "invalid", "rig.verdict_reasons": '["road lost"]'},
                           "lost 1 chunk(s), 45 messages")
    assert json.loads(first["rig.verdict_reasons"]) == ["road lost", "repair lost 1 chunk(s), 45 messages"]
    second = mark_lost_data(first, "lost 2 chunk(s), 7 messages")
    assert second["rig.repaired"] == "lost 2 chunk(s), 7 messages; before that lost 1 chunk(s), 45 messages"
    assert json.loads(second["rig.verdict_reasons"])[-1] == "repair lost 2 chunk(s), 7 messages"
    assert mark_lost_data({"case": "x"}, "lost 1 chunk(s), 3 messages") == {
        "case": "x", "rig.repaired": "lost 1 chunk(s), 3 messages"}  # no verdict: none is made up
    odd = mark_lost_data({"rig.verdict": "valid", "rig.verdict_reasons": "not json"},
                         "lost 1 chunk(s), 3 messages")
    assert odd["rig.verdict"] == "invalid"
    assert json.loads(odd["rig.verdict_reasons"]) == ["not json", "repair lost 1 chunk(s), 3 messages"]



def truncated_copy(source: Path, target_dir: Path, size: int) -> Path:
    target_dir.mkdir()
    data = source.read_bytes()[:size]
    (target_dir / source.name).write_bytes(data)
    return target_dir


@pytest.mark.parametrize("cut_fraction", [0.3, 0.77, 0.999])
def test_repair_keeps_every_complete_chunk(tmp_path: Path, cut_fraction: float) -> None:
    source_bag = tmp_path / "bag"
    sent = write_test_bag(source_bag, n=400, chunk_size=2048)
    mcap_file = source_bag / "bag_0.mcap"
    with open(mcap_file, "rb") as stream:
        summary = make_reader(stream).get_summary()
    data_end = max(
        ci.chunk_start_offset + ci.chunk_length + ci.message_index_length for ci in summary.chunk_indexes
    )
    cut = int(data_end * cut_fraction)
    # messages of the chunks that lie wholly before the cut (their message indexes may be cut)
    expected = sum(
        sum(len(v) for v in _chunk_message_counts(mcap_file, ci).values())
        for ci in summary.chunk_indexes
        if ci.chunk_start_offset + ci.chunk_length <= cut
    )
    assert 0 < expected < 1200 or cut_fraction > 0.99
    damaged = truncated_copy(mcap_file, tmp_path / "damaged", cut)
    with pytest.raises(BagFormatError, match="rig repair"):
        BagReader(damaged / "bag_0.mcap")
    report = repair_bag(damaged)
    assert not report.was_complete
    assert report.messages_recovered == expected
    assert (damaged / "bag_0.mcap.damaged").stat().st_size == cut
    with RosbagsReader(damaged) as reader:
        recovered: dict[str, list[bytes]] = {}
        for connection, _t, raw in reader.messages():
            recovered.setdefault(connection.topic, []).append(bytes(raw))
    assert sum(len(v) for v in recovered.values()) == expected
    for topic, messages in recovered.items():  # a prefix of what was written, in order
        assert messages == sent[topic][: len(messages)]


def _chunk_message_counts(path: Path, chunk_index) -> dict[int, list[int]]:
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    with open(path, "rb") as stream:
        stream.seek(chunk_index.chunk_start_offset)
        record = next(StreamReader(stream, skip_magic=True, emit_chunks=True).records)
    assert isinstance(record, Chunk)
    counts: dict[int, list[int]] = {}
    for item in breakup_chunk(record):
        if hasattr(item, "channel_id") and hasattr(item, "log_time"):
            counts.setdefault(item.channel_id, []).append(item.log_time)
    return counts


def test_repair_of_a_complete_bag_only_rewrites_metadata(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    write_test_bag(bag, n=30)
    before = (bag / "bag_0.mcap").read_bytes()
    (bag / "metadata.yaml").unlink()
    report = repair_bag(bag)
    assert report.was_complete and report.messages_recovered == 90
    assert (bag / "bag_0.mcap").read_bytes() == before
    with RosbagsReader(bag) as reader:
        assert reader.message_count == 90


def test_repair_out_writes_elsewhere_and_leaves_the_bag_as_it_was(capsys, tmp_path: Path) -> None:
    source_bag = tmp_path / "bag"
    sent = write_test_bag(source_bag, n=400, chunk_size=2048)
    mcap_file = source_bag / "bag_0.mcap"
    cut = truncated_copy(mcap_file, tmp_path / "cut", int(mcap_file.stat().st_size * 0.6))
    before = {p.name: p.read_bytes() for p in cut.iterdir()}
    code, out, _err = run_cli(capsys, "repair", str(cut), "--out", str(tmp_path / "fixed"))
    assert code == 0
    assert f"written to {tmp_path / 'fixed'}" in out and f"{cut} left as it was" in out
    assert {p.name: p.read_bytes() for p in cut.iterdir()} == before  # nothing written there
    got = independent_read(tmp_path / "fixed")
    assert 0 < len(got["/header"]) < 400
    assert got["/header"] == sent["/header"][: len(got["/header"])]  # every message from the first


def test_repair_out_of_an_intact_bag_copies_it(tmp_path: Path) -> None:
    write_test_bag(tmp_path / "bag", n=30, chunk_size=2048)
    report = repair_bag(tmp_path / "bag", out=tmp_path / "copy")
    assert report.was_complete and report.repaired_from == tmp_path / "bag"
    assert (tmp_path / "copy" / "bag_0.mcap").read_bytes() == (tmp_path / "bag" / "bag_0.mcap").read_bytes()
    assert len(independent_read(tmp_path / "copy")["/header"]) == 30


def test_repair_out_refuses_a_directory_in_use(tmp_path: Path) -> None:
    write_test_bag(tmp_path / "bag", n=10)
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "something").write_text("x")
    with pytest.raises(BagFormatError, match="is not an empty directory"):
        repair_bag(tmp_path / "bag", out=tmp_path / "used")


def test_repair_onto_a_full_disk_is_one_line_naming_the_file(capsys, monkeypatch, tmp_path: Path) -> None:
    import errno
    import os

    import suspension_bags.writer as writer_module

    source_bag = tmp_path / "bag"
    write_test_bag(source_bag, n=200, chunk_size=2048)
    mcap_file = source_bag / "bag_0.mcap"
    cut = truncated_copy(mcap_file, tmp_path / "cut", int(mcap_file.stat().st_size * 0.5))

    def no_space(_fd: int, _data: object) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(writer_module.os, "write", no_space)  # the bag writer's one way to the disk
    code, out, err = run_cli(capsys, "repair", str(cut))
    monkeypatch.undo()
    assert code != 0 and out == ""
    (line,) = err.strip().splitlines()
    assert "No space left on device" in line and "--out DIR" in line and str(cut) in line
    assert sorted(p.name for p in cut.iterdir()) == ["bag_0.mcap"]  # the bag is unchanged, no leftovers
