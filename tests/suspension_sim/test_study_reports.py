"""suspension_sim.study_reports: the study verbs' reports from given results (no command line)."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np

from suspension_sim.cases import PAPER_CASES, run_case
from suspension_sim.studies import CompensationRow, RateRow, SweepResult
from suspension_sim.study_reports import (
    METRIC_COLUMNS,
    write_case_figure,
    write_compensation_report,
    write_paper_report,
    write_rate_study_report,
    write_sweep_report,
)


def _compensation_row(compensation: str, rms_change: float, travel: float = 0.05) -> CompensationRow:
    return CompensationRow("case1_nominal", "ii", compensation, False, 1.0, 2.0, travel, rms_change, 0.01,
                           1.0, 2.0)


def _rate_row(rate_hz: float, delay: int, rms_change: float) -> RateRow:
    return RateRow("ii", rate_hz, delay, False, 0.01, rms_change, 0.0, 1.0, 2.0, 0.05, 0.0)


def test_paper_report_of_one_short_case_has_its_rerun_line_and_no_claims(tmp_path: Path) -> None:
    case = PAPER_CASES[0]
    runs = run_case(case, rate_hz=1000.0, substeps=2, duration=0.3)
    figure = write_case_figure(case, runs, tmp_path, rate_hz=1000.0, gain_set="paper")
    assert figure == tmp_path / "case1_nominal.png" and figure.stat().st_size > 0
    report = write_paper_report(
        tmp_path, [case], {case.key: runs}, out_arg="given/out", rate_hz=1000.0, substeps=2,
        gain_set="paper", delay_steps=1, compensation="predictor", road_estimate="wheel",
        law_kernel="python", wall=3.4,
    )
    text = report.markdown.read_text(encoding="utf-8")
    assert ("`./rig paper --out given/out --rate-hz 1000 --substeps 2 --gain-set paper --delay-steps 1 "
            "--compensation predictor --road-estimate wheel` (3 s wall)") in text
    assert "RK4 step 500 us), 1 sample(s) of command delay" in text
    assert "claims" not in text  # only with all five cases
    assert text.endswith("![Fig. 2: nominal plant](case1_nominal.png)\n")
    with open(report.csv, newline="", encoding="utf-8") as stream:
        rows = list(csv.DictReader(stream))
    assert list(rows[0]) == ["case", "controller", "diverged", *METRIC_COLUMNS]
    assert [r["controller"] for r in rows] == list(case.controllers)


def test_compensation_summary_counts_acceptable_runs_per_compensation(tmp_path: Path) -> None:
    rows = [_compensation_row("predictor", 0.02), _compensation_row("predictor", -0.3),
            _compensation_row("none", 0.01, travel=0.2)]  # travel over the limit: not acceptable
    report = write_compensation_report(
        tmp_path, rows, out_arg="o", rate_hz=1000.0, delay_steps=1, substeps=10, gain_set="paper",
        duration=3.0, case_args=["1"], compensation_args=["predictor", "none"], wall=0.2,
    )
    # the variants in COMPENSATION_VARIANTS order, whatever the order of the rows
    assert report.summary.splitlines()[2:] == ["| none | 0/1 | 0.01 | 0.01 | 0.2 |",
                                               "| predictor | 1/2 | 0.3 | 0.01 | 0.05 |"]
    text = report.markdown.read_text(encoding="utf-8")
    assert "--duration 3 --case 1 --compensation 'predictor' --compensation 'none'` (0 s wall)" in text
    assert report.summary in text


def test_rate_study_report_names_the_required_rate_and_a_figure_per_delay(tmp_path: Path) -> None:
    rows = [_rate_row(500.0, 0, 0.2), _rate_row(1000.0, 0, 0.01), _rate_row(500.0, 1, 0.2),
            _rate_row(1000.0, 1, 0.2)]
    report = write_rate_study_report(tmp_path, rows, out_arg="o", controllers=["ii"], gain_set="paper",
                                     delays=[0, 1], compensation_args=[])
    assert report.summary.splitlines()[2:] == ["| ii | 0 | none | 1000 |", "| ii | 1 | none | - |"]
    figures = sorted(p.name for p in tmp_path.glob("*.png"))
    assert figures == ["rate_study_delay0.png", "rate_study_delay1.png"]
    text = report.markdown.read_text(encoding="utf-8")
    # default delays: not repeated; a subset of the laws is named, so the line reruns this study
    assert "`./rig rate-study --out o --gain-set paper --controllers ii`" in text


def test_rate_study_rerun_line_names_rates_and_duration_only_when_given(tmp_path: Path) -> None:
    laws = ["backstepping", "ii", "adaptive_ii", "adaptive_backstepping"]
    rows = [dataclasses.replace(_rate_row(rate, 0, 0.01), controller=law)
            for law in laws for rate in (500.0, 1000.0)]
    given = write_rate_study_report(tmp_path / "a", rows, out_arg="o", controllers=laws,
                                    gain_set="paper", delays=[0], compensation_args=[],
                                    rates_arg=[500.0, 1000.0], duration=1.5)
    assert ("`./rig rate-study --out o --gain-set paper --delays 0 --rates 500 1000 --duration 1.5`"
            in given.markdown.read_text(encoding="utf-8"))
    defaults = write_rate_study_report(tmp_path / "b", rows, out_arg="o", controllers=laws,
                                       gain_set="paper", delays=[0, 1], compensation_args=[])
    assert "`./rig rate-study --out o --gain-set paper`" in defaults.markdown.read_text(encoding="utf-8")


def test_sweep_report_has_the_change_against_the_nominal_plant(tmp_path: Path) -> None:
    scales = np.array([0.9, 1.0, 1.1])
    sweep = SweepResult("ii", scales, np.array([1.1, 1.0, 1.2]), np.ones(3), np.full(3, 0.05),
                        np.zeros(3, bool))
    report = write_sweep_report(tmp_path, [sweep], out_arg="o", rate_hz=1000.0, gain_set="paper",
                                min_scale=0.9, max_scale=1.1)
    with open(report.csv, newline="", encoding="utf-8") as stream:
        changes = [float(r["rms_change_vs_nominal"]) for r in csv.DictReader(stream)]
    assert changes == [1.1 / 1.0 - 1.0, 0.0, 1.2 / 1.0 - 1.0]
    assert (tmp_path / "alpha_sweep_rms.png").stat().st_size > 0
    assert "from 0.9 to 1.1 times nominal" in report.markdown.read_text(encoding="utf-8")
