"""The main job's report assembly: paper scenarios, plant facts, annotated bags, the index."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import yaml

from bag_fixtures import write_simulation_bag
from quarter_car_plant.parameters import PlantParameters
from rerun_bags import write_run
from suspension_controllers.registry import make_controller
from suspension_rig.comparison import compare_bags
from suspension_rig.graph_report import (
    annotate_bag,
    keep_or_replace,
    offline_agreement,
    paper_scenarios,
    plant_facts,
    run_report,
)
from suspension_sim.cases import PAPER_CASES, run_case
from suspension_sim.simulator import simulate


def test_paper_scenarios_and_their_plant_facts() -> None:
    scenarios = paper_scenarios()
    assert [s.rig.paper_case for s in scenarios] == [1, 2, 3, 4, 5]
    assert [s.name for s in paper_scenarios(["2", "paper_case5_adaptive_low"])] == [
        "paper_case2_alpha_plus5",
        "paper_case5_adaptive_low",
    ]
    with pytest.raises(ValueError, match="unknown paper case '9'"):
        paper_scenarios(["9"])
    facts = plant_facts(paper_scenarios(["2"])[0])
    assert float(facts["theta_true"]) == pytest.approx(PlantParameters().with_alpha_scale(1.05).theta)
    assert float(facts["settle_reference"]) == pytest.approx(0.75)  # end of the paper's bump


def test_compare_only_report_from_existing_bags(tmp_path: Path) -> None:
    bags = tmp_path / "bags"
    params = PlantParameters()
    scenario = paper_scenarios(["1"])[0]
    for law in scenario.rig.controllers:
        result = simulate(make_controller(law, params, gain_set="rig_1khz"), duration=0.8)
        bag = write_simulation_bag(bags / scenario.name / law, result)
        annotate_bag(bag, {**plant_facts(scenario), "controller": law})
    info = yaml.safe_load((bags / scenario.name / "ii" / "metadata.yaml").read_text())
    assert info["rosbag2_bagfile_information"]["custom_data"]["scenario"] == scenario.name

    report = run_report(
        tmp_path / "report", bags, domain_id=0, cases=["1"], run_graph=False, offline_check=False
    )
    assert not report.failures
    text = report.index.read_text()
    assert (
        "| paper_case1_nominal | ii |" in text and "![paper_case1_nominal](paper_case1_nominal.png)" in text
    )
    assert (tmp_path / "report" / "paper_case1_nominal.png").stat().st_size > 0
    with open(tmp_path / "report" / "metrics.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [(r["case"], r["controller"]) for r in rows] == [
        ("paper_case1_nominal", "ii"),
        ("paper_case1_nominal", "backstepping"),
    ]
    assert float(rows[0]["final_theta_hat_error"]) == pytest.approx(0.0, abs=1e-12)  # nominal plant

    # no realtime bags here: the realtime section says so per run, and is not a lockstep failure
    realtime = (tmp_path / "report" / "realtime.md").read_text()
    assert realtime.count("not run: no bag") == 2 and "2 runs, 0 valid" in realtime

    missing = run_report(
        tmp_path / "report2", bags, domain_id=0, cases=["2"], run_graph=False, offline_check=False
    )
    assert len(missing.failures) == 2 and "no bag" in missing.failures[0].error


def test_offline_agreement_is_zero_for_the_simulators_own_runs(tmp_path: Path) -> None:
    overrides = {"rate_hz": 1000.0, "duration": 0.7, "controller_node.gain_set": "rig_1khz"}
    scenario = paper_scenarios(["4"])[0].with_overrides(overrides)
    results = run_case(PAPER_CASES[3], rate_hz=1000.0, substeps=2, gain_set="rig_1khz", duration=0.7)
    bags = [write_simulation_bag(tmp_path / law, r) for law, r in results.items()]
    comparison = compare_bags(bags, tmp_path / "out")
    agreement = offline_agreement(scenario, comparison)
    assert [a.controller for a in agreement] == list(results)
    assert all(a.steps == 701 and a.body_acceleration == 0.0 and a.body_travel == 0.0 for a in agreement)
    # a different plant is noticed
    other = run_case(PAPER_CASES[1], rate_hz=1000.0, substeps=2, gain_set="rig_1khz", duration=0.7)
    bag = write_simulation_bag(tmp_path / "alpha_plus5", other["backstepping"])
    worse = offline_agreement(scenario, compare_bags([bag], tmp_path / "out2"))
    assert worse[0].body_acceleration > 1e-6


# ---------------------------------------------------------------------------------------------
# Committed bags: a rerun replaces one only when its deterministic content changed


def test_keep_or_replace_keeps_an_unchanged_bag_byte_for_byte(tmp_path: Path) -> None:
    committed = write_run(tmp_path / "bags" / "ii", "run-1", 1e-5, custom={"scenario": "s"})
    before = {p.name: p.read_bytes() for p in committed.iterdir()}
    rerun = write_run(tmp_path / "staging1" / "ii", "run-2", 9e-5, custom={"scenario": "s"})
    assert keep_or_replace(rerun, committed) == ("unchanged", "")
    assert {p.name: p.read_bytes() for p in committed.iterdir()} == before and not rerun.exists()

    changed = write_run(
        tmp_path / "staging2" / "ii", "run-3", 1e-5, position_change=1.0, custom={"scenario": "s"}
    )
    staged_bytes = (changed / "ii_0.mcap").read_bytes()
    outcome, difference = keep_or_replace(changed, committed)
    assert outcome == "replaced" and difference.startswith("/plant/state")
    assert (committed / "ii_0.mcap").read_bytes() == staged_bytes and not changed.exists()
    fresh = write_run(tmp_path / "staging3" / "ii", "run-4", 1e-5)
    assert keep_or_replace(fresh, tmp_path / "bags" / "new" / "ii") == ("new", "")


def test_the_run_table_shows_the_timings_of_the_run_just_made(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """An unchanged bag keeps the timings of the run that recorded it; the table must not show
    those as this run's (a committed bag said 62.8 s while the run took 88.6 s)."""
    from types import SimpleNamespace

    from suspension_rig import launcher

    scenario = paper_scenarios(["1"])[0]
    params = PlantParameters()
    runs = {law: simulate(make_controller(law, params, gain_set="rig_1khz"), duration=0.3)
            for law in scenario.rig.controllers}
    bags = tmp_path / "bags"
    for law, result in runs.items():  # the "committed" bags, recorded days ago at 62.8 s
        bag = write_simulation_bag(bags / scenario.name / law, result)
        annotate_bag(bag, {**plant_facts(scenario), "controller": law, "run_wall_time": "62.8",
                           "run_steps_per_second": "567.0", "run_late_commands": "0",
                           "run_rejected_commands": "0", "run_fallback_steps": "0"})

    def fake_run(plan, **kwargs):  # type: ignore[no-untyped-def]
        # the same content: the bag stays unchanged
        write_simulation_bag(plan.bag.directory, runs[plan.controller])
        return SimpleNamespace(wall_time=88.6, summary={"steps_per_second": 377.0, "late_commands": 0,
                                                        "rejected_commands": 0, "fallback_steps": 0})

    monkeypatch.setattr(launcher, "run", fake_run)
    report = run_report(tmp_path / "report", bags, domain_id=0, cases=["1"], offline_check=False,
                        realtime=False)
    assert [r.bag_outcome for r in report.runs] == ["unchanged", "unchanged"]
    rows = [line for line in report.index.read_text().splitlines() if line.startswith("| paper_case1")]
    assert rows and all("| 88.6 | 377 |" in row for row in rows), rows
    assert "62.8" not in report.index.read_text()
    assert "of this run of the job" in report.index.read_text()

    # --compare-only runs nothing: the bags' own timings, and the text says so
    again = run_report(tmp_path / "report2", bags, domain_id=0, cases=["1"], run_graph=False,
                       offline_check=False, realtime=False)
    text = again.index.read_text()
    assert "| 62.8 | 567 |" in text and "as the bags recorded them" in text


