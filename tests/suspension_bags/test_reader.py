"""suspension_bags.reader: BagReader decodes with the stored schemas; missing and corrupt bags are
clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from bag_fixtures import write_test_bag
from suspension_bags.errors import BagFormatError
from suspension_bags.reader import BagReader
from suspension_bags.repair import repair_bag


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


def test_one_lookup_from_a_bag_directory_to_its_mcap_file(tmp_path: Path) -> None:
    from suspension_bags.reader import find_mcap_file

    bag = tmp_path / "bag"
    write_test_bag(bag, n=3)
    mcap_file = bag / "bag_0.mcap"
    assert find_mcap_file(bag) == (bag, mcap_file) == find_mcap_file(mcap_file)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    with pytest.raises(BagFormatError, match="is not valid YAML"):
        find_mcap_file(bag)
    assert find_mcap_file(bag, use_metadata=False) == (bag, mcap_file)  # what the repair takes
    (bag / "other_0.mcap").write_bytes(mcap_file.read_bytes())
    with pytest.raises(BagFormatError, match=r"holds 2 \.mcap files \(one is needed\)"):
        find_mcap_file(bag, use_metadata=False)
    with pytest.raises(BagFormatError, match=r"holds 2 \.mcap files .*; nothing to repair"):
        repair_bag(bag)
