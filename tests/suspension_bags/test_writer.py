"""suspension_bags.writer: bags written by BagWriter, read back by independent readers (rosbags,
mcap-ros2-support). No ROS processes: messages are serialized with rclpy's serializer."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore

from bag_fixtures import write_test_bag
from suspension_bags.errors import BagFormatError
from suspension_bags.writer import BagWriter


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


def test_writer_refuses_a_non_empty_directory(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "file").write_text("x")
    with pytest.raises(BagFormatError, match="already exists"):
        BagWriter(tmp_path / "bag")
