"""``rig graph run``'s choices and words, without starting a graph: the process tuning a scenario
asks for, and an invalid run called invalid with its reason said once."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import pytest

from suspension_rig import cli, launcher, run_plan, run_result
from suspension_rig import scenario as sc
from suspension_rig.cli import graph
from suspension_rig.errors import RigError


def test_the_scenarios_tuning_names_are_the_launchers_presets() -> None:
    assert set(sc.TUNING_NAMES) == set(run_plan.TUNING_PRESETS)


def test_the_realtime_demo_asks_for_the_realtime_tuning_and_gets_it_by_default() -> None:
    demo = sc.resolve("realtime_1khz_demo")
    assert demo.rig.tuning == "realtime"
    assert dict(run_plan.plan_run(demo, tuning=run_plan.SCENARIO_TUNING).tuning) == run_plan.REALTIME_TUNING
    assert dict(run_plan.plan_run(demo, tuning="none").tuning) == {}  # --tuning still wins
    # the tuning survives --set overrides (they rebuild the scenario)
    assert demo.with_overrides(["duration=1.0"]).rig.tuning == "realtime"


def test_a_scenario_without_a_tuning_runs_untuned() -> None:
    case = sc.resolve("paper_case1_nominal")
    assert case.rig.tuning is None
    assert dict(run_plan.plan_run(case, tuning=run_plan.SCENARIO_TUNING).tuning) == {}


def test_the_command_lines_default_is_the_scenarios_choice() -> None:
    args = cli.build_parser().parse_args(["graph", "run", "realtime_1khz_demo"])
    assert args.tuning is None


def test_an_unknown_tuning_in_a_scenario_is_refused() -> None:
    with pytest.raises(sc.ScenarioError, match="rig.tuning must be one of none, realtime"):
        sc.from_document({"rig": {"tuning": "fast"}})


def _result(failures: list[str], reasons: list[str]) -> run_result.GraphRunResult:
    result = run_result.GraphRunResult(scenario="demo", controller="ii", mode="realtime", domain_id=101,
                                     params_file=Path("p.yaml"), log_dir=Path("/tmp/rig-demo-x"),
                                     record_dir=None)
    result.failures = failures
    result.summary = {"verdict": {"valid": False, "status": "invalid", "reasons": reasons}}
    return result


REASON = "late share 24.9 % over the allowed 0 %"


def test_an_invalid_run_is_called_invalid_and_its_reason_said_once() -> None:
    failure = f"plant_node exited with code 6 (the run is invalid: {REASON})\nlog line 1\nlog line 2"
    result = _result([failure], [REASON])
    assert result.invalid_only
    with pytest.raises(run_result.GraphRunError) as caught:
        run_result.raise_for_outcome(result)
    text = str(caught.value)
    assert text.splitlines()[0].startswith("graph run of demo is invalid: " + REASON)
    assert "failed" not in text
    assert text.count(REASON) == 1
    assert text.splitlines()[1:] == ["log line 1", "log line 2"]  # the log's tail still follows


def test_a_crashed_node_is_a_failure_not_an_invalid_run() -> None:
    result = _result([f"plant_node exited with code 6 (the run is invalid: {REASON})",
                      "controller_node exited with code 1 while the plant was running\ntraceback"], [REASON])
    assert not result.invalid_only
    with pytest.raises(run_result.GraphRunError, match="graph run of demo failed: "):
        run_result.raise_for_outcome(result)


def test_rig_graph_run_counts_invalid_runs_as_invalid(monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    seen: dict[str, Any] = {}

    def fake_run(plan: run_plan.RunPlan, **kwargs: Any) -> run_result.GraphRunResult:
        seen["tuning"] = dict(plan.tuning)
        # the plant's log tail repeats the reason, as a real plant log does
        failure = f"plant_node exited with code 6 (the run is invalid: {REASON})\n{REASON}"
        result = _result([failure], [REASON])
        run_result.raise_for_outcome(result)
        return result

    monkeypatch.setattr(launcher, "run", fake_run)
    args = cli.build_parser().parse_args(["graph", "run", "realtime_1khz_demo", "--domain-id", "101"])
    assert isinstance(args, argparse.Namespace)
    with pytest.raises(RigError) as caught:
        graph.cmd_run(args)
    assert seen["tuning"] == run_plan.REALTIME_TUNING
    assert str(caught.value).startswith("1 of 1 runs invalid: ii")
    assert "failed" not in str(caught.value)
    assert capsys.readouterr().err.count(REASON) == 1
