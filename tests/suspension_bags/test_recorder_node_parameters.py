"""The recorder's parameter table: what it allows matches what the node and the writer accept, and
both `ros2 run` names print it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rig_runtime.node_parameters import spec_table
from suspension_bags.recorder_node_parameters import COMPRESSIONS, RECORDER_NODE_PARAMETERS
from suspension_bags.writer import BagWriter

SPECS = spec_table(RECORDER_NODE_PARAMETERS)


def test_every_compression_choice_is_one_the_writer_takes(tmp_path: Path) -> None:
    assert SPECS["compression"].choices == COMPRESSIONS
    for compression in COMPRESSIONS:
        BagWriter(tmp_path / compression, compression=compression).close()
    with pytest.raises(ValueError, match="compression"):
        BagWriter(tmp_path / "other", compression="gzip")


def test_the_table_refuses_with_a_reason() -> None:
    assert SPECS["chunk_size"].validate(1023) == "chunk_size must be >= 1024, got 1023"
    assert SPECS["queue_depth"].validate(0) == "queue_depth must be >= 1, got 0"
    assert SPECS["discovery_period"].validate(0.0) == "discovery_period must be > 0, got 0.0"
    assert SPECS["flush_period"].validate(0.0) is None  # 0: a chunk per spin
    assert "must be one of auto, header, receipt" in (SPECS["stamp_source"].validate("sim") or "")
    assert all(s.read_only for s in RECORDER_NODE_PARAMETERS)  # read once, at the start


def test_help_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    from suspension_bags import recorder_node

    assert recorder_node.main(["recorder_node", "-h"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Recorder node: writes the rig's topics")
    for spec in RECORDER_NODE_PARAMETERS:
        assert f"\n  {spec.name} ({spec.kind}, default " in out
    assert "chunk_size (int, default 262144, read-only)" in out
    assert "topics (str_array, default [], read-only)" in out


@pytest.mark.parametrize("package", ["suspension_bags", "suspension_rig"])
@pytest.mark.parametrize("executable", ["recorder_node", "player_node"])
def test_both_ros2_run_names_print_the_table(package: str, executable: str) -> None:
    script = Path(sys.prefix) / "lib" / package / executable  # where `ros2 run` looks
    if not script.is_file():
        pytest.skip(f"{script} is not installed (not the venv made by scripts/setup.sh)")
    done = subprocess.run([str(script), "-h"], capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    first = "bag" if executable == "player_node" else "output"
    assert f"parameters:\n  {first} (str, default , read-only)" in done.stdout
