"""``./rig test``'s worker count: the machine's cores by default, capped, RIG_TEST_JOBS over both.

The real script runs against a stand-in repository and venv: setup.sh, ruff, python and nproc are
stubs that record how they were called, so nothing is installed or tested twice.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _stub(path: Path, body: str) -> None:
    path.write_text("#!/usr/bin/env bash\n" + body + "\n")
    path.chmod(0o755)


@pytest.fixture
def fake_repo(tmp_path: Path) -> Path:
    repo = tmp_path / "repo"
    (repo / "scripts").mkdir(parents=True)
    shutil.copy2(REPO / "rig", repo / "rig")
    _stub(repo / "scripts" / "setup.sh", "exit 0")
    bin_dir = tmp_path / "venv" / "bin"
    bin_dir.mkdir(parents=True)
    calls = tmp_path / "calls"
    _stub(bin_dir / "ruff", "exit 0")
    # python -m mypy and python -m pytest ARGS: record the pytest line
    _stub(bin_dir / "python", f'[[ "$2" == pytest ]] && echo "$*" >> {calls}; exit 0')
    return repo


def _run_test_verb(repo: Path, cores: int, extra_env: dict[str, str]) -> tuple[int, str, str]:
    venv = repo.parent / "venv"
    _stub(venv / "bin" / "nproc", f"echo {cores}")  # ./rig puts the venv's bin first on PATH
    env = {k: v for k, v in os.environ.items() if k not in ("RIG_TEST_JOBS", "RIG_TEST_JOBS_CAP")}
    env.update(RIG_VENV=str(venv), **extra_env)
    proc = subprocess.run([str(repo / "rig"), "test", "-x"], env=env, capture_output=True, text=True,
                          timeout=60)
    calls = repo.parent / "calls"
    return proc.returncode, calls.read_text() if calls.exists() else "", proc.stderr


@pytest.mark.parametrize(("cores", "expected"), [(3, "-n 3 "), (2, "-n 2 "), (16, "-n 4 ")])
def test_the_default_is_one_worker_per_core_at_most_four(fake_repo: Path, cores: int, expected: str) -> None:
    code, calls, err = _run_test_verb(fake_repo, cores, {})
    assert code == 0, err
    assert calls.startswith("-m pytest " + expected + "--dist loadfile"), calls
    assert calls.rstrip().endswith("-x")  # the user's arguments still reach pytest


def test_one_core_runs_serially(fake_repo: Path) -> None:
    code, calls, err = _run_test_verb(fake_repo, 1, {})
    assert code == 0, err
    assert "-n" not in calls.split() and calls.split() == ["-m", "pytest", "-x"]


def test_rig_test_jobs_overrides_the_cores_and_the_cap(fake_repo: Path) -> None:
    code, calls, _ = _run_test_verb(fake_repo, 2, {"RIG_TEST_JOBS": "1"})
    assert code == 0 and calls.split() == ["-m", "pytest", "-x"]
    (fake_repo.parent / "calls").unlink()
    code, calls, _ = _run_test_verb(fake_repo, 2, {"RIG_TEST_JOBS": "6"})
    assert code == 0 and "-n 6 " in calls
    (fake_repo.parent / "calls").unlink()
    code, calls, _ = _run_test_verb(fake_repo, 8, {"RIG_TEST_JOBS_CAP": "8"})
    assert code == 0 and "-n 8 " in calls


def test_a_worker_count_that_is_not_a_number_is_refused(fake_repo: Path) -> None:
    code, calls, err = _run_test_verb(fake_repo, 2, {"RIG_TEST_JOBS": "two"})
    assert code == 2 and calls == ""
    assert "RIG_TEST_JOBS must be a positive whole number" in err
