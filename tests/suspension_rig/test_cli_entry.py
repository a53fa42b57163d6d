"""The command line's entry: every verb in --help, and a reader that closes the pipe early."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from suspension_rig import cli

REPO = Path(__file__).resolve().parents[2]
BAG = REPO / "bags" / "paper_case1_nominal" / "ii"


def test_help_lists_setup_and_test_with_the_other_verbs(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        cli.main(["--help"])
    assert caught.value.code == 0
    out = capsys.readouterr().out
    for verb in ("setup", "test", "report", "graph", "simulate", "info"):
        assert f"\n    {verb} " in out or f"{{{verb}," in out or f",{verb}," in out, verb


def test_rig_test_passes_its_arguments_on_to_the_repository_script(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[list[str]] = []
    from suspension_rig.cli import wrapper_verbs

    monkeypatch.setattr(wrapper_verbs.os, "execv", lambda path, argv: calls.append(argv))
    cli.main(["test", "-x", "--collect-only", "tests/suspension_rig"])
    assert calls == [[str(REPO / "rig"), "test", "-x", "--collect-only", "tests/suspension_rig"]]


def _run_into_a_closed_pipe(argv: list[str]) -> subprocess.CompletedProcess[str]:
    """The reader end is closed before the process starts: its first write meets EPIPE, as
    `rig info BAG | head -3` does once head has its lines (there only sometimes, by timing)."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        return subprocess.run([sys.executable, "-m", "suspension_rig.cli", *argv], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=120, check=False)
    finally:
        os.close(write_end)


# --help: argparse swallows the write's error itself and exits 0 after printing
@pytest.mark.parametrize(("argv", "code"), [(["info", str(BAG)], cli.SIGPIPE_EXIT), (["--help"], 0)])
def test_a_closed_pipe_ends_quietly(argv: list[str], code: int) -> None:
    proc = _run_into_a_closed_pipe(argv)
    assert "Traceback" not in proc.stderr and "BrokenPipeError" not in proc.stderr, proc.stderr
    assert proc.stderr.strip() == ""
    assert proc.returncode == code, proc.stderr
