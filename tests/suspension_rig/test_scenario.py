"""Scenario files and the node parameter tables they are checked against (no ROS processes)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from quarter_car_plant.plant_node_parameters import PLANT_NODE_PARAMETERS
from rig_runtime.node_parameters import ParamSpec
from suspension_controllers.controller_node_parameters import controller_node_specs
from suspension_controllers.registry import CONTROLLERS, make_gains
from suspension_rig import scenario as sc
from suspension_rig.run_plan import default_wall_timeout

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "ros2_ws" / "scenarios"


def test_every_shipped_scenario_loads_and_the_paper_cases_are_all_there() -> None:
    files = sorted(SCENARIO_DIR.glob("*.yaml"))
    loaded = [sc.load(f) for f in files]
    cases = sorted(s.rig.paper_case for s in loaded if s.rig.paper_case)
    assert cases == [1, 2, 3, 4, 5]
    for s in loaded:
        assert s.controller in CONTROLLERS
        assert all(law in CONTROLLERS for law in s.rig.controllers)
        # the three nodes share one timeline
        assert {s.effective(n)["rate_hz"] for n in sc.NODES} == {s.rate_hz}
    modes = {s.name: s.mode for s in loaded}
    assert "realtime" in modes.values()


def test_paper_case_plant_perturbations_match_spec_section_9() -> None:
    by_case = {s.rig.paper_case: s for s in map(sc.load, SCENARIO_DIR.glob("paper_case*.yaml"))}
    alpha = {c: s.effective(sc.PLANT_NODE)["alpha_scale"] for c, s in by_case.items()}
    theta = {c: s.effective(sc.CONTROLLER_NODE)["theta_hat_scale"] for c, s in by_case.items()}
    assert alpha == {1: 1.0, 2: 1.05, 3: 0.95, 4: 1.0, 5: 1.0}
    assert (theta[4], theta[5]) == (1.1, 0.9)
    assert set(by_case[4].rig.controllers) == {"adaptive_ii", "adaptive_backstepping", "backstepping"}


def test_an_integer_for_a_float_parameter_is_widened_in_the_params_file(tmp_path: Path) -> None:
    base = sc.resolve("paper_case1_nominal")
    changed = base.with_overrides(["plant_node.alpha_scale=1", "controller_node.ii.p1=900", "duration=1"])
    doc = yaml.safe_load(changed.write_params_file(tmp_path / "p.yaml").read_text())
    assert "rig" not in doc  # rcl refuses a section without ros__parameters
    plant = doc["plant_node"]["ros__parameters"]
    assert isinstance(plant["alpha_scale"], float) and plant["alpha_scale"] == 1.0
    assert isinstance(doc["controller_node"]["ros__parameters"]["ii.p1"], float)
    assert doc["/**"]["ros__parameters"]["duration"] == 1.0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("plant_node.alpha_scale=-1", "alpha_scale must be > 0"),
        ("plant_node.alpha_scal=1.0", "no parameter 'alpha_scal'"),
        ("controller_node.ii.p1=0", "ii.p1 must be > 0"),
        ("controller_node.controller=no_such_law", "controller must be one of"),
        ("plant_node.mode=fast", "mode must be one of lockstep, realtime"),
        ("plant_node.rate_hz=2000", "rate_hz differs between nodes"),
        ("plant_node.substeps=2.5", "substeps must be int"),
        ("duration=0.00015", "not a whole number of samples"),
        ("gravity=9.81", "no node has parameter 'gravity'"),
        ("road_node.profile=cobblestones", "profile must be one of"),
    ],
)
def test_invalid_overrides_name_what_is_wrong(override: str, message: str) -> None:
    with pytest.raises(sc.ScenarioError, match=message):
        sc.resolve("paper_case1_nominal").with_overrides([override])


def test_override_forms_are_equivalent() -> None:
    base = sc.resolve("paper_case2_alpha_plus5")
    a = base.with_overrides({"plant_node.alpha_scale": 1.2})
    b = base.with_overrides({"plant_node": {"alpha_scale": 1.2}})
    c = base.with_overrides(["plant_node.alpha_scale=1.2"])
    assert a.sections == b.sections == c.sections
    assert a.effective(sc.PLANT_NODE)["alpha_scale"] == 1.2
    # a key without a node goes to the shared section
    assert base.with_overrides(["rate_hz=2000.0"]).rate_hz == 2000.0


def test_unknown_rig_setting_and_section_are_errors() -> None:
    with pytest.raises(sc.ScenarioError, match="unknown rig setting"):
        sc.from_document({"rig": {"speed": 3}})
    with pytest.raises(sc.ScenarioError, match="unknown section 'plant'"):
        sc.from_document({"plant": {"ros__parameters": {}}})
    with pytest.raises(sc.ScenarioError, match="no scenario 'no_such_case'"):
        sc.resolve("no_such_case")


def test_gain_parameters_follow_the_gain_set_and_the_gain_api() -> None:
    specs = {s.name: s for s in controller_node_specs("rig_1khz")}
    for law in CONTROLLERS:
        gains = make_gains(law, "rig_1khz")
        for name, value in gains.as_dict().items():
            assert specs[f"{law}.{name}"].default == value
    # a gain the API says must be > 0 is declared with a strict bound
    assert specs["ii.p1"].validate(0.0) and not specs["ii.p1"].validate(1.0)


def test_param_spec_rejects_wrong_types_with_the_parameter_name() -> None:
    spec = ParamSpec("rate_hz", 1000.0, "Hz", "rate", minimum=1.0)
    assert spec.check(2) == 2.0
    with pytest.raises(ValueError, match="rate_hz must be float"):
        spec.check("fast")
    with pytest.raises(ValueError, match="rate_hz must be >= 1"):
        spec.check(0.5)
    required = {"mode", "rate_hz", "substeps", "duration", "alpha_scale", "fallback_command"}
    assert {s.name for s in PLANT_NODE_PARAMETERS} >= required


def test_default_wall_timeout_grows_with_the_work() -> None:
    short = sc.resolve("paper_case1_nominal").with_overrides(["duration=0.1"])
    long = sc.resolve("paper_case1_nominal")
    assert default_wall_timeout(long) > default_wall_timeout(short)
    realtime = sc.resolve("realtime_1khz_demo")
    assert default_wall_timeout(realtime) > realtime.duration


@pytest.mark.parametrize("ament_prefix_path", [None, "", "empty_prefix"])
def test_scenario_names_resolve_without_a_usable_ament_index(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, ament_prefix_path: str | None
) -> None:
    # unset or empty: ament_index raises OSError; a prefix without the package: PackageNotFoundError
    monkeypatch.delenv(sc.SCENARIO_PATH_VARIABLE, raising=False)
    if ament_prefix_path is None:
        monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    elif ament_prefix_path == "empty_prefix":
        monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    else:
        monkeypatch.setenv("AMENT_PREFIX_PATH", ament_prefix_path)
    dirs = sc.scenario_dirs()
    assert SCENARIO_DIR.resolve() in {d.resolve() for d in dirs}
    assert len({d.resolve() for d in dirs}) == len(dirs)  # the package's symlinked dir is not repeated
    names = sc.available()
    assert {f.stem for f in SCENARIO_DIR.glob("*.yaml")} <= set(names)
    assert sc.resolve("paper_case1_nominal").rig.paper_case == 1
