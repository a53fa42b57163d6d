"""Playback timing and selection (pure): what the player publishes, under which name, when."""

from __future__ import annotations

from pathlib import Path

import pytest

from bag_fixtures import write_test_bag
from suspension_bags.errors import BagFormatError
from suspension_bags.playback import PlaybackPlan, parse_remaps
from suspension_bags.reader import BagReader


@pytest.fixture
def reader(tmp_path: Path):
    write_test_bag(tmp_path / "bag", n=100)  # log times k ms on /header, /array, /clock
    with BagReader(tmp_path / "bag") as r:
        yield r


def test_wall_offsets_follow_rate_and_start_offset(reader) -> None:
    plan = PlaybackPlan.create(reader, rate=2.0, start_offset=0.010)
    assert plan.start_time == 10_000_000
    assert plan.wall_offset(10_000_000) == 0.0
    assert plan.wall_offset(50_000_000) == pytest.approx(0.020)
    assert plan.bag_time_at(0.020) == 50_000_000
    first = next(reader.messages(plan.bag_topics, start_time=plan.start_time))
    assert first.log_time == 10_000_000


def test_selection_remap_and_clock(reader) -> None:
    plan = PlaybackPlan.create(
        reader, topics=["/header", "/clock"], remaps={"/header": "/h2"}, drop_bag_clock=True
    )
    assert dict(plan.topic_map) == {"/header": "/h2"}
    assert sorted(PlaybackPlan.create(reader).topic_map) == ["/array", "/clock", "/header"]


def test_bad_requests_are_clear_errors(reader) -> None:
    with pytest.raises(BagFormatError, match="has no topic /nope"):
        PlaybackPlan.create(reader, topics=["/nope"])
    with pytest.raises(BagFormatError, match="remap of /nope"):
        PlaybackPlan.create(reader, remaps={"/nope": "/x"})
    with pytest.raises(ValueError, match="rate must be > 0"):
        PlaybackPlan.create(reader, rate=0.0)
    with pytest.raises(ValueError, match="start_offset"):
        PlaybackPlan.create(reader, start_offset=-1.0)
    with pytest.raises(BagFormatError, match="nothing to play"):
        PlaybackPlan.create(reader, topics=["/clock"], drop_bag_clock=True)
    assert parse_remaps(["/a:=/b"]) == {"/a": "/b"}
    with pytest.raises(ValueError, match="/from:=/to"):
        parse_remaps(["a:=b"])
