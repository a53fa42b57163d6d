"""Scenario files: ROS params files for the rig's three nodes plus a ``rig:`` section.

A scenario (``ros2_ws/scenarios/*.yaml``) has one ``ros__parameters`` section per node
(``road_node``, ``plant_node``, ``controller_node``), optionally a ``/**`` section shared by all
three (``rate_hz`` and ``duration`` belong there, so the nodes cannot disagree), and a ``rig:``
section that only the launcher reads:

    rig:
      description: one line
      controllers: [ii, backstepping]   # the laws a case compares (`rig graph run` runs each)
      paper_case: 1                     # the paper's case number, if it is one (docs/model.md)
      wall_timeout: 120.0               # [s] the launcher gives up after this long
      tuning: realtime                  # the process tuning `rig graph run` applies by default
      late_share_floor_factor: 3.0      # realtime: tolerate this times the OS floor's late share too

Everything is checked against the nodes' parameter tables before any process starts: unknown
names, wrong types and out-of-range values are errors naming the node and parameter, and an
integer given for a float parameter is widened (so `2` means 2.0, not a rejected INTEGER).
Pure Python: no rclpy.
"""

from __future__ import annotations

import copy
import difflib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

from quarter_car_plant.plant_node_parameters import PLANT_NODE_PARAMETERS
from rig_runtime.node_parameters import ParamSpec, check_values, spec_table
from road_profile.road_node_parameters import road_node_specs
from suspension_controllers.controller_node_parameters import controller_node_specs
from suspension_rig.assignments import AssignmentError, parse_assignment
from suspension_sim.simulator import MemoryLimitError, check_run_memory

ROAD_NODE = "road_node"
PLANT_NODE = "plant_node"
CONTROLLER_NODE = "controller_node"
NODES = (ROAD_NODE, PLANT_NODE, CONTROLLER_NODE)
ALL_NODES = "/**"
RIG_SECTION = "rig"
RIG_KEYS = ("description", "controllers", "paper_case", "wall_timeout", "tuning", "late_share_floor_factor")
# the launcher's process-tuning presets (run_plan.TUNING_PRESETS; a test keeps the two equal)
TUNING_NAMES = ("none", "realtime")
SHARED_MUST_AGREE = ("rate_hz",)  # the nodes' timelines must be the same one
SCENARIO_PATH_VARIABLE = "RIG_SCENARIO_PATH"
MAX_SCENARIO_BYTES = 1 << 20  # the shipped ones are ~1 kB; a bigger file is a wrong path


class ScenarioError(ValueError):
    """A scenario file or override is invalid; the message names the file, node and parameter."""


def node_specs(node: str, gain_set: str = "paper") -> dict[str, ParamSpec]:
    if node == PLANT_NODE:
        return spec_table(PLANT_NODE_PARAMETERS)
    if node == ROAD_NODE:
        return spec_table(road_node_specs())
    if node == CONTROLLER_NODE:
        return spec_table(controller_node_specs(gain_set))
    raise ScenarioError(f"unknown node {node!r}; the rig's nodes are {', '.join(NODES)}")


@dataclass
class RigSettings:
    description: str = ""
    controllers: tuple[str, ...] = ()
    paper_case: int | None = None
    wall_timeout: float | None = None
    tuning: str | None = None  # the process tuning the scenario is meant to run with (`rig graph run`)
    # realtime: the late share tolerated is at least this times the machine's OS floor's share
    # (suspension_rig.realtime_tolerance); None: plant_node.verdict.max_late_share alone
    late_share_floor_factor: float | None = None


