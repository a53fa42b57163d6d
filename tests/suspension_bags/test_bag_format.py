"""rosbag2 MCAP bags written by bag_format, read back by independent readers (rosbags, mcap-ros2).

No ROS processes: messages are serialized with rclpy's serializer (std_msgs, rosgraph_msgs).
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore

from bag_fixtures import ARRAY, CLOCK, HEADER, header_message, write_test_bag
from suspension_bags.definitions import (
    _interface_file,
    definition_starts_with_stamp,
    header_stamp_ns,
    message_definition,
    type_description_hash,
)
from suspension_bags.errors import BagFormatError
from suspension_bags.qos import QosProfile, parse_qos_profiles, qos_profiles_yaml
from suspension_bags.reader import BagReader
from suspension_bags.repair import repair_bag
from suspension_bags.writer import BagWriter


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


def test_qos_yaml_is_yaml_cpp_layout_and_round_trips() -> None:
    profile = QosProfile(history="keep_last", depth=7, reliability="best_effort", deadline_ns=1_500_000_000)
    text = qos_profiles_yaml([profile, QosProfile()])
    assert text.startswith("- history: keep_last\n  depth: 7\n  reliability: best_effort\n")
    assert "  deadline:\n    sec: 1\n    nsec: 500000000\n" in text
    assert parse_qos_profiles(text) == [profile, QosProfile()]
    # older bags store integer policies (metadata version <= 8)
    legacy = yaml.safe_dump([{"history": 1, "depth": 5, "reliability": 2, "durability": 1, "liveliness": 1}])
    parsed = parse_qos_profiles(legacy)[0]
    assert (parsed.history, parsed.reliability, parsed.durability) == (
        "keep_last",
        "best_effort",
        "transient_local",
    )


def test_metadata_yaml_is_version_9_and_matches_the_mcap_channels(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    write_test_bag(bag, n=50)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag_0.mcap"]
    assert info["message_count"] == 150
    assert info["starting_time"] == {"nanoseconds_since_epoch": 0}
    assert info["duration"] == {"nanoseconds": 49_000_000}
    assert info["files"] == [
        {
            "path": "bag_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": 0},
            "duration": {"nanoseconds": 49_000_000},
            "message_count": 150,
        }
    ]
    assert info["custom_data"] == {"case": "test"}
    assert info["ros_distro"] == "jazzy"
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    with open(bag / "bag_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert all(
            c.schema_id and summary.schemas[c.schema_id].encoding == "ros2msg" for c in channels.values()
        )
        metadata_records = {m.name: m.metadata for m in reader.iter_metadata()}
        assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)
    assert "serialized_metadata" in metadata_records["rosbag2"]
    for entry in info["topics_with_message_count"]:
        topic = entry["topic_metadata"]
        assert entry["message_count"] == 50
        assert topic["serialization_format"] == "cdr"
        channel = channels[topic["name"]]
        # rosbags reads nothing if these differ: the list in metadata.yaml is the channel's YAML.
        assert parse_qos_profiles(topic["offered_qos_profiles"]) == parse_qos_profiles(
            channel.metadata["offered_qos_profiles"]
        )
        assert topic["type_description_hash"] == channel.metadata["topic_type_hash"]
    hashes = {
        e["topic_metadata"]["name"]: e["topic_metadata"]["type_description_hash"]
        for e in info["topics_with_message_count"]
    }
    assert hashes["/header"].startswith("RIHS01_")


def test_independent_readers_decode_every_message(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    sent = write_test_bag(bag, n=300)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    got: dict[str, list[bytes]] = {t: [] for t in sent}
    with RosbagsReader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {t: 300 for t in sent}
        last = -1
        for connection, timestamp, raw in reader.messages():
            assert timestamp >= last
            last = timestamp
            decoded = typestore.deserialize_cdr(raw, connection.msgtype)
            got[connection.topic].append(bytes(raw))
            if connection.topic == "/header":
                assert decoded.frame_id == f"frame {len(got['/header']) - 1}"
    assert got == sent
    with open(bag / "bag_0.mcap", "rb") as stream:
        decoded = list(make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    arrays = [list(m.decoded_message.data) for m in decoded if m.channel.topic == "/array"]
    assert arrays == [[float(k), 0.5 * k] for k in range(300)]
    headers = [m for m in decoded if m.channel.topic == "/header"]
    assert [m.message.log_time for m in headers] == [k * 1_000_000 for k in range(300)]
    assert headers[123].decoded_message.frame_id == "frame 123"


def test_bag_reader_decodes_with_the_stored_schemas(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    write_test_bag(bag, n=20)
    with BagReader(bag) as reader:
        assert reader.message_count == 60
        assert reader.custom_data == {"case": "test"}
        frames = [decoded.frame_id for _m, decoded in reader.decoded(["/header"])]
        with pytest.raises(BagFormatError, match="has no topic /nope"):
            list(reader.messages(["/nope"]))
    assert frames == [f"frame {k}" for k in range(20)]


def test_stamp_detection_and_parsing() -> None:
    assert definition_starts_with_stamp(message_definition(HEADER))
    assert definition_starts_with_stamp(message_definition(CLOCK))
    assert definition_starts_with_stamp("# c\nuint8 A=1\nstd_msgs/Header header\nfloat64 x\n")
    assert not definition_starts_with_stamp(message_definition(ARRAY))
    assert header_stamp_ns(header_message(1234)) == 1_234_000_000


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


def test_missing_and_corrupt_bags_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(BagFormatError, match="does not exist"):
        BagReader(tmp_path / "nothing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagFormatError, match="not a bag"):
        BagReader(empty)
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "garbage_0.mcap").write_bytes(b"this is not an mcap file at all" * 10)
    with pytest.raises(BagFormatError, match="incomplete or corrupt"):
        BagReader(garbage)
    with pytest.raises(BagFormatError, match="not an MCAP file"):
        repair_bag(garbage)


def test_writer_refuses_a_non_empty_directory(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "file").write_text("x")
    with pytest.raises(BagFormatError, match="already exists"):
        BagWriter(tmp_path / "bag")
