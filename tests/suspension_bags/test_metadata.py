"""suspension_bags.metadata: metadata.yaml version 9, equal to the MCAP channels, and the text the
committed bags hold."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from bag_fixtures import write_test_bag
from suspension_bags.metadata import load_metadata, metadata_yaml_text
from suspension_bags.qos import parse_qos_profiles

REPO = Path(__file__).resolve().parents[2]
COMMITTED_BAGS = sorted(p.parent for p in (REPO / "bags").rglob("metadata.yaml"))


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


@pytest.mark.parametrize("bag", COMMITTED_BAGS, ids=lambda p: str(p.relative_to(REPO / "bags")))
def test_the_committed_bags_hold_what_the_emitter_writes(bag: Path) -> None:
    # every committed metadata.yaml was written by the rig: writing its node again gives its bytes
    assert (bag / "metadata.yaml").read_text(encoding="utf-8") == metadata_yaml_text(load_metadata(bag))


def test_custom_data_reads_back_as_text_in_yaml_1_1_and_1_2(tmp_path: Path) -> None:
    from ruamel.yaml import YAML  # what rosbags reads metadata.yaml with (YAML 1.2)

    from suspension_bags.metadata import annotate_bag, read_custom_data

    bag = tmp_path / "bag"
    write_test_bag(bag, n=5)
    tricky = {
        "exponent": "1e9", "hex": "0x1f", "empty": "", "yes": "yes", "null": "null", "tilde": "~",
        "spaced": "a b", "unicode": "θ = αA", "reasons": '["travel over 0.08 m", "late: 3"]',
        "long": "x" * 300, "colon": "key: value", "comment": "#1", "dash": "-",
    }  # fmt: skip
    annotate_bag(bag, tricky)
    text = (bag / "metadata.yaml").read_text(encoding="utf-8")
    expected = {"case": "test", **tricky}
    assert read_custom_data(bag) == expected
    assert yaml.safe_load(text)["rosbag2_bagfile_information"]["custom_data"] == expected
    assert YAML(typ="safe").load(text)["rosbag2_bagfile_information"]["custom_data"] == expected
    assert "x" * 300 in text  # one line: no folding


def test_the_mcap_rosbag2_record_holds_the_same_custom_data(tmp_path: Path) -> None:
    from suspension_bags.metadata import serialized_custom_data

    bag = tmp_path / "bag"
    write_test_bag(bag, n=3)
    with open(bag / "bag_0.mcap", "rb") as stream:
        records = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    assert serialized_custom_data(records["rosbag2"]["serialized_metadata"]) == {"case": "test"}
    assert serialized_custom_data("custom_data: [1, 2]\n") is None
    assert serialized_custom_data("{unclosed") is None
