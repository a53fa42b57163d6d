"""The paper gains' required rates: the table the warning uses is what the committed study found,
and ``rig simulate`` warns when it runs a law below its rate."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from suspension_rig import cli
from suspension_sim import rate_requirements as rr
from suspension_sim.studies import RateRow, required_rates

REPO = Path(__file__).resolve().parents[2]
STUDY_CSV = REPO / "docs" / "results" / "rate_study" / "rate_study.csv"


def _committed_rows() -> list[RateRow]:
    rows = []
    with STUDY_CSV.open() as f:
        for r in csv.DictReader(f):
            rows.append(RateRow(
                controller=r["controller"], rate_hz=float(r["rate_hz"]), delay_steps=int(r["delay_steps"]),
                diverged=r["diverged"] == "True", deviation=float(r["deviation"]),
                rms_change=float(r["rms_change"]), peak_change=float(r["peak_change"]),
                rms_body_acceleration=float(r["rms_body_acceleration"]),
                peak_body_acceleration=float(r["peak_body_acceleration"]),
                peak_suspension_travel=float(r["peak_suspension_travel"]),
                spool_saturation_time=float(r["spool_saturation_time"]), compensation=r["compensation"],
            ))
    return rows


def test_the_table_is_what_the_committed_rate_study_found() -> None:
    assert "gains 'paper'" in (STUDY_CSV.parent / "rate_study.md").read_text().splitlines()[0]
    assert required_rates(_committed_rows()) == rr.PAPER_GAINS_REQUIRED_RATE_HZ


def test_ii_at_1khz_with_the_paper_gains_is_under_rated_and_at_2khz_not() -> None:
    text = rr.under_rated_warning("ii", "paper", 1000.0, 0, "none")
    assert text is not None and ">= 2 kHz" in text and "1000 Hz" in text
    assert rr.under_rated_warning("ii", "paper", 2000.0, 0, "none") is None
    # one sample of delay: 4 kHz without compensation, 500 Hz with profile
    assert rr.under_rated_warning("ii", "paper", 2000.0, 1, "none") is not None
    assert rr.under_rated_warning("ii", "paper", 1000.0, 1, "profile") is None


@pytest.mark.parametrize(("controller", "gain_set", "delay", "compensation"), [
    ("ii", "rig_1khz", 0, "none"),  # tuned for 1 kHz: no figure from the paper-gain study
    ("passive", "paper", 0, "none"),  # not studied
    ("ii", "paper", 3, "none"),  # beyond the study's delays
    ("ii", "paper", 1, "predictor"),  # a compensation the committed study did not run
])
def test_no_warning_where_the_study_has_no_figure(controller: str, gain_set: str, delay: int,
                                                  compensation: str) -> None:
    assert rr.under_rated_warning(controller, gain_set, 100.0, delay, compensation) is None


def _simulate(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = cli.main(["simulate", "--duration", "0.05", *argv])
    return code, capsys.readouterr().err


def test_rig_simulate_warns_for_ii_at_its_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = _simulate(["--controller", "ii"], capsys)
    assert code == 0
    assert "warning" in err and ">= 2 kHz" in err


def test_rig_simulate_is_quiet_where_the_gains_suffice(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["--controller", "ii", "--rate-hz", "2000"],
                 ["--controller", "ii", "--gain-set", "rig_1khz"]):
        code, err = _simulate(argv, capsys)
        assert code == 0 and "warning" not in err, (argv, err)