def test_the_realtime_figures_overlay_each_laws_20khz_reference_and_mark_invalid_runs(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import json

    from suspension_rig import realtime_report
    from suspension_sim import figures

    scenario = paper_scenarios(["1"])[0].with_overrides({"duration": 0.8})  # past the bump
    drawn: list = []  # type: ignore[type-arg]
    monkeypatch.setattr(figures, "_save", lambda fig, path: drawn.append(fig) or path)
    records = []
    for law in scenario.rig.controllers:
        result = simulate(make_controller(law, PlantParameters(), gain_set="rig_1khz"), duration=0.8)
        verdict = {"rig.verdict": "invalid", "rig.verdict_reasons": json.dumps(["late share 5 %"])}
        bag = write_simulation_bag(tmp_path / "realtime" / scenario.name / law, result, custom_data=verdict)
        records.append(realtime_report.RealtimeRecord(scenario.name, law, bag, recorded=True, has_states=True,
                                                      verdict="invalid", reasons=("late share 5 %",)))
    realtime_report.add_fidelity(records, [scenario], tmp_path / "out")
    assert all(r.reference for r in records)  # the table's reference is the drawn one
    legend = [t.get_text() for t in drawn[0].axes[0].get_legend().get_texts()]
    assert "I&I, 20 kHz offline" in legend and "backstepping, 20 kHz offline" in legend
    assert "I&I (invalid)" in legend and "2 of 2 runs INVALID" in drawn[0]._suptitle.get_text()
    text = realtime_report.realtime_markdown(records, {})
    assert "invalid: late share 5 % |" in text
