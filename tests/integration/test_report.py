"""`rig report` end to end on a short run: the ROS graph in lockstep, recorded, compared."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from bag_fixtures import with_pythonpath
from suspension_bags.reader import BagReader
from suspension_rig.comparison import load_run

pytestmark = pytest.mark.ros


def test_report_runs_case_1_through_the_graph(ros_env, ros_domain_id: int, tmp_path: Path) -> None:
    out, bags = tmp_path / "report", tmp_path / "bags"
    command = [
        sys.executable,
        "-m",
        "suspension_rig.cli",
        "report",
        "--out",
        str(out),
        "--bags",
        str(bags),
        "--cases",
        "1",
        "--domain-id",
        str(ros_domain_id),
        "--set",
        "rate_hz=1000.0",
        "duration=0.3",
        "controller_node.gain_set=rig_1khz",
        "road_node.bump.start=0.05",  # the bump inside the 0.3 s run, so the states are not all zero
    ]
    done = subprocess.run(command, env=with_pythonpath(ros_env), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert (
        "[1/2] paper_case1_nominal: ii" in done.stdout
        and "[2/2] paper_case1_nominal: backstepping" in done.stdout
    )
    for law in ("ii", "backstepping"):
        with BagReader(bags / "paper_case1_nominal" / law) as reader:
            assert reader.custom_data["controller"] == law
            state_times = [m.log_time for m in reader.messages(["/plant/state"])]
        assert state_times[0] == 0 and max(state_times) == 300_000_000  # sim timeline: t_300 = 0.3 s
        # every step once at least (the plant re-sends a state that was not answered in time)
        assert load_run(bags / "paper_case1_nominal" / law).steps.tolist() == list(range(301))
    text = (out / "report.md").read_text()
    assert "2 runs, 2 succeeded" in text
    # the graph run is the offline simulator's run, step for step
    rows = [
        line
        for line in text.splitlines()
        if line.startswith("| paper_case1_nominal | ") and "| 301 |" in line
    ]
    assert len(rows) == 2 and all(line.endswith("| 0 | 0 |") for line in rows), text
    assert (out / "paper_case1_nominal.png").stat().st_size > 0
    # the realtime section: the same laws through the 1 kHz realtime rig, recorded, each with the
    # plant's verdict (valid or not is this machine's lateness: only that it is reported)
    assert "realtime 1 kHz section:" in done.stdout and "of 2 runs valid" in done.stdout
    realtime = (out / "realtime.md").read_text()
    assert "[realtime.md](realtime.md)" in text
    # one tolerance for the section, derived before its runs (from the OS floor where it measured one)
    assert realtime.count("Tolerance: ") == 1 and ("declared" in realtime or "capped" in realtime), realtime
    for law in ("ii", "backstepping"):
        bag = bags / "realtime_1khz" / "paper_case1_nominal" / law
        with BagReader(bag) as reader:
            assert reader.custom_data["rig.verdict"] in ("valid", "invalid")
            assert reader.custom_data["controller"] == law
        row = next(line for line in realtime.splitlines()
                   if line.startswith(f"| paper_case1_nominal | {law} |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[2].endswith("%") and cells[5].split(":")[0] in ("valid", "invalid"), row
    assert (out / "realtime_paper_case1_nominal.png").stat().st_size > 0
