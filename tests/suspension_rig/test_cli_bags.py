"""The bag verbs of `rig`: info, repair, compare, and their errors (one line, exit code 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from bag_fixtures import write_simulation_bag, write_test_bag
from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.registry import make_controller
from suspension_rig.cli import main
from suspension_sim.simulator import simulate


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line_error(code: int, err: str, verb: str, text: str) -> None:
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"rig {verb}: error: ") and text in lines[0], err
    assert "Traceback" not in err


def test_help_of_every_bag_verb(capsys) -> None:
    for verb in ("record", "play", "info", "repair", "compare"):
        with pytest.raises(SystemExit) as exit_info:
            main([verb, "--help"])
        assert exit_info.value.code == 0
        assert f"usage: rig {verb}" in capsys.readouterr().out


def test_info_lists_topics_and_counts(capsys, tmp_path: Path) -> None:
    write_test_bag(tmp_path / "bag", n=25)
    code, out, _ = run(capsys, "info", str(tmp_path / "bag"))
    assert code == 0
    assert "Messages:          75" in out
    assert "Topic: /header | Type: std_msgs/msg/Header | Count: 25 | Serialization Format: cdr" in out
    assert "case=test" in out


def test_missing_corrupt_and_truncated_bags(capsys, tmp_path: Path) -> None:
    code, _, err = run(capsys, "info", str(tmp_path / "missing"))
    assert_one_line_error(code, err, "info", "does not exist")
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "corrupt_0.mcap").write_bytes(b"\x00" * 100)
    for verb in ("info", "play", "compare"):
        extra = ["--out", str(tmp_path / "o")] if verb == "compare" else []
        code, _, err = run(capsys, verb, str(corrupt), *extra)
        assert_one_line_error(code, err, verb, "incomplete or corrupt")
    code, _, err = run(capsys, "repair", str(corrupt))
    assert_one_line_error(code, err, "repair", "not an MCAP file")

    write_test_bag(tmp_path / "bag", n=200, chunk_size=2048)
    data = (tmp_path / "bag" / "bag_0.mcap").read_bytes()
    (tmp_path / "cut").mkdir()
    (tmp_path / "cut" / "bag_0.mcap").write_bytes(data[: len(data) // 2])
    code, _, err = run(capsys, "info", str(tmp_path / "cut"))
    assert_one_line_error(code, err, "info", "rig repair")
    code, out, _ = run(capsys, "repair", str(tmp_path / "cut"))
    assert code == 0 and "recovered" in out and "complete chunks" in out
    code, out, _ = run(capsys, "info", str(tmp_path / "cut"))
    assert code == 0


def test_play_rejects_unknown_topic_and_bad_remap_before_starting_ros(capsys, tmp_path: Path) -> None:
    write_test_bag(tmp_path / "bag", n=5)
    code, _, err = run(capsys, "play", str(tmp_path / "bag"), "--topics", "/nope")
    assert_one_line_error(code, err, "play", "has no topic /nope")
    code, _, err = run(capsys, "play", str(tmp_path / "bag"), "--remap", "/header=/x")
    assert_one_line_error(code, err, "play", "is not of the form /from:=/to")
    code, _, err = run(capsys, "play", str(tmp_path / "bag"), "--rate", "0")
    assert_one_line_error(code, err, "play", "rate must be > 0")


def test_compare_writes_outputs_and_needs_the_rig_topics(capsys, tmp_path: Path) -> None:
    params = PlantParameters()
    result = simulate(make_controller("backstepping", params, gain_set="rig_1khz"), duration=0.3)
    bag = write_simulation_bag(tmp_path / "bs", result)
    code, out, _ = run(capsys, "compare", str(bag), "--out", str(tmp_path / "out"), "--name", "fig")
    assert code == 0 and "| backstepping |" in out
    assert (tmp_path / "out" / "fig.png").stat().st_size > 0
    header = (tmp_path / "out" / "fig.csv").read_text().splitlines()[0]
    assert header.startswith("bag,controller,verdict,verdict_reasons,samples,")
    write_test_bag(tmp_path / "not_rig", n=5)
    code, _, err = run(capsys, "compare", str(tmp_path / "not_rig"), "--out", str(tmp_path / "out"))
    assert_one_line_error(code, err, "compare", "has no topic /plant/state")


def test_record_rejects_bad_custom_data_and_existing_output(capsys, tmp_path: Path) -> None:
    code, _, err = run(capsys, "record", "--custom-data", "novalue")
    assert_one_line_error(code, err, "record", "key=value")
    write_test_bag(tmp_path / "bag", n=1)
    code, _, err = run(capsys, "record", "-o", str(tmp_path / "bag"))
    assert_one_line_error(code, err, "record", "already")


def test_record_and_play_spell_their_parameters_by_the_node_tables() -> None:
    from rig_runtime import node_parameters
    from suspension_bags.player_node_parameters import PLAYER_NODE, PLAYER_NODE_PARAMETERS
    from suspension_bags.recorder_node_parameters import RECORDER_NODE, RECORDER_NODE_PARAMETERS
    from suspension_rig import graph_nodes
    from suspension_rig.cli.bags import _node_argv
    from suspension_rig.errors import RigError

    # the launcher's rule is the same one
    assert graph_nodes.ros_arguments is node_parameters.ros_arguments
    argv = _node_argv(RECORDER_NODE, RECORDER_NODE_PARAMETERS, {
        "output": "", "topics": [], "use_sim_time": True, "flush_period": 1, "chunk_size": 4096,
        "custom_data": ["theta_true=1.5e10", "note=a b: c"]})
    # an int for a double is widened by the table (rcl would read `1` as an integer); the empty
    # topic list is left out (the node's default: every topic); the empty output stays a string
    assert argv == ["rig", "--ros-args", "-p", 'output:=""', "-p", "use_sim_time:=true",
                    "-p", "flush_period:=1.0", "-p", "chunk_size:=4096",
                    "-p", 'custom_data:=["theta_true=1.5e10", "note=a b: c"]']
    argv = _node_argv(PLAYER_NODE, PLAYER_NODE_PARAMETERS, {"bag": "b", "remap": ["/a:=/b"], "rate": 2})
    assert argv[2:] == ["-p", 'bag:="b"', "-p", 'remap:=["/a:=/b"]', "-p", "rate:=2.0"]
    with pytest.raises(RigError, match="recorder: stamp_source must be one of auto, header, receipt"):
        _node_argv(RECORDER_NODE, RECORDER_NODE_PARAMETERS, {"stamp_source": "later"})
    with pytest.raises(RigError, match="player has no parameter 'speed'"):
        _node_argv(PLAYER_NODE, PLAYER_NODE_PARAMETERS, {"speed": 2.0})
