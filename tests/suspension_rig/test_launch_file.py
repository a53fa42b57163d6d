"""rig.launch.py against stub ``launch`` / ``launch_ros`` modules: the node set, parameters and stop order.

This checks the launch file's logic against stubs, NOT a real launch: ``launch``/``launch_ros``
are not installable here (not on PyPI, not in Debian), so the stubs below record the actions the
file constructs. Their constructors have the keyword signatures of launch 3.4 / launch_ros (Jazzy),
checked against ros2/launch and ros2/launch_ros sources (EmitEvent(*, event), ShutdownProcess(*,
process_matcher), OnProcessExit(*, target_action, on_exit), Node(*, executable, package, name,
parameters, ...), launch.events.matches_action), so a wrong call form fails here too; whether
the real launch system then behaves as assumed (ShutdownProcess = SIGINT, then SIGTERM after
sigterm_timeout, ...) is not tested.

Also pinned: ``suspension_rig.launch_plan`` (the pure logic the launch file uses) and that the
launcher's ``node_supervision.stop_all`` stops the recorder last, the same order.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path
from types import ModuleType

import pytest
import yaml

from launch_stubs import (
    RECORDER,
    SCENARIOS,
    THREE,
    _console_scripts,
    _launch,
    _logs,
    _shutdowns,
)
from suspension_rig import (
    domain_claim,
    graph_nodes,
    launch_plan,
    launcher,
    law_warm_up,
    node_supervision,
    run_plan,
    run_result,
)
from suspension_rig.cli import RigError
from suspension_rig.launch_plan import Finish, Log, Stop, StopSequence
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE, available, load


@pytest.fixture(autouse=True)
def warm_ups(monkeypatch: pytest.MonkeyPatch) -> list:  # type: ignore[type-arg]
    """What the launch file asked ``law_warm_up`` to compile (nothing is compiled here)."""
    asked: list = []  # type: ignore[type-arg]
    monkeypatch.setattr(law_warm_up, "start", lambda values, say: asked.append(values))
    return asked


def test_the_launch_compiles_the_runs_law_before_it_starts_a_node(
        rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, warm_ups: list) -> None:  # type: ignore[type-arg]
    _launch(rig_launch, tmp_path, monkeypatch, scenario="realtime_1khz_demo")
    assert len(warm_ups) == 1 and warm_ups[0]["controller"] == "ii"
    assert warm_ups[0]["law_kernel"] == "compiled" and warm_ups[0]["compensation"] == "profile"
    _launch(rig_launch, tmp_path, monkeypatch, scenario="paper_case1_nominal")
    assert warm_ups[1] is None  # the Python law without compensation: nothing to compile


@pytest.mark.parametrize("record", [False, True], ids=["no-record", "record"])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_node_set_per_scenario_each_with_the_scenarios_params_file(
    rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, scenario: str, record: bool
) -> None:
    bag = str(tmp_path / "bag")
    extra = {"record": bag} if record else {}
    launched = _launch(rig_launch, tmp_path, monkeypatch, scenario=scenario, **extra)
    assert set(launched.nodes) == THREE | ({RECORDER} if record else set())
    assert list(launched.nodes)[-1] == PLANT_NODE, "the plant starts last (it waits for the others)"
    assert set(launched.handlers) == set(launched.nodes), "every node's exit is watched"
    files = {node.parameters[0] for node in launched.nodes.values()}
    assert len(files) == 1, "one params file for every node"
    params_file = Path(files.pop())
    assert params_file.parent == tmp_path / "launch_log" / "rig" and params_file.is_file()
    doc = yaml.safe_load(params_file.read_text())
    assert doc and set(doc) <= {"/**", *THREE}, f"only ROS sections, no rig: section: {set(doc)}"
    for section, body in doc.items():
        assert set(body) == {"ros__parameters"} and isinstance(body["ros__parameters"], dict), section
    run_ids = {doc[node]["ros__parameters"].get("run_id") for node in THREE}
    assert len(run_ids) == 1 and next(iter(run_ids)), f"one run id for every node: {run_ids}"
    counted = run_plan.with_startup_counts(load(available()[scenario]), record)
    expected = run_plan.with_run_id(run_plan.with_pipeline(counted), run_ids.pop())
    assert doc == expected.params_document(), "the scenario's parameters, and the launcher's startup counts"
    for name, node in launched.nodes.items():
        assert node.name == name and node.kwargs["output"] == "screen"
    if record:
        assert launched.nodes[RECORDER].parameters[1] == {"output": bag, "use_sim_time": True}


def test_package_and_executable_are_console_scripts_of_the_packages(
    rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    launched = _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag"))
    modules = {**graph_nodes.NODE_MODULES, RECORDER: graph_nodes.RECORDER_MODULE}
    for name, node in launched.nodes.items():
        scripts = _console_scripts(node.package)
        assert node.executable in scripts, f"{node.package} has no console script {node.executable}"
        # the same module the launcher runs with python -m
        assert scripts[node.executable] == f"{modules[name]}:main"


def test_set_overrides_and_startup_counts_reach_the_params_file(
    rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    launched = _launch(rig_launch, tmp_path, monkeypatch, scenario="paper_case1_nominal",
                       set="duration=0.5 controller_node.controller=backstepping road_node.timing=timer",
                       record=str(tmp_path / "bag"))
    doc = yaml.safe_load(Path(launched.nodes[PLANT_NODE].parameters[0]).read_text())
    assert doc["/**"]["ros__parameters"]["duration"] == 0.5
    assert doc[CONTROLLER_NODE]["ros__parameters"]["controller"] == "backstepping"
    plant = doc[PLANT_NODE]["ros__parameters"]
    # as the launcher: a timer road does not subscribe to /plant/state, a recorder does and observes
    assert (plant["startup_subscribers"], plant["startup_observers"]) == (2, 1)


def test_stop_timeouts_are_the_launchers(rig_launch: ModuleType, tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    launched = _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag"))
    for node in launched.nodes.values():
        assert float(node.kwargs["sigterm_timeout"]) == graph_nodes.SIGINT_TIMEOUT
        assert float(node.kwargs["sigkill_timeout"]) == graph_nodes.SIGTERM_TIMEOUT


def test_tuning_reaches_each_node_as_the_launchers_preset(rig_launch: ModuleType, tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    untuned = _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag"))
    assert all(node.kwargs["additional_env"] == {} for node in untuned.nodes.values())
    tuned = _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag"), tuning="realtime")
    assert {name: node.kwargs["additional_env"] for name, node in tuned.nodes.items()} == {
        name: {"RIG_PROCESS_TUNING": text} for name, text in run_plan.REALTIME_TUNING.items()
    }
    with pytest.raises(RigError, match="preset"):
        _launch(rig_launch, tmp_path, monkeypatch, tuning="fast")


def test_a_scenario_that_asks_for_the_realtime_tuning_gets_it_by_default(
        rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    demo = _launch(rig_launch, tmp_path, monkeypatch, scenario="realtime_1khz_demo")
    assert {name: node.kwargs["additional_env"] for name, node in demo.nodes.items()} == {
        name: {"RIG_PROCESS_TUNING": run_plan.REALTIME_TUNING[name]} for name in demo.nodes
    }
    untuned = _launch(rig_launch, tmp_path, monkeypatch, scenario="realtime_1khz_demo", tuning="none")
    assert all(node.kwargs["additional_env"] == {} for node in untuned.nodes.values())


def test_discovery_range_defaults_to_localhost_and_a_given_one_is_kept(
    rig_launch: ModuleType, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    rig_launch.generate_launch_description()
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    rig_launch.generate_launch_description()
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


# ---- the stop chain ----------------------------------------------------------------------------------


def test_plant_exit_stops_controller_and_road_then_the_recorder_last_then_shutdown(
    rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    launched = _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag"))
    after_plant = launched.exit(PLANT_NODE, 0)
    assert launched.stopped(after_plant) == {ROAD_NODE, CONTROLLER_NODE}
    assert not _shutdowns(after_plant)
    after_road = launched.exit(ROAD_NODE, 0)
    assert launched.stopped(after_road) == set() and not _shutdowns(after_road), "the controller still runs"
    after_controller = launched.exit(CONTROLLER_NODE, 0)
    assert launched.stopped(after_controller) == {RECORDER} and not _shutdowns(after_controller)
    after_recorder = launched.exit(RECORDER, 0)
    assert launched.stopped(after_recorder) == set()
    assert len(_shutdowns(after_recorder)) == 1
    everything = after_plant + after_road + after_controller + after_recorder
    assert not any("FAILURE" in m for m in _logs(everything))


def test_without_recorder_the_launch_shuts_down_when_road_and_controller_have_exited(
    rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    launched = _launch(rig_launch, tmp_path, monkeypatch)
    assert launched.stopped(launched.exit(PLANT_NODE, 0)) == {ROAD_NODE, CONTROLLER_NODE}
    assert not _shutdowns(launched.exit(CONTROLLER_NODE, 0))
    assert len(_shutdowns(launched.exit(ROAD_NODE, 0))) == 1


def test_a_node_dying_before_the_plant_is_done_is_logged_and_the_order_is_kept(
    rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    launched = _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag"))
    early = launched.exit(CONTROLLER_NODE, 1)
    failures = [m for m in _logs(early) if "FAILURE" in m]
    assert len(failures) == 1 and "controller_node exited with code 1" in failures[0]
    assert launched.stopped(early) == set() and not _shutdowns(early), "the plant carries on"
    assert launched.stopped(launched.exit(PLANT_NODE, 0)) == {ROAD_NODE}
    assert launched.stopped(launched.exit(ROAD_NODE, 0)) == {RECORDER}
    last = launched.exit(RECORDER, 0)
    assert len(_shutdowns(last)) == 1
    assert any("1 failure" in m and "controller_node" in m for m in _logs(last))


def test_ctrl_c_shutdown_adds_no_stop_events(rig_launch: ModuleType, tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    launched = _launch(rig_launch, tmp_path, monkeypatch, record=str(tmp_path / "bag"))
    launched.context.is_shutdown = True  # launch got SIGINT: every node has it already
    order = (RECORDER, CONTROLLER_NODE, PLANT_NODE, ROAD_NODE)
    actions = [a for name in order for a in launched.exit(name, 0)]
    assert launched.stopped(actions) == set() and not _shutdowns(actions)
    assert not any("FAILURE" in m for m in _logs(actions))


# ---- launch_plan directly ------------------------------------------------------------------------


def test_stop_sequence_plant_failure_and_killed_node_are_reported() -> None:
    seq = StopSequence((ROAD_NODE, CONTROLLER_NODE, PLANT_NODE))
    steps = seq.exited(PLANT_NODE, 3)
    assert steps[0] == Log(f"{PLANT_NODE} exited with code 3 (the other nodes were not found)", failure=True)
    assert steps[1] == Stop((ROAD_NODE, CONTROLLER_NODE))
    assert seq.exited(ROAD_NODE, 0) == []
    steps = seq.exited(CONTROLLER_NODE, -signal.SIGKILL)
    assert "killed by SIGKILL" in steps[0].message and "fastdds shm clean" in steps[0].message
    assert isinstance(steps[-1], Finish) and "2 failure" in steps[-1].reason
    assert seq.exited(CONTROLLER_NODE, 0) == [], "finishes once"


def test_stop_stages_are_others_then_the_recorder() -> None:
    names = (ROAD_NODE, CONTROLLER_NODE, RECORDER, PLANT_NODE)
    assert launch_plan.stop_stages(names) == [(ROAD_NODE, CONTROLLER_NODE), (RECORDER,)]
    assert launch_plan.stop_stages(names[:2] + names[3:]) == [(ROAD_NODE, CONTROLLER_NODE)]
    with pytest.raises(ValueError):
        StopSequence((ROAD_NODE, CONTROLLER_NODE))


class _FakeProcess:
    """Enough of subprocess.Popen for node_supervision.stop_all: exits at once on SIGINT."""

    def __init__(self, name: str, order: list[str], returncode: int | None = None) -> None:
        self.name, self.order, self.returncode, self.pid = name, order, returncode, 0

    def poll(self) -> int | None:
        return self.returncode

    def send_signal(self, sig: int) -> None:
        self.order.append(f"{self.name}:{signal.Signals(sig).name}")
        self.returncode = 0

    def wait(self, timeout: float | None = None) -> int | None:
        return self.returncode

    def kill(self) -> None:
        raise AssertionError("nothing should need SIGKILL here")


def test_the_launcher_stops_in_the_same_order(tmp_path: Path) -> None:
    order: list[str] = []
    names = (ROAD_NODE, CONTROLLER_NODE, RECORDER, PLANT_NODE)
    processes = {n: _FakeProcess(n, order, 0 if n == PLANT_NODE else None) for n in names}
    result = run_result.GraphRunResult("s", "ii", "lockstep", 170, tmp_path / "p.yaml", tmp_path, None)
    result.nodes = {n: run_result.NodeOutcome(n, "m", 0, tmp_path / f"{n}.log") for n in names}
    node_supervision.stop_all(processes, result, lambda _m: None)  # type: ignore[arg-type]
    stages = [sorted(s) for s in launch_plan.stop_stages(names)]
    assert [sorted(order[:2]), order[2:]] == [[f"{n}:SIGINT" for n in stage] for stage in stages]
    assert result.ok


def test_controller_external_starts_no_controller_and_stops_without_one(
    rig_launch: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    launched = _launch(rig_launch, tmp_path, monkeypatch, controller="external", record=str(tmp_path / "bag"))
    assert set(launched.nodes) == {ROAD_NODE, PLANT_NODE, RECORDER}
    assert any("an external controller (the plant waits 30 s" in m for m in _logs(launched.actions))
    after_plant = launched.exit(PLANT_NODE, 0)
    assert launched.stopped(after_plant) == {ROAD_NODE}
    assert launched.stopped(launched.exit(ROAD_NODE, 0)) == {RECORDER}
    assert len(_shutdowns(launched.exit(RECORDER, 0))) == 1


def test_the_launcher_refuses_auto_for_an_external_controller() -> None:
    with pytest.raises(RigError, match="an external controller runs on a domain of its own choosing"):
        launcher.run_scenario("paper_case1_nominal", domain_id="auto", external_controller=True)


def test_an_external_controller_on_the_domain_is_not_another_rig() -> None:
    found = {"nodes": ["/skyhook_controller", "/controller_node"],
             "published": ["/controller/command", "/controller/status", "/rosout"]}
    assert domain_claim.domain_busy(found, external_controller=True) == ""
    assert "controller_node" in domain_claim.domain_busy(found)
    found["published"].append("/plant/state")  # a plant: that is another rig
    assert "/plant/state" in domain_claim.domain_busy(found, external_controller=True)