@dataclass
class Scenario:
    """A validated scenario. ``sections`` is what goes into the ROS params file."""

    name: str
    path: Path | None
    rig: RigSettings
    sections: dict[str, dict[str, Any]] = field(default_factory=dict)  # node or /** -> params

    def effective(self, node: str) -> dict[str, Any]:
        """The node's parameters as ROS will set them: table defaults, then /**, then its own."""
        gain_set = self._explicit(CONTROLLER_NODE).get("gain_set", "paper")
        specs = node_specs(node, gain_set)
        values: dict[str, Any] = {name: spec.default for name, spec in specs.items()}
        values.update(self._explicit(node))
        return values

    def _explicit(self, node: str) -> dict[str, Any]:
        specs = node_specs(node, self.sections.get(CONTROLLER_NODE, {}).get("gain_set", "paper"))
        values = {k: v for k, v in self.sections.get(ALL_NODES, {}).items() if k in specs}
        values.update(self.sections.get(node, {}))
        return values

    @property
    def controller(self) -> str:
        return str(self.effective(CONTROLLER_NODE)["controller"])

    @property
    def mode(self) -> str:
        return str(self.effective(PLANT_NODE)["mode"])

    @property
    def rate_hz(self) -> float:
        return float(self.effective(PLANT_NODE)["rate_hz"])

    @property
    def duration(self) -> float:
        return float(self.effective(PLANT_NODE)["duration"])

    @property
    def steps(self) -> int:
        return round(self.duration * self.rate_hz)

    def with_overrides(self, overrides: Mapping[str, Any] | Iterable[str] | None) -> "Scenario":
        """A validated copy with overrides: ``{"plant_node.alpha_scale": 1.05}``, ``{"plant_node":
        {"alpha_scale": 1.05}}``, or strings ``"plant_node.alpha_scale=1.05"`` (value parsed as
        YAML). A key without a node (``rate_hz``, ``ii.p1``) goes to the ``/**`` section."""
        sections = copy.deepcopy(self.sections)
        for node, name, value in _parse_overrides(overrides):
            sections.setdefault(node, {})[name] = value
        return build(self.name, self.path, self.rig, sections)

    def params_document(self) -> dict[str, Any]:
        """The ROS params file (without the rig section, which rcl would refuse)."""
        doc: dict[str, Any] = {}
        for section in (ALL_NODES, *NODES):
            values = self.sections.get(section)
            if values:
                doc[section] = {"ros__parameters": {k: _yaml_value(v) for k, v in sorted(values.items())}}
        return doc

    def params_text(self) -> str:
        """The ROS params file's text: a header naming the scenario, then ``params_document``."""
        source = self.path or "a dict"
        header = f"# rig scenario {self.name} (generated from {source}; the rig: section is left out)\n"
        return header + yaml.safe_dump(self.params_document(), sort_keys=False)

    def write_params_file(self, path: Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.params_text())
        return path


