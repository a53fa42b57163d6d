"""`rig laws` and `rig score`'s bad input: one line, exit 2, nothing run."""

from __future__ import annotations

from pathlib import Path

import pytest

from suspension_rig import cli


def run_main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_rig_laws_lists_built_ins_and_the_baselines(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_main(["laws"], capsys)
    assert code == 0  # no plugin was left out in the rig's own venv
    assert "| ii | built-in | suspension_controllers |" in out and "| yes |" in out
    assert "| lqr | plugin | suspension_baselines" in out and "no (Python code)" in out


@pytest.mark.parametrize(("argv", "message"), [
    (["score", "h_infinity"], "unknown controller 'h_infinity'"),
    (["score", "ii", "--case", "7"], "unknown paper case '7'"),
    (["score", "ii", "--draws", "0"], "draws must be a whole number >= 1"),
    (["score", "ii", "--part", "wind_tunnel"], "invalid choice: 'wind_tunnel'"),
])
def test_score_bad_input_is_one_line(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run_main([*argv, "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()  # nothing ran
