"""suspension_rig.run_plan: a scenario and its options become one frozen plan, and the launcher
carries it out without changing it.

The plan is checked against the rules it applies, each written out here the long way (the
startup counts, the pipeline and the run id applied one after the other, as the launcher did
before the plan existed); the launcher is run on a plan with its process start faked, with
``Scenario.with_overrides`` made to fail: what it starts and the params file it writes must be
the plan's, and no code of the scenario or of the planning may run on the way (a call trace).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from rig_runtime.node_parameters import PROCESS_TUNING_VARIABLE, RECORDER_FLUSH_LIMIT
from suspension_rig import launcher, run_plan
from suspension_rig.errors import RigError
from suspension_rig.graph_nodes import RECORDER_NODE, VIEW_NODE
from suspension_rig.run_result import GraphRunError
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE, Scenario, available, resolve

SCENARIOS = sorted(available())

SOME_TOPICS = {"topics": "/plant/state /controller/command", "max_rate_hz": 0.0}


@pytest.mark.parametrize("record", [False, True], ids=["no-record", "record"])
@pytest.mark.parametrize("view", [None, {}, SOME_TOPICS], ids=["no-view", "view", "view-some-topics"])
@pytest.mark.parametrize("name", SCENARIOS)
def test_the_plan_applies_the_startup_counts_the_pipeline_and_one_run_id(
        name: str, record: bool, view: dict[str, Any] | None, tmp_path: Path) -> None:
    bag = tmp_path / "bag" if record else None
    plan = run_plan.plan_run(name, domain_id="auto", record_dir=bag, view=view,
                             overrides={"duration": 0.5})
    base = resolve(name).with_overrides({"duration": 0.5})
    stepwise = run_plan.with_startup_counts(base, record, run_plan.view_topics(view))
    stepwise = run_plan.with_run_id(run_plan.with_pipeline(stepwise), plan.run_id)
    assert plan.params_document() == stepwise.params_document()
    run_ids = {plan.scenario.effective(node)["run_id"] for node in (ROAD_NODE, PLANT_NODE, CONTROLLER_NODE)}
    assert run_ids == {plan.run_id} and plan.run_id
    expected_nodes = {ROAD_NODE, PLANT_NODE, CONTROLLER_NODE} | ({RECORDER_NODE} if record else set()) | (
        {VIEW_NODE} if view is not None else set())
    assert set(plan.names) == expected_nodes and plan.names[-1] == PLANT_NODE
    assert plan.pipeline_steps == run_plan.plant_pipeline_steps(base)
    assert plan.scenario.effective(CONTROLLER_NODE)["pipeline_steps"] == plan.pipeline_steps
    if record:
        assert plan.bag is not None and plan.bag.directory == bag
        assert plan.node(RECORDER_NODE).parameters == {"output": str(bag), "use_sim_time": True}
        assert plan.bag.left_out == run_plan.recorded_topics_left_out()
    else:
        assert plan.bag is None


def test_the_plan_is_frozen() -> None:
    plan = run_plan.plan_run("paper_case1_nominal", domain_id=5, tuning="realtime", view={})
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.run_id = "other"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.nodes[0].tuning = ""  # type: ignore[misc]
    with pytest.raises(TypeError):
        plan.tuning[PLANT_NODE] = ""  # type: ignore[index]
    with pytest.raises(TypeError):
        plan.node(VIEW_NODE).parameters["port"] = 1  # type: ignore[index]
    assert plan.view is not None
    with pytest.raises(TypeError):
        plan.view["port"] = 1  # type: ignore[index]


def test_tuning_reaches_the_nodes_and_the_scenarios_choice_is_asked_for_by_name() -> None:
    tuned = run_plan.plan_run("paper_case1_nominal", tuning="realtime", record_dir="/tmp/x", view={})
    assert {n.name: n.tuning for n in tuned.nodes} == {
        **run_plan.REALTIME_TUNING, VIEW_NODE: run_plan.REALTIME_TUNING[RECORDER_NODE]}
    plant_tuning = run_plan.REALTIME_TUNING[PLANT_NODE]
    assert tuned.node(PLANT_NODE).environment == ((PROCESS_TUNING_VARIABLE, plant_tuning),)
    demo = run_plan.plan_run("realtime_1khz_demo", tuning=run_plan.SCENARIO_TUNING)
    assert dict(demo.tuning) == run_plan.REALTIME_TUNING
    assert dict(run_plan.plan_run("realtime_1khz_demo").tuning) == {}, "None is none, as before"
    with pytest.raises(RigError, match="preset"):
        run_plan.plan_run("paper_case1_nominal", tuning="fast")


def test_wall_timeout_external_controller_and_domains() -> None:
    sc = resolve("paper_case1_nominal")
    plain = run_plan.plan_run(sc)
    assert plain.wall_timeout == run_plan.default_wall_timeout(plain.scenario)
    recorded = run_plan.plan_run(sc, record_dir="/tmp/bag")
    assert recorded.wall_timeout == run_plan.default_wall_timeout(sc) + RECORDER_FLUSH_LIMIT
    external = run_plan.plan_run(sc, domain_id=42, external_controller=True)
    assert CONTROLLER_NODE not in external.names and external.controller == "external"
    with pytest.raises(RigError, match="own choosing"):
        run_plan.plan_run(sc, domain_id="auto", external_controller=True)
    for bad in (233, -1, True, "7"):
        with pytest.raises(RigError, match="0..232 or 'auto'"):
            run_plan.plan_run(sc, domain_id=bad)
    with pytest.raises(run_plan.InvalidScenarioError, match="controller"):
        run_plan.plan_run(sc, overrides={"controller_node.controller": "nosuch"})


def test_the_dry_run_prints_the_plan_and_starts_nothing(capsys: pytest.CaptureFixture[str],
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    from suspension_rig import cli

    def no_start(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("a run was started")

    monkeypatch.setattr(launcher, "run", no_start)
    code = cli.main(["graph", "run", "realtime_1khz_demo", "--dry-run", "--domain-id", "auto",
                     "--set", "duration=0.5"])
    out = capsys.readouterr().out
    assert code == 0
    assert "run plan: scenario realtime_1khz_demo" in out and "ROS_DOMAIN_ID auto" in out
    assert f"RIG_PROCESS_TUNING={run_plan.REALTIME_TUNING[PLANT_NODE]}" in out
    params = yaml.safe_load("\n".join(line[4:] for line in out.split("  params file:\n", 1)[1].splitlines()))
    assert params["/**"]["ros__parameters"]["duration"] == 0.5
    assert params[PLANT_NODE]["ros__parameters"]["run_id"]


class _FakeProcess:
    """Enough of subprocess.Popen for the launcher: every node exits at once with code 0."""

    started: list[tuple[list[str], dict[str, str]]] = []

    def __init__(self, cmd: list[str], *, env: dict[str, str], **_kwargs: Any) -> None:
        _FakeProcess.started.append((cmd, env))
        self.pid, self.returncode = 4242, 0

    def poll(self) -> int:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        return self.returncode

    def kill(self) -> None:
        pass

    def send_signal(self, sig: int) -> None:
        pass


class _FakeProbe:
    def __init__(self, domain_id: int) -> None:
        self.domain_id = domain_id

    def result(self) -> dict[str, Any]:
        return {"nodes": [], "published": [], "topics": []}

    def cancel(self) -> None:
        pass


class _FakeLock:
    def release(self) -> None:
        pass


def test_the_launcher_starts_the_plan_as_planned_and_never_reshapes_the_scenario(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    plan = run_plan.plan_run("paper_case1_nominal", domain_id=171, tuning="realtime",
                             record_dir=tmp_path / "bag", overrides={"duration": 0.2})

    def reshaped(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("the launcher changed the scenario")

    _FakeProcess.started = []
    monkeypatch.setattr(Scenario, "with_overrides", reshaped)
    monkeypatch.setattr(launcher, "claim_domain", lambda domain_id, say, probe: (domain_id, _FakeLock()))
    monkeypatch.setattr(launcher, "DomainProbe", _FakeProbe)
    monkeypatch.setattr(launcher, "clean_fastdds_shm", lambda: None)
    monkeypatch.setattr(launcher.subprocess, "Popen", _FakeProcess)
    entered: set[str] = set()

    def trace(frame: Any, event: str, _arg: Any) -> None:
        if event == "call":
            entered.add(frame.f_globals.get("__name__", ""))

    sys.setprofile(trace)
    try:
        with pytest.raises(GraphRunError) as failed:  # fake nodes that exit at once: a failed run
            launcher.run(plan, log_dir=tmp_path / "logs")
    finally:
        sys.setprofile(None)
    # the plan is plain data by now: the launcher runs no code of the scenario or of the planning
    assert "suspension_rig.launcher" in entered and "suspension_rig.node_supervision" in entered
    assert not entered & {"suspension_rig.scenario", "suspension_rig.run_plan"}, sorted(entered)
    result = failed.value.result
    assert result.run_id == plan.run_id and result.domain_id == 171
    params_file = yaml.safe_load(result.params_file.read_text())
    assert params_file == plan.params_document()
    assert [cmd[2] for cmd, _env in _FakeProcess.started] == [n.module for n in plan.nodes]
    for (cmd, env), node in zip(_FakeProcess.started, plan.nodes):
        assert cmd[:2] == [sys.executable, "-m"] and f"__node:={node.name}" in cmd
        assert str(result.params_file) in cmd
        assert env.get(PROCESS_TUNING_VARIABLE, "") == node.tuning
        assert env["ROS_DOMAIN_ID"] == "171"