def _yaml_value(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _parse_overrides(overrides: Mapping[str, Any] | Iterable[str] | None) -> list[tuple[str, str, Any]]:
    if not overrides:
        return []
    items: list[tuple[str, Any]] = []
    if isinstance(overrides, Mapping):
        for key, value in overrides.items():
            if key in (*NODES, ALL_NODES) and isinstance(value, Mapping):
                items.extend((f"{key}.{k}", v) for k, v in _flatten(value))
            else:
                items.append((str(key), value))
    else:
        for text in overrides:
            # the rig's one value parser (YAML 1.2 scalars: 1e9 is a number, not a string)
            try:
                items.append(parse_assignment(str(text), "override", "node.parameter=value"))
            except AssignmentError as exc:
                raise ScenarioError(str(exc)) from None
    parsed = []
    for key, value in items:
        head, _, rest = key.partition(".")
        if rest and head not in NODES and (
            head.endswith("_node") or difflib.get_close_matches(head, NODES, n=1, cutoff=0.8)
        ):
            # a typo of a node name would otherwise read as a /** parameter "road_nod.x"
            raise ScenarioError(f"override {key!r}: unknown node {head!r}; the rig's nodes are "
                                f"{', '.join(NODES)}")
        if head in NODES or head in (ALL_NODES, "all"):
            if not rest:
                raise ScenarioError(f"override {key!r} names a node but no parameter")
            parsed.append((ALL_NODES if head == "all" else head, rest, value))
        else:
            parsed.append((ALL_NODES, key, value))
    return parsed


def _flatten(values: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Nested parameter maps as ROS reads them: {ii: {p1: 1}} -> ii.p1."""
    out: list[tuple[str, Any]] = []
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.extend(_flatten(value, name + "."))
        else:
            out.append((name, value))
    return out


def _rig_settings(raw: Any, where: str) -> RigSettings:
    if raw is None:
        return RigSettings()
    if not isinstance(raw, Mapping):
        raise ScenarioError(f"{where}: the rig section must be a mapping, got {raw!r}")
    unknown = sorted(set(raw) - set(RIG_KEYS))
    if unknown:
        raise ScenarioError(
            f"{where}: unknown rig setting(s) {', '.join(unknown)}; known: {', '.join(RIG_KEYS)}"
        )
    controllers = raw.get("controllers", ())
    if isinstance(controllers, str):
        controllers = (controllers,)
    if not isinstance(controllers, (list, tuple)) or not all(isinstance(c, str) for c in controllers):
        raise ScenarioError(
            f"{where}: rig.controllers must be a list of controller names, got {controllers!r}"
        )
    paper_case = raw.get("paper_case")
    if paper_case is not None and (isinstance(paper_case, bool) or paper_case not in (1, 2, 3, 4, 5)):
        raise ScenarioError(f"{where}: rig.paper_case must be 1..5, got {paper_case!r}")
    timeout = raw.get("wall_timeout")
    if timeout is not None:
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
            raise ScenarioError(
                f"{where}: rig.wall_timeout must be a positive number of seconds, got {timeout!r}"
            )
        timeout = float(timeout)
    tuning = raw.get("tuning")
    if tuning is not None and tuning not in TUNING_NAMES:
        raise ScenarioError(f"{where}: rig.tuning must be one of {', '.join(TUNING_NAMES)}, got {tuning!r}")
    factor = raw.get("late_share_floor_factor")
    if factor is not None:
        # below 1 would ask a run for less lateness than the machine's own wake-ups allow
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not 1.0 <= factor <= 100.0:
            raise ScenarioError(
                f"{where}: rig.late_share_floor_factor must be a number in [1, 100], got {factor!r}"
            )
        factor = float(factor)
    return RigSettings(
        description=str(raw.get("description", "")),
        controllers=tuple(controllers),
        paper_case=paper_case,
        wall_timeout=timeout,
        tuning=tuning,
        late_share_floor_factor=factor,
    )


def _sections_from_document(doc: Mapping[str, Any], where: str) -> dict[str, dict[str, Any]]:
    sections: dict[str, dict[str, Any]] = {}
    for key, body in doc.items():
        if key == RIG_SECTION:
            continue
        if key not in (*NODES, ALL_NODES):
            raise ScenarioError(
                f"{where}: unknown section {key!r}; "
                f"sections are {', '.join((RIG_SECTION, ALL_NODES, *NODES))}"
            )
        if body is None:
            continue
        if not isinstance(body, Mapping) or set(body) != {"ros__parameters"}:
            raise ScenarioError(f"{where}: section {key!r} must hold exactly one key, ros__parameters")
        params = body["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise ScenarioError(f"{where}: {key}.ros__parameters must be a mapping")
        sections[key] = dict(_flatten(params))
    return sections


def build(
    name: str, path: Path | None, rig: RigSettings, sections: Mapping[str, Mapping[str, Any]]
) -> Scenario:
    """Validate and type-coerce the sections; ScenarioError naming what is wrong."""
    where = str(path) if path else name
    sections = {k: dict(v) for k, v in sections.items()}
    for key in sections:
        if key not in (*NODES, ALL_NODES):
            raise ScenarioError(f"{where}: unknown node {key!r}; the rig's nodes are {', '.join(NODES)}")
    gain_set = sections.get(CONTROLLER_NODE, {}).get("gain_set", "paper")
    try:
        tables = {node: node_specs(node, gain_set) for node in NODES}
    except ValueError as exc:
        raise ScenarioError(f"{where}: controller_node: {exc}") from None
    checked: dict[str, dict[str, Any]] = {}
    shared = sections.get(ALL_NODES, {})
    for pname, value in shared.items():
        owners = [n for n in NODES if pname in tables[n]] or ([] if pname != "use_sim_time" else list(NODES))
        if not owners:
            raise ScenarioError(f"{where}: no node has parameter {pname!r} (in the {ALL_NODES} section)")
        try:
            coerced = {check_values(tables[n], {pname: value}, n)[pname] for n in owners}
        except ValueError as exc:
            raise ScenarioError(f"{where}: {ALL_NODES}: {exc}") from None
        if len(coerced) != 1:  # e.g. an int for one node's int and another's float: keep it exact
            raise ScenarioError(f"{where}: {ALL_NODES}.{pname} has different types in {', '.join(owners)}")
        checked.setdefault(ALL_NODES, {})[pname] = coerced.pop()
    for node in NODES:
        if node in sections:
            try:
                checked[node] = check_values(tables[node], sections[node], node)
            except ValueError as exc:
                raise ScenarioError(f"{where}: {exc}") from None
    scenario = Scenario(name=name, path=path, rig=rig, sections=checked)
    for pname in SHARED_MUST_AGREE:
        # 0 is "the plant's, asked at start-up" (road_node's rate_hz): it cannot disagree
        values = {node: scenario.effective(node)[pname] for node in NODES if scenario.effective(node)[pname]}
        if len(set(values.values())) != 1:
            detail = ", ".join(f"{n} {v}" for n, v in values.items())
            raise ScenarioError(
                f"{where}: {pname} differs between nodes ({detail}); set it in the {ALL_NODES} section"
            )
    known = set(tables[CONTROLLER_NODE]["controller"].choices)
    for law in rig.controllers:
        if law not in known:
            raise ScenarioError(
                f"{where}: rig.controllers: unknown controller {law!r}; known: {', '.join(sorted(known))}"
            )
    steps = scenario.duration * scenario.rate_hz
    if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise ScenarioError(
            f"{where}: duration {scenario.duration} s is not a whole number of samples "
            f"at {scenario.rate_hz} Hz"
        )
    # road_node computes the whole road at startup (~90 B/sample) and the report checks every
    # run against the offline simulator (simulator.SCALAR_BYTES_PER_SAMPLE): refuse here, before
    # any process starts, what would exhaust memory there
    try:
        check_run_memory(scenario.duration, scenario.rate_hz, what="the scenario")
    except MemoryLimitError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return scenario


def from_document(doc: Any, name: str = "scenario", path: Path | None = None) -> Scenario:
    where = str(path) if path else name
    if not isinstance(doc, Mapping):
        raise ScenarioError(
            f"{where}: a scenario must be a YAML mapping of sections, got {type(doc).__name__}"
        )
    rig = _rig_settings(doc.get(RIG_SECTION), where)
    return build(name, path, rig, _sections_from_document(doc, where))


class _ScenarioLoader(yaml.SafeLoader):
    """PyYAML's safe loader without aliases: a scenario needs none, and nested aliases (a "billion
    laughs" file of a few hundred bytes) would expand into billions of parameters when flattened."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.MarkedYAMLError(None, None, "aliases (*name) are not allowed in a scenario",
                                       event.start_mark)
        return super().compose_node(parent, index)


def load(path: Path | str) -> Scenario:
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"scenario {path} is a directory, not a YAML file")
    if path.exists() and not path.is_file():
        # /dev/zero or a FIFO would be read forever
        raise ScenarioError(f"scenario {path} is not a regular file")
    try:
        if path.stat().st_size > MAX_SCENARIO_BYTES:
            raise ScenarioError(
                f"scenario {path} is {path.stat().st_size} bytes, over {MAX_SCENARIO_BYTES}: not a scenario"
            )
        doc = yaml.load(path.read_text(encoding="utf-8"), Loader=_ScenarioLoader)  # noqa: S506 (safe)
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{path}: not a text scenario file (byte {exc.start} is not UTF-8)"
        ) from None
    except yaml.YAMLError as exc:
        # the first line of PyYAML's message says what, the mark where: keep it to one line
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioError(f"{path}: not valid YAML{at}: {problem}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not valid YAML: nested too deeply") from None
    if doc is None:
        raise ScenarioError(f"{path}: the scenario file is empty")
    return from_document(doc, path.stem, path)


