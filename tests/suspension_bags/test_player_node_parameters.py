"""The player's parameter table: its bounds are the playback plan's, and ``-h`` prints it."""

from __future__ import annotations

import pytest

from rig_runtime.node_parameters import spec_table
from suspension_bags.player_node_parameters import PLAYER_NODE_PARAMETERS

SPECS = spec_table(PLAYER_NODE_PARAMETERS)


def test_the_table_refuses_what_the_plan_would() -> None:
    assert SPECS["rate"].validate(0.0) == "rate must be > 0, got 0.0"
    assert SPECS["start_offset"].validate(-1.0) == "start_offset must be >= 0, got -1.0"
    assert SPECS["clock_rate"].validate(-1.0) == "clock_rate must be >= 0, got -1.0"
    assert SPECS["topics"].check(["/a"]) == ("/a",) and SPECS["remap"].kind == "str_array"
    assert all(s.read_only for s in PLAYER_NODE_PARAMETERS)


def test_help_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    from suspension_bags import player_node

    assert player_node.main(["player_node", "--help", "--ros-args", "-p", "bag:=x"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Player node: republishes a rosbag2 MCAP bag")
    for spec in PLAYER_NODE_PARAMETERS:
        assert f"\n  {spec.name} ({spec.kind}, default " in out
