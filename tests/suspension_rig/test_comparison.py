"""Comparison from bags: series, the single metrics implementation, figures, tables, errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from bag_fixtures import write_simulation_bag
from quarter_car_plant.parameters import PlantParameters
from suspension_bags.errors import BagFormatError
from suspension_bags.recorded_road import RecordedRoad
from suspension_controllers.registry import make_controller
from suspension_rig.comparison import compare_bags, disturbance_end_from_road, load_run
from suspension_sim.simulator import simulate

DURATION = 1.0


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[object, Path]]:
    """Short offline runs of three laws, each written as a rig bag (as the lockstep rig records)."""
    root = tmp_path_factory.mktemp("sim_bags")
    params = PlantParameters()
    out = {}
    for name in ("ii", "backstepping", "adaptive_ii"):
        result = simulate(
            make_controller(name, params, gain_set="rig_1khz"), duration=DURATION, plant_alpha_scale=1.05
        )
        custom = {"theta_true": repr(result.theta_true), "settle_reference": repr(result.settle_reference)}
        out[name] = (
            result,
            write_simulation_bag(root / name, result, gain_set="rig_1khz", custom_data=custom),
        )
    return out


def test_series_from_a_bag_are_the_simulated_ones(runs) -> None:
    result, bag = runs["ii"]
    run = load_run(bag)
    assert run.controller == "ii" and run.gain_set == "rig_1khz"
    np.testing.assert_array_equal(run.steps, np.arange(result.t.size))
    np.testing.assert_allclose(run.series.t, result.t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(run.series.body_acceleration, result.body_acceleration)
    np.testing.assert_array_equal(run.series.body_travel, result.states[:, 0])
    np.testing.assert_array_equal(run.series.suspension_travel, result.suspension_travel)
    np.testing.assert_array_equal(run.series.wheel_travel, result.states[:, 2])
    np.testing.assert_array_equal(run.series.road, result.road)
    assert run.series.theta_hat is None  # not an adaptive law


def test_metrics_from_a_bag_equal_the_simulators(runs) -> None:
    for name, (result, bag) in runs.items():
        run = load_run(bag)
        expected = result.metrics.as_dict()
        got = run.metrics.as_dict()
        for key, value in expected.items():
            if isinstance(value, float) and np.isnan(value):
                assert np.isnan(got[key]), (name, key)
            else:
                assert got[key] == pytest.approx(value, rel=1e-12, abs=1e-12), (name, key)


def test_adaptive_run_carries_theta_hat(runs) -> None:
    result, bag = runs["adaptive_ii"]
    run = load_run(bag)
    np.testing.assert_array_equal(run.series.theta_hat, result.theta_hat)
    assert run.series.theta_true == pytest.approx(result.theta_true)


def test_settling_reference_falls_back_to_the_road_end(runs, tmp_path: Path) -> None:
    result, _bag = runs["backstepping"]
    bag = write_simulation_bag(tmp_path / "no_custom", result)
    run = load_run(bag)
    reference = disturbance_end_from_road(result.t, result.road_rate)
    # the paper's bump ends at settle_reference: the first sample at or after it
    assert result.settle_reference <= reference < result.settle_reference + 1.001e-3
    assert np.isnan(run.metrics.final_theta_hat_error)  # no true theta known
    assert disturbance_end_from_road(np.arange(3.0), np.zeros(3)) == 0.0
    assert disturbance_end_from_road(np.arange(3.0), np.ones(3)) == 0.0


def test_compare_writes_figure_markdown_and_csv(runs, tmp_path: Path) -> None:
    bags = [runs["ii"][1], runs["backstepping"][1]]
    output = compare_bags(bags, tmp_path / "out", title="case 2")
    assert output.figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = output.markdown.read_text()
    assert text.startswith("## case 2")
    assert "| ii |" in text and "| backstepping |" in text
    with open(output.csv) as stream:
        rows = list(csv.DictReader(stream))
    assert [r["controller"] for r in rows] == ["ii", "backstepping"]
    peak = float(rows[0]["peak_body_acceleration"])
    assert peak == pytest.approx(runs["ii"][0].metrics.peak_body_acceleration, rel=1e-12)


def test_same_controller_twice_is_labelled_by_bag(runs, tmp_path: Path) -> None:
    result, _ = runs["ii"]
    other = write_simulation_bag(tmp_path / "ii_again", result)
    output = compare_bags([runs["ii"][1], other], tmp_path / "out")
    labels = [run.label for run in output.runs]
    assert labels == ["ii (ii)", "ii (ii_again)"]


def test_bag_without_plant_state_is_a_clear_error(runs, tmp_path: Path) -> None:
    result, _ = runs["ii"]
    bag = write_simulation_bag(tmp_path / "no_state", result, drop=("/plant/state",))
    with pytest.raises(BagFormatError, match="has no topic /plant/state"):
        load_run(bag)


def test_recorded_road_replays_the_recorded_hold(runs) -> None:
    result, bag = runs["ii"]
    road = RecordedRoad.from_bag(bag)
    heights, rates = road.sample(result.t)
    np.testing.assert_array_equal(heights, result.road)
    np.testing.assert_array_equal(rates, result.road_rate)
    # between samples: the first-order hold the plant integrates with
    mid = result.t[:-1] + 0.4e-3
    h_mid, r_mid = road.sample(mid)
    np.testing.assert_allclose(h_mid, result.road[:-1] + result.road_rate[:-1] * 0.4e-3, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(r_mid, result.road_rate[:-1])
    # before the record and long after it: flat
    h, r = road.sample(np.array([-1.0, result.t[-1] + 10.0]))
    assert r.tolist() == [0.0, 0.0] and h[0] == result.road[0]
    assert isinstance(road.sample(0.5)[0], float)


def test_recorded_road_rejects_bad_samples() -> None:
    with pytest.raises(ValueError, match="strictly increasing"):
        RecordedRoad(np.array([0.0, 0.0]), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="non-finite"):
        RecordedRoad(np.array([0.0, 1.0]), np.array([0.0, np.nan]), np.zeros(2))


def test_a_missing_status_holds_theta_hat_instead_of_flagging_divergence(runs, tmp_path: Path) -> None:
    result, _ = runs["adaptive_ii"]
    last = result.t.size - 1
    bag = write_simulation_bag(tmp_path / "no_last_status", result, missing_status_steps=[5, last])
    run = load_run(bag, theta_true=result.theta_true)
    assert not run.metrics.diverged
    assert run.series.theta_hat[last] == result.theta_hat[last - 1]
    assert run.series.theta_hat[5] == result.theta_hat[4]
    assert run.series.theta_hat[6] == result.theta_hat[6]


def test_missing_plant_states_are_counted(runs, tmp_path: Path) -> None:
    result, bag = runs["backstepping"]
    assert load_run(bag).missing_steps == 0
    gappy = write_simulation_bag(tmp_path / "gappy", result, missing_state_steps=[10, 11, 500])
    run = load_run(gappy)
    assert run.missing_steps == 3 and run.steps.size == result.t.size - 3
    output = compare_bags([gappy], tmp_path / "out")
    assert "| 998 | 3 |" in output.markdown.read_text()


def _with_verdict_message(source: Path, target: Path, valid: bool, reasons: list[str]) -> Path:
    """``source`` plus the plant's RunVerdict on /rig/verdict at its end (as a new run records)."""
    from mcap_ros2._dynamic import serialize_dynamic

    from bag_fixtures import RIG_QOS, load_definition
    from suspension_bags.metadata import TopicInfo
    from suspension_bags.reader import BagReader
    from suspension_bags.writer import BagWriter

    type_name = "suspension_interfaces/msg/RunVerdict"
    with BagReader(source) as reader:
        writer = BagWriter(target, definition_loader=load_definition)
        for topic in reader.topics.values():
            writer.add_topic(topic.info, definition=topic.definition, channel_metadata=topic.channel_metadata)
        end = reader.end_time
        for message in reader.messages():
            writer.write(message.topic, message.log_time, message.data, message.publish_time)
    writer.add_topic(TopicInfo("/rig/verdict", type_name, RIG_QOS))
    encode = serialize_dynamic(type_name, writer.definition(type_name))[type_name]
    stamp = {"sec": end // 1_000_000_000, "nanosec": end % 1_000_000_000}
    data = encode({"header": {"stamp": stamp, "frame_id": ""}, "valid": valid, "reasons": reasons})
    writer.write("/rig/verdict", end, data)
    writer.close()
    return target


def test_the_verdict_comes_from_custom_data_else_the_verdict_topic_else_unknown(
    runs, tmp_path: Path, capsys
) -> None:
    from suspension_bags.metadata import annotate_bag
    from suspension_rig.cli import main

    _result, bag = runs["ii"]
    assert load_run(bag).verdict == "unknown"  # recorded before verdicts existed
    from_topic = _with_verdict_message(bag, tmp_path / "topic", False, ["road lost at t = 0.41 s"])
    run = load_run(from_topic)
    assert (run.verdict, run.verdict_reasons, run.verdict_source) == (
        "invalid",
        ["road lost at t = 0.41 s"],
        "/rig/verdict",
    )
    # the launcher's custom_data wins over the topic
    annotate_bag(from_topic, {"rig.verdict": "valid", "rig.verdict_reasons": "[]"})
    assert load_run(from_topic).verdict == "valid"
    bad = _with_verdict_message(bag, tmp_path / "bad", True, [])
    annotate_bag(bad, {"rig.verdict": "maybe"})
    with pytest.raises(BagFormatError, match="neither 'valid' nor 'invalid'"):
        load_run(bad)

    invalid = _with_verdict_message(bag, tmp_path / "invalid", True, [])
    reasons = ["late commands 61 % > max_late_share 5 %", "fallback on 40 steps | no fault injected"]
    annotate_bag(invalid, {"rig.verdict": "invalid", "rig.verdict_reasons": json.dumps(reasons)})
    out = tmp_path / "out"
    code = main(["compare", str(from_topic), str(invalid), "--out", str(out), "--name", "v"])
    assert code == 1  # after writing every output
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rig compare: error: 1 of 2 runs are invalid: ")
    assert str(invalid) in err[0] and str(from_topic) not in err[0]
    table = (out / "v.md").read_text()
    assert (
        "| valid |" in table and "| invalid: late commands 61 % > max_late_share 5 %; fallback on 40" in table
    )
    with open(out / "v.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert [r["verdict"] for r in rows] == ["valid", "invalid"]
    assert rows[1]["verdict_reasons"] == "; ".join(reasons)
    assert (out / "v.png").stat().st_size > 0


def test_an_incomplete_bag_is_never_valid() -> None:
    from suspension_rig.comparison import incomplete_run_verdict

    assert incomplete_run_verdict("valid", [], "", 0) == ("valid", [])
    assert incomplete_run_verdict("valid", [], "lost 1 chunk(s), 5 messages", 0) == (
        "invalid", ["repair lost 1 chunk(s), 5 messages"])
    stored = ["road lost", "repair lost 1 chunk(s), 5 messages"]  # rig repair wrote it already
    assert incomplete_run_verdict("invalid", stored, "lost 1 chunk(s), 5 messages", 0) == ("invalid", stored)
    missing = ["2 plant states missing from the bag"]
    assert incomplete_run_verdict("unknown", [], "", 2) == ("invalid", missing)


def test_a_valid_run_repaired_with_a_lost_chunk_reads_as_invalid(runs, tmp_path: Path, capsys) -> None:
    from mcap.reader import make_reader

    from suspension_bags.repair import repair_bag
    from suspension_rig.cli import main
    from suspension_rig.comparison import verdict_cell

    result, _bag = runs["backstepping"]
    valid = {"rig.verdict": "valid", "rig.verdict_reasons": "[]"}
    gappy = write_simulation_bag(tmp_path / "gappy", result, custom_data=valid,
                                 missing_state_steps=[10, 11, 500])
    assert verdict_cell(load_run(gappy)) == "invalid: 3 plant states missing from the bag"

    bag = write_simulation_bag(tmp_path / "damaged", result, custom_data=valid)
    path = next(bag.glob("*.mcap"))
    with open(path, "rb") as stream:
        indexes = sorted(make_reader(stream).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(indexes) >= 3
    middle = indexes[len(indexes) // 2]
    data = bytearray(path.read_bytes())
    data[middle.chunk_start_offset + middle.chunk_length - middle.chunk_length // 3] ^= 0x01
    path.write_bytes(bytes(data))
    report = repair_bag(bag)
    assert report.chunks_lost == 1 and report.messages_lost

    run = load_run(bag)
    assert run.verdict == "invalid" and run.missing_steps > 0
    assert verdict_cell(run).startswith(f"invalid: repair lost 1 chunk(s), {report.messages_lost} messages; "
                                        f"{run.missing_steps} plant states missing")
    code = main(["compare", str(bag), "--out", str(tmp_path / "out"), "--name", "c"])
    captured = capsys.readouterr()
    assert code == 1 and "1 of 1 runs are invalid" in captured.err
    table = (tmp_path / "out" / "c.md").read_text()
    assert "| invalid: repair lost 1 chunk(s)" in table and "| valid |" not in table
    assert main(["info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "rig.verdict=invalid" in out and f"rig.repaired={report.lost}" in out


# ---------------------------------------------------------------------------------------------
# Figures and tables that say what happened: the actuator's side, invalid runs, references


def _drawn(monkeypatch: pytest.MonkeyPatch) -> list:  # type: ignore[type-arg]
    """Capture the figures plot_paper_panels draws instead of only their PNGs."""
    from suspension_sim import figures

    captured: list = []  # type: ignore[type-arg]
    original = figures._save

    def keep(fig, path):  # type: ignore[no-untyped-def]
        captured.append(fig)
        fig.canvas.draw()
        return original(fig, path)

    monkeypatch.setattr(figures, "_save", keep)
    return captured


def test_the_figure_shows_the_command_the_spool_and_the_load_pressure(
        runs, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    result, bag = runs["ii"]
    run = load_run(bag)
    np.testing.assert_array_equal(run.series.command, result.u_applied)
    np.testing.assert_array_equal(run.series.spool, result.states[:, 5])
    np.testing.assert_array_equal(run.series.load_pressure, result.states[:, 4])
    figures = _drawn(monkeypatch)
    compare_bags([bag], tmp_path / "out", title="case")
    labels = [a.get_ylabel() for a in figures[0].axes if a.axison]
    assert {"valve command u [V]", "spool x6 [mm]", "load pressure x5 [MPa]"} <= set(labels)
    # the spool panel draws what the bag recorded, in mm
    spool_axis = next(a for a in figures[0].axes if a.get_ylabel() == "spool x6 [mm]")
    np.testing.assert_allclose(spool_axis.lines[0].get_ydata(), result.states[:, 5] * 1000.0)


def test_an_invalid_run_is_marked_in_the_figure_and_a_reference_is_drawn(
        runs, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from suspension_sim.cases import panel_series

    result, _ = runs["ii"]
    verdict = {"rig.verdict": "invalid", "rig.verdict_reasons": json.dumps(["late share 3 %"])}
    invalid = write_simulation_bag(tmp_path / "ii", result, custom_data=verdict)
    figures = _drawn(monkeypatch)
    reference = panel_series(runs["backstepping"][0], False)
    output = compare_bags([invalid], tmp_path / "out", title="realtime", references=[reference])
    assert output.runs[0].invalid
    fig = figures[0]
    assert "1 of 1 runs INVALID" in fig._suptitle.get_text()
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "I&I (invalid)" in legend and "backstepping, 20 kHz offline" in legend
    assert len(fig.axes[0].lines) == 2  # the run and its reference


def test_the_table_has_no_bag_column_when_it_repeats_the_law_and_keeps_every_reason(
        runs, tmp_path: Path) -> None:
    result, _ = runs["ii"]
    reason = "late commands in 12.5 % of the steps, more than the allowed 0 % " * 3
    verdict = {"rig.verdict": "invalid", "rig.verdict_reasons": json.dumps([reason])}
    bag = write_simulation_bag(tmp_path / "ii", result, custom_data=verdict)
    text = compare_bags([bag], tmp_path / "out").markdown.read_text()
    header = next(line for line in text.splitlines() if line.startswith("| "))
    assert header.startswith("| controller | verdict |")
    assert " ".join(reason.split()) in text and "..." not in text
    # bags named otherwise keep the column: it tells the runs apart
    other = write_simulation_bag(tmp_path / "second_try", result)
    text = compare_bags([bag, other], tmp_path / "out2").markdown.read_text()
    header = next(line for line in text.splitlines() if line.startswith("| "))
    assert header.startswith("| bag | controller |")