def scenario_dirs() -> list[Path]:
    """Where scenario names are looked up: $RIG_SCENARIO_PATH, the source tree, the package's own
    scenarios (a symlink to the source tree's), the ament share; existing ones, without repeats."""
    dirs = [Path(p) for p in os.environ.get(SCENARIO_PATH_VARIABLE, "").split(os.pathsep) if p]
    dirs.append(Path(__file__).resolve().parents[3] / "ros2_ws" / "scenarios")
    dirs.append(Path(__file__).resolve().parents[1] / "scenarios")
    share = _ament_share_dir()
    if share is not None:
        dirs.append(share / "scenarios")
    unique: list[Path] = []
    for d in dirs:
        if d.is_dir() and d.resolve() not in {u.resolve() for u in unique}:
            unique.append(d)
    return unique


def _ament_share_dir() -> Path | None:
    """The installed package's share directory, or None without a usable ament index."""
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory("suspension_rig"))
    except (LookupError, OSError, ValueError):
        # PackageNotFoundError is a KeyError (LookupError); an unset or empty AMENT_PREFIX_PATH
        # raises EnvironmentError (OSError): the source tree's scenarios still work without it
        return None


def available() -> dict[str, Path]:
    """Scenario name -> file, first directory wins."""
    found: dict[str, Path] = {}
    for d in scenario_dirs():
        for f in sorted(d.glob("*.yaml")):
            found.setdefault(f.stem, f)
    return found


def resolve(scenario: Path | str | Mapping[str, Any] | Scenario) -> Scenario:
    """A Scenario from a Scenario, a parsed document, a file path or a scenario name."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, Mapping):
        return from_document(scenario)
    path = Path(scenario)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return load(path)
    names = available()
    if str(scenario) in names:
        return load(names[str(scenario)])
    raise ScenarioError(
        f"no scenario {str(scenario)!r}: not a file, and not one of {', '.join(names) or 'none'} "
        f"(looked in {', '.join(str(d) for d in scenario_dirs()) or 'no directory'})"
    )
