"""Campaign files: validation before anything runs, the dry run, reproducible draws, and the rows of
one chunk against the batch and scalar simulators called directly (no Dask here)."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from quarter_car_plant.parameters import PlantParameters
from road_profile.registry import make_profile
from suspension_controllers.registry import make_controller
from suspension_rig import cli
from suspension_sim.batch import simulate_batch
from suspension_sim.campaign_chunks import plan_chunks
from suspension_sim.campaign_file import CampaignError, load_campaign, parse_campaign
from suspension_sim.campaign_runner import prepare_out_dir, run_members
from suspension_sim.simulator import simulate

REPO = Path(__file__).resolve().parents[2]
TINY = REPO / "ros2_ws" / "campaigns" / "ci_tiny.yaml"
EXAMPLE = REPO / "ros2_ws" / "campaigns" / "laws_on_iso_roads.yaml"


def tiny_doc() -> dict:
    return yaml.safe_load(TINY.read_text())


def test_dry_run_prints_runs_and_chunks_and_runs_nothing(capsys, tmp_path, monkeypatch):
    import suspension_sim.campaign_runner as runner

    monkeypatch.setattr(runner, "run_campaign", lambda *a, **k: pytest.fail("a dry run ran the campaign"))
    assert cli.main(["campaign", str(TINY), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    doc = tiny_doc()
    laws = len(doc["controller"]["law"]["grid"])
    runs = laws * doc["draws"]
    assert f"runs: {runs}" in lines
    assert f"chunks: {math.ceil(doc['draws'] / doc['chunk_draws'])}" in lines


def test_the_documented_example_validates(capsys):
    assert cli.main(["campaign", str(EXAMPLE), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "runs: " in out and "chunks: " in out


def test_draws_are_reproducible_and_independent_per_parameter():
    a = parse_campaign(tiny_doc())
    b = parse_campaign(tiny_doc())
    assert a.members == b.members
    doc = tiny_doc()
    doc["seed"] = 8
    assert parse_campaign(doc).members != a.members
    # a new drawn parameter leaves the other parameters' draws as they were
    doc = tiny_doc()
    doc["plant"]["tau"] = {"uniform": [0.03, 0.036]}
    c = parse_campaign(doc)
    for old, new in zip(a.members, c.members):
        assert old.road_params == new.road_params
        assert dict(new.plant)["alpha_scale"] == dict(old.plant)["alpha_scale"]
    # common random numbers: draw j has the same road and plant in every cell (law)
    by_draw = {}
    for m in a.members:
        by_draw.setdefault(m.draw, set()).add((m.road_params, m.plant))
    assert all(len(v) == 1 for v in by_draw.values())
    assert len({m.road_params for m in a.members}) == a.draws


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (lambda d: d.update(bogus=1), "unknown key 'bogus'"),
        (lambda d: d["controller"].update(law={"grid": ["ii", "pid"]}), "unknown law 'pid'"),
        (lambda d: d["plant"].update(alpha_scale={"uniform": [1.2, 0.8]}), "lo <= hi"),
        (lambda d: d["plant"].update(m_b={"uniform": [-50.0, 10.0]}), "m_b must be > 0"),
        (lambda d: d["road"]["iso8608"].update(road_class={"choice": ["C", "Z"]}), "road_class"),
        (lambda d: d["road"]["iso8608"].update(speed=[10, 20]), "ambiguous"),
        (lambda d: d["timing"].update(rate_hz=333.0), "whole number of samples"),
        (lambda d: d["controller"].update(gains={"ii": {"p1": -3.0}}), "p1 must be > 0"),
        (lambda d: d["controller"].update(gains={"ii": {"zz": 1.0}}), "zz"),
        (lambda d: d["road"].update(bump={"amplitude": 0.01}), "never uses"),
        (lambda d: d.update(draws=0), "draws"),
    ],
)
def test_a_malformed_campaign_is_one_line_before_any_worker(tmp_path, capsys, monkeypatch, change, expected):
    import suspension_sim.campaign_runner as runner

    monkeypatch.setattr(runner, "local_cluster", lambda *a, **k: pytest.fail("a worker started"))
    doc = tiny_doc()
    change(doc)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    assert cli.main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert expected in err and str(path) in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("text", ["name: [unclosed\n", "- a list\n- not a mapping\n", ""])
def test_unreadable_campaign_files_are_one_line(tmp_path, capsys, text):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    assert cli.main(["campaign", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err
    assert cli.main(["campaign", str(tmp_path / "missing.yaml"), "--dry-run"]) == 2
    assert "no such campaign file" in capsys.readouterr().err


def test_an_out_dir_of_another_campaign_is_refused(tmp_path):
    a = parse_campaign(tiny_doc())
    prepare_out_dir(a, tmp_path / "out", plan_chunks(a))
    doc = tiny_doc()
    doc["draws"] = 7
    b = parse_campaign(doc)
    with pytest.raises(CampaignError, match="holds another campaign"):
        prepare_out_dir(b, tmp_path / "out", plan_chunks(b))
    prepare_out_dir(a, tmp_path / "out", plan_chunks(a))  # the same campaign: resumes


def _reference_batch(members, kernel="auto"):
    """The members of one law through simulate_batch, called directly with their roads."""
    nominal = PlantParameters()
    first = members[0]
    timing = first.timing_dict
    roads = [make_profile(m.road, **dict(m.road_params)) for m in members]
    params = [
        nominal.replace(m_b=nominal.m_b + dict(m.plant).get("payload", 0.0)).with_alpha_scale(
            dict(m.plant)["alpha_scale"]
        )
        for m in members
    ]
    ctrl = make_controller(first.law, nominal, first.gain_set)
    theta0 = (
        None
        if math.isnan(first.theta_hat_scale)
        else np.array([m.theta_hat_scale * nominal.theta for m in members])
    )
    return simulate_batch(ctrl, roads, params, theta_hat0=theta0, kernel=kernel, **timing)


def test_chunk_rows_equal_the_batch_called_directly():
    campaign = load_campaign(TINY)
    law = "adaptive_ii"
    members = [m for m in campaign.members if m.law == law]
    rows = run_members(members, campaign.metrics)["rows"]
    ref = _reference_batch(members)
    for i, row in enumerate(rows):
        expected = ref.member(i).metrics.as_dict()
        for name in campaign.metrics:
            assert row[name] == expected[name] or (np.isnan(row[name]) and np.isnan(expected[name])), name
        assert row["road.iso8608.seed"] == dict(members[i].road_params)["seed"]
        assert row["path"] == "batch"


def test_compensated_members_run_the_scalar_simulator():
    doc = tiny_doc()
    doc["draws"] = 2
    doc["controller"]["law"] = "backstepping"
    doc["timing"]["compensation"] = {"grid": ["none", "predictor"]}
    campaign = parse_campaign(doc)
    rows = run_members(campaign.members, campaign.metrics)["rows"]
    assert [r["path"] for r in rows] == ["batch", "batch", "scalar", "scalar"]
    nominal = PlantParameters()
    for member, row in zip(campaign.members[2:], rows[2:]):
        road = make_profile(member.road, **dict(member.road_params))
        single = simulate(
            make_controller("backstepping", nominal, "rig_1khz"),
            road,
            member.plant_parameters(),
            on_divergence="stop",
            **member.timing_dict,
        )
        assert row["rms_body_acceleration"] == single.metrics.rms_body_acceleration
        assert row["compensation"] == "predictor"
    # the compensation changes the runs: the predictor is really in the loop
    assert rows[2]["peak_body_acceleration"] != rows[0]["peak_body_acceleration"]


def test_chunk_layout_depends_on_the_file_only():
    campaign = load_campaign(TINY)
    chunks = plan_chunks(campaign)
    ids = [i for c in chunks for i in c.run_ids]
    assert sorted(ids) == list(range(campaign.runs))  # every run once
    doc = copy.deepcopy(tiny_doc())
    doc.pop("chunk_draws")
    doc["memory_per_chunk_mb"] = 16.0
    assert len(plan_chunks(parse_campaign(doc))) == 1  # tiny runs: the budget holds every draw


def test_the_rerun_line_of_a_row_reproduces_its_metrics(capsys):
    # the summary's worst runs come with a `./rig simulate` line: it must rerun exactly that run,
    # plant fields (payload -> m_b) and compensation included
    import shlex

    from suspension_sim.campaign_summary import rerun_command

    doc = tiny_doc()
    doc["draws"] = 1
    doc["controller"]["law"] = "adaptive_ii"
    doc["timing"]["compensation"] = "predictor"
    campaign = parse_campaign(doc)
    (row,) = run_members(campaign.members, campaign.metrics)["rows"]
    line = rerun_command(row)
    assert "--model m_b=" in line and "--compensation predictor" in line, line
    argv = shlex.split(line)[1:]  # drop ./rig
    capsys.readouterr()
    assert cli.main(argv) == 0, line
    table = capsys.readouterr().out.splitlines()
    header = [c.strip() for c in table[1].strip("|").split("|")]
    values = [c.strip() for c in table[3].strip("|").split("|")]
    rms = float(values[next(i for i, h in enumerate(header) if h.startswith("RMS x2'"))])
    assert rms == pytest.approx(row["rms_body_acceleration"], rel=1e-3)  # the table prints 4 digits
