"""The run plan: a scenario and its overrides turned, once, into everything a run starts.

``plan_run`` takes a scenario (name, file, document or ``Scenario``) and the caller's options
(overrides, law, external controller, domain, process tuning, live view, bag directory, run id)
and returns a frozen ``RunPlan``: the nodes in start order, each with its extra parameters and
its process tuning; the scenario as every node reads it (the caller's overrides, the startup
counts, the pipeline and the run id applied); the domain to claim; the wall timeout; and the
bag to check at the end. Everything that starts or shows a run reads this one plan:
``launcher.run`` (``rig graph run``, the reports, the fault matrix), the launch file
(``launch_plan.plan_launch``), ``rig graph run --dry-run``. The launcher only claims the domain,
starts, supervises and stops; it never changes the scenario.

The rules applied here (each once):

- startup counts: the plant waits for every subscriber of /plant/state, the road and the
  controller for their readers, so that the first step finds every node and the bag starts at
  step 0 (``startup_overrides``);
- the pipeline: the controller plans for the plant's d and substeps (``pipeline_overrides``);
- one run id for every node (``run_id_overrides``);
- the live view's parameters and reference lines (``view_parameters``);
- the process tuning of each node (``resolve_tuning``, ``node_tuning``).

Pure: no rclpy, no process started, no file written, no socket opened (``start_checks`` looks
at the machine: a bag destination, the view's port).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Collection, Iterable, Mapping

from rig_runtime.controller_contract import EXTERNAL_CONTROLLER
from rig_runtime.node_parameters import PROCESS_TUNING_VARIABLE, RECORDER_FLUSH_LIMIT, ProcessTuning
from rig_runtime.rig_topics import CONTROLLER_COMMAND as CONTROLLER_COMMAND_TOPIC
from rig_runtime.rig_topics import CONTROLLER_COMMAND_SAMPLED, PLANT_STATE_SAMPLED
from rig_runtime.rig_topics import CONTROLLER_STATUS as CONTROLLER_STATUS_TOPIC
from rig_runtime.rig_topics import PLANT_STATE as PLANT_STATE_TOPIC
from rig_runtime.run_identity import new_run_id
from suspension_bags.recorder_node_parameters import RECORDER_NODE_PARAMETERS
from suspension_rig.errors import RigError
from suspension_rig.graph_nodes import NODE_MODULES, RECORDER_NODE, VIEW_NODE, GraphNode, graph_nodes
from suspension_rig.law_warm_up import kernel_setup
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE, Scenario, ScenarioError, resolve

# The critical pair on SCHED_FIFO at one priority (the middle of the range): the woken plant and
# controller no longer wait behind other processes (docs/nodes.md, "Realtime tuning", has what it
# changes and what did not help: other priorities, pinning to CPUs); nice 10 for the recorder is
# what an unprivileged user can still do. A recorder at nice -10 or SCHED_FIFO 30 kept no more of
# a loaded run's bag (SCHED_FIFO lost more; docs/reliability.md, "A recorder under load"): what
# keeps a realtime bag honest is the completeness check (BagPlan), not its priority.
# gc=freeze and the road at SCHED_FIFO 10 (still above every ordinary process, so it is not
# starved, but far below the pair, so its blocks of samples never delay them): measured together
# on a quiet VM, 3-9 late commands in 60 s at d = 1 against 19-44 for the preset without them.
# Not dds=51 (the pair's middleware threads above the Python ones): 3-20x fewer late commands at
# d = 1 on a quiet machine, but both runs with one core kept busy were cut off by the deadline trip
# (docs/nodes.md, "A fourth machine, and the DDS threads' priority once more").
REALTIME_TUNING = {
    PLANT_NODE: "fifo=50,wait=set,gc=freeze",
    CONTROLLER_NODE: "fifo=50,wait=set,gc=freeze",
    ROAD_NODE: "fifo=10",  # a starved road loses the run (road_timeout): below the pair, above the rest
    RECORDER_NODE: "nice=10",
}
TUNING_PRESETS = {"none": {}, "realtime": REALTIME_TUNING}
# not a preset: the tuning the scenario file asks for (rig.tuning), else none
SCENARIO_TUNING = "scenario"

# the parameters by which a node waits for its readers before its first message
STARTUP_COUNTS = ("startup_subscribers", "startup_observers", "startup_sample_readers")
DOMAIN_IDS = range(0, 233)
AUTO_DOMAIN = "auto"
# lockstep rate assumed for the default wall timeout: a hung run is caught late, a slow one is never
# failed for being slow (docs/reliability.md, "Constants"); the plant's own command_timeout catches a
# silent node anyway
MIN_STEPS_PER_SECOND = 100.0
STARTUP_ALLOWANCE = 60.0  # [s] process start, imports and discovery, in the default wall timeout


class InvalidScenarioError(RigError):
    """The scenario with the plan's overrides is invalid (``ScenarioError``'s one line)."""


def resolve_tuning(process_tuning: str | Mapping[str, str] | None) -> dict[str, str]:
    """node -> RIG_PROCESS_TUNING text, from a preset name or a mapping; ``RigError`` if invalid."""
    if process_tuning is None:
        return {}
    if isinstance(process_tuning, str):
        if process_tuning not in TUNING_PRESETS:
            raise RigError(f"process_tuning preset must be one of {', '.join(TUNING_PRESETS)}, "
                           f"got {process_tuning!r}")
        return dict(TUNING_PRESETS[process_tuning])
    known = (*NODE_MODULES, RECORDER_NODE, VIEW_NODE)
    tuning = {}
    for node, text in process_tuning.items():
        if node not in known:
            raise RigError(f"process_tuning: unknown node {node!r}; the nodes are {', '.join(known)}")
        try:
            tuning[node] = ProcessTuning.parse(text).text()
        except ValueError as exc:
            raise RigError(f"process_tuning of {node}: {exc}") from None
    return tuning


def node_tuning(tuning: Mapping[str, str], name: str) -> str:
    """The tuning text of node ``name``: the view node, off the loop's path like the recorder, is
    tuned as the recorder unless named itself."""
    if name == VIEW_NODE and VIEW_NODE not in tuning:
        return tuning.get(RECORDER_NODE, "")
    return tuning.get(name, "")


def view_topics(view: Mapping[str, Any] | None) -> frozenset[str]:
    """The topics a view started with these parameters subscribes to (its ``topics``, default all;
    the sampled copies of /plant/state and /controller/command on its default grid)."""
    from suspension_view.live_view import DEFAULT_MAX_RATE_HZ, VIEW_TOPICS, ViewError, view_subscriptions

    if view is None:
        return frozenset()
    topics = view.get("topics")
    served = str(topics).split() if topics is not None else list(VIEW_TOPICS)
    try:
        max_rate_hz = float(view.get("max_rate_hz", DEFAULT_MAX_RATE_HZ))
        return frozenset(view_subscriptions(served, max_rate_hz).values())
    except (TypeError, ValueError, ViewError):  # view_parameters refuses the value with its reason
        return frozenset(view_subscriptions(served, DEFAULT_MAX_RATE_HZ).values())


def startup_overrides(sc: Scenario, with_recorder: bool,
                      with_view: bool | Collection[str] = False) -> dict[str, Any]:
    """The startup counts of the run's nodes, as overrides of ``sc``.

    The plant waits for every subscriber of /plant/state: a timer road has none, a recorder is one
    more (and an observer of /plant/timing, /clock and /rig/verdict); road and controller wait for
    the recorder on their topics too, so the bag starts at step 0 on every topic.

    The view node (``with_view``: True for its default topics, or the topics it subscribes to,
    ``view_topics``) is counted where it subscribes, or a plant or controller could take its match
    for the recorder's and start before the bag does: /plant/state at the plant; /controller/command
    and /controller/status (both: an observer; the command only: one more command reader) at the
    controller. A view of the status alone is not counted there (the controller counts status
    readers as observers of both topics). On its default grid the view reads the sampled copies
    instead (rig_topics.SAMPLED_COPIES), counted as ``startup_sample_readers`` of the plant and the
    controller. The rig so waits for the view *node* to start, never for a viewer to connect."""
    plant, road, controller = (sc.effective(node) for node in (PLANT_NODE, ROAD_NODE, CONTROLLER_NODE))
    subscribers, observers = plant["startup_subscribers"], plant["startup_observers"]
    if subscribers and road["timing"] == "timer":
        subscribers -= 1
    road_readers = road["startup_subscribers"]
    controller_observers = controller.get("startup_observers", 0)
    if with_recorder:
        subscribers, observers = subscribers + 1, observers + 1
        road_readers, controller_observers = road_readers + 1, controller_observers + 1
    controller_readers = controller.get("startup_subscribers")
    viewed = (view_topics({}) if with_view is True else frozenset(with_view) if with_view else frozenset())
    if PLANT_STATE_TOPIC in viewed:
        subscribers += 1
    plant_samplers = plant.get("startup_sample_readers", 0) + (PLANT_STATE_SAMPLED in viewed)
    controller_samplers = controller.get("startup_sample_readers", 0) + (CONTROLLER_COMMAND_SAMPLED in viewed)
    if {CONTROLLER_COMMAND_TOPIC, CONTROLLER_STATUS_TOPIC} <= viewed:
        controller_observers += 1
    elif CONTROLLER_COMMAND_TOPIC in viewed and controller_readers is not None:
        controller_readers += 1
    overrides: dict[str, Any] = {f"{PLANT_NODE}.startup_subscribers": subscribers,
                                 f"{PLANT_NODE}.startup_observers": observers,
                                 f"{ROAD_NODE}.startup_subscribers": road_readers}
    if "startup_observers" in controller:
        overrides[f"{CONTROLLER_NODE}.startup_observers"] = controller_observers
    if plant_samplers:
        overrides[f"{PLANT_NODE}.startup_sample_readers"] = plant_samplers
    if controller_samplers and "startup_sample_readers" in controller:
        overrides[f"{CONTROLLER_NODE}.startup_sample_readers"] = controller_samplers
    if controller_readers is not None and controller_readers != controller.get("startup_subscribers"):
        overrides[f"{CONTROLLER_NODE}.startup_subscribers"] = controller_readers
    return overrides


def with_startup_counts(sc: Scenario, with_recorder: bool,
                        with_view: bool | Collection[str] = False) -> Scenario:
    """``sc`` with the startup counts of ``startup_overrides``."""
    return sc.with_overrides(startup_overrides(sc, with_recorder, with_view))


def plant_pipeline_steps(sc: Scenario) -> int:
    """d of the plant's timing (0 for same_period; ``auto`` is pipelined in realtime)."""
    plant = sc.effective(PLANT_NODE)
    timing = plant.get("timing", "same_period")
    if timing == "auto":
        timing = "pipelined" if plant["mode"] == "realtime" else "same_period"
    return int(plant["pipeline_steps"]) if timing == "pipelined" else 0


def pipeline_overrides(sc: Scenario) -> dict[str, Any]:
    """The controller plans for the plant's d and substeps (its commands say d, and a profile has one
    sub-command per substep; the plant rejects others)."""
    controller = sc.effective(CONTROLLER_NODE)
    overrides: dict[str, Any] = {}
    if "pipeline_steps" in controller:
        overrides[f"{CONTROLLER_NODE}.pipeline_steps"] = plant_pipeline_steps(sc)
    if "substeps" in controller:
        overrides[f"{CONTROLLER_NODE}.substeps"] = sc.effective(PLANT_NODE)["substeps"]
    return overrides


def with_pipeline(sc: Scenario) -> Scenario:
    """``sc`` with the controller's d and substeps of ``pipeline_overrides``."""
    overrides = pipeline_overrides(sc)
    return sc.with_overrides(overrides) if overrides else sc


def run_id_overrides(sc: Scenario, run_id: str) -> dict[str, Any]:
    """Every node of the run (that knows the parameter) gets the same run id."""
    return {f"{node}.run_id": run_id for node in NODE_MODULES if "run_id" in sc.effective(node)}


def with_run_id(sc: Scenario, run_id: str) -> Scenario:
    """``sc`` with ``run_id`` for every node (a hand-started node of a fault check, say)."""
    return sc.with_overrides(run_id_overrides(sc, run_id))


def view_parameters(sc: Scenario, view: Mapping[str, Any]) -> dict[str, Any]:
    """The view node's parameters: ``view``'s (checked against its table) and the reference lines
    of the scenario's true plant (``plant_facts``: travel limit, spool stop, theta*). ``RigError``
    for an unknown or invalid one (whether its port is free now: ``start_checks``)."""
    from rig_runtime.node_parameters import check_values, spec_table
    from suspension_rig.plant_facts import plant_facts
    from suspension_view.live_view import Reference, view_node_specs

    facts = Reference.from_facts(plant_facts(sc))
    values: dict[str, Any] = {"travel_limit": facts.travel_limit, "spool_limit": facts.spool_limit,
                              "theta_true": facts.theta_true}
    try:
        values.update(check_values(spec_table(view_node_specs()), dict(view), VIEW_NODE))
    except ValueError as exc:
        raise RigError(f"view: {exc}") from None
    return values


def default_wall_timeout(scenario: Scenario) -> float:
    """How long a run may take before the launcher gives up (without the recorder's allowance)."""
    if scenario.mode == "realtime":
        return STARTUP_ALLOWANCE + 1.5 * scenario.duration
    return STARTUP_ALLOWANCE + scenario.steps / MIN_STEPS_PER_SECOND


def recorded_topics_left_out() -> frozenset[str]:
    """The topics the run's recorder leaves out (its ``exclude`` default)."""
    default = next(spec.default for spec in RECORDER_NODE_PARAMETERS if spec.name == "exclude")
    return frozenset(str(topic) for topic in default) if isinstance(default, tuple) else frozenset()


def check_domain_id(domain_id: int | str | None) -> None:
    """0..232, ``"auto"``, or None (the environment's: ``ros2 launch``); ``RigError`` otherwise."""
    if domain_id is None or domain_id == AUTO_DOMAIN:
        return
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or domain_id not in DOMAIN_IDS:
        raise RigError(f"domain_id must be an integer in 0..232 or 'auto', got {domain_id!r}")


@dataclass(frozen=True)
class NodePlan:
    """One node process: its ROS name, its module (``python -m``; ``package`` and ``executable``
    for ``ros2 run``), the parameters it gets beyond the params file, its process tuning and
    what its environment gets on top of the run's (``RIG_PROCESS_TUNING``)."""

    name: str
    module: str
    package: str
    executable: str
    parameters: Mapping[str, Any]  # read-only
    tuning: str  # RIG_PROCESS_TUNING text ("": none)
    environment: tuple[tuple[str, str], ...]

    @classmethod
    def of(cls, node: GraphNode, tuning: str) -> "NodePlan":
        environment = ((PROCESS_TUNING_VARIABLE, tuning),) if tuning else ()
        return cls(node.name, node.module, node.package, node.executable,
                   MappingProxyType(dict(node.parameters)), tuning, environment)


@dataclass(frozen=True)
class BagPlan:
    """The run's bag and how it is checked once closed: every message the nodes say they sent on
    a recorded topic (all but ``left_out``) must be in it, on the grid of ``rate_hz``."""

    directory: Path
    rate_hz: float
    left_out: frozenset[str]


@dataclass(frozen=True)
class RunPlan:
    """Everything one run starts, decided before anything starts. Frozen: nothing after
    ``plan_run`` changes it (``scenario`` is itself a validated copy that nobody mutates)."""

    scenario: Scenario  # what the params file holds: overrides, startup counts, pipeline, run id
    run_id: str
    domain_id: int | str | None  # 0..232, "auto" (the launcher picks a free one), None: the environment's
    nodes: tuple[NodePlan, ...]  # in start order
    tuning: Mapping[str, str]  # node -> RIG_PROCESS_TUNING text, as asked (read-only)
    view: Mapping[str, Any] | None  # the view node's parameters, None without a view
    bag: BagPlan | None
    wall_timeout: float  # [s]
    external_controller: bool
    # what the launcher reads, as plain values: it never asks the scenario
    name: str  # the scenario's
    mode: str  # lockstep | realtime
    controller: str  # the law the run's controller runs (``external`` when it is not the rig's)
    pipeline_steps: int  # d
    startup_timeout: float  # [s] the plant's wait for the other nodes (an external controller)
    params_text: str  # the ROS params file every node gets
    headline: str  # one line: scenario, law, mode, rate, duration, steps
    # the controller parameters its compiled kernels depend on (law_warm_up), None: it runs none
    law_kernels: Mapping[str, Any] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n.name for n in self.nodes)

    def node(self, name: str) -> NodePlan:
        return next(n for n in self.nodes if n.name == name)

    def startup_counts(self) -> dict[str, dict[str, int]]:
        """node -> its ``startup_*`` parameters, as planned."""
        counts = {}
        for name in (ROAD_NODE, CONTROLLER_NODE, PLANT_NODE):
            if name in self.names:
                values = self.scenario.effective(name)
                counts[name] = {k: int(values[k]) for k in STARTUP_COUNTS if k in values}
        return counts

    def params_document(self) -> dict[str, Any]:
        """The ROS params file every node gets (``Scenario.params_document``)."""
        return self.scenario.params_document()

    def describe(self) -> str:
        """The plan in words (``rig graph run --dry-run``): nodes, parameters, counts, params file."""
        sc = self.scenario
        domain = ("the environment's" if self.domain_id is None
                  else "auto (the first free one)" if self.domain_id == AUTO_DOMAIN else str(self.domain_id))
        lines = [
            f"run plan: scenario {sc.name} ({sc.path or 'a document'}), controller {self.controller}, "
            f"{sc.mode} at {sc.rate_hz:g} Hz for {sc.duration:g} s ({sc.steps} steps)",
            f"  run id {self.run_id}, ROS_DOMAIN_ID {domain}, wall timeout {self.wall_timeout:g} s",
            f"  pipeline: d = {self.pipeline_steps}, "
            f"{sc.effective(PLANT_NODE)['substeps']} substeps",
            "  nodes (start order):",
        ]
        counts = self.startup_counts()
        for node in self.nodes:
            extra = " ".join(f"{k}={v!r}" for k, v in sorted(node.parameters.items()))
            count = " ".join(f"{k}={v}" for k, v in counts.get(node.name, {}).items())
            lines.append(f"    {node.name}: python -m {node.module}"
                         + (f", RIG_PROCESS_TUNING={node.tuning}" if node.tuning else "")
                         + (f", {count}" if count else "") + (f", {extra}" if extra else ""))
        if self.law_kernels is not None:
            lines.append("  compiled first (law_warm_up): " + ", ".join(
                f"{k}={v!r}" for k, v in self.law_kernels.items()))
        if self.bag is not None:
            lines.append(f"  bag: {self.bag.directory}, checked against what the nodes sent on every "
                         f"topic but {', '.join(sorted(self.bag.left_out))}")
        lines.append("  params file:")
        lines.extend("    " + line for line in self.params_text.splitlines())
        return "\n".join(lines)


def plan_run(
    scenario: Path | str | Mapping[str, Any] | Scenario,
    *,
    domain_id: int | str | None = None,
    overrides: Mapping[str, Any] | Iterable[str] | None = None,
    record_dir: str | Path | None = None,
    tuning: str | Mapping[str, str] | None = None,
    view: Mapping[str, Any] | None = None,
    external_controller: bool = False,
    run_id: str | None = None,
) -> RunPlan:
    """The complete plan of one run; ``RigError`` naming what is wrong, before anything starts.

    ``overrides``: ``{"plant_node.alpha_scale": 1.05}``, ``{"plant_node": {...}}`` or
    ``["plant_node.alpha_scale=1.05"]`` (``Scenario.with_overrides``). ``domain_id``: 0..232,
    ``"auto"`` or None (the environment's). ``record_dir``: also the recorder, writing its bag
    there. ``tuning``: a preset (``none``, ``realtime``), node -> ``ProcessTuning`` text,
    ``"scenario"`` (the scenario's ``rig.tuning``, else none) or None (none). ``view``: also the
    Foxglove live view with these parameters (``{}``: port 8765 on 127.0.0.1).
    ``external_controller``: no controller node; the plant waits for the one on the domain.
    ``run_id``: the run's identity (default: a new one). The wall timeout is the scenario's
    ``rig.wall_timeout``, else ``default_wall_timeout`` plus the recorder's flush allowance.
    """
    if external_controller and domain_id == AUTO_DOMAIN:
        raise RigError("an external controller runs on a domain of its own choosing: give its "
                       "--domain-id (or ROS_DOMAIN_ID), not auto")
    check_domain_id(domain_id)
    try:
        base = resolve(scenario).with_overrides(overrides)
        per_node = resolve_tuning(base.rig.tuning if tuning == SCENARIO_TUNING else tuning)
        run_id = run_id or new_run_id()
        with_recorder = bool(record_dir)
        # every derived parameter from the caller's scenario, applied at once
        derived = {**startup_overrides(base, with_recorder, view_topics(view)),
                   **pipeline_overrides(base), **run_id_overrides(base, run_id)}
        sc = base.with_overrides(derived)
        view_values = view_parameters(sc, view) if view is not None else None
    except ScenarioError as exc:
        raise InvalidScenarioError(str(exc)) from None
    nodes = tuple(
        NodePlan.of(node, node_tuning(per_node, node.name))
        for node in graph_nodes(record_dir if with_recorder else None, view_values,
                                controller=not external_controller))
    # a recorded run: the plant may wait at its end for a recorder that lags (RECORDER_FLUSH_LIMIT)
    recorder_allowance = RECORDER_FLUSH_LIMIT if with_recorder else 0.0
    timeout = sc.rig.wall_timeout or default_wall_timeout(sc) + recorder_allowance
    bag = BagPlan(Path(record_dir), sc.rate_hz, recorded_topics_left_out()) if record_dir else None
    return RunPlan(
        scenario=sc, run_id=run_id, domain_id=domain_id, nodes=nodes,
        tuning=MappingProxyType(per_node),
        view=MappingProxyType(view_values) if view_values is not None else None,
        bag=bag, wall_timeout=timeout, external_controller=external_controller,
        name=sc.name, mode=sc.mode,
        controller=EXTERNAL_CONTROLLER if external_controller else sc.controller,
        pipeline_steps=plant_pipeline_steps(sc),
        startup_timeout=float(sc.effective(PLANT_NODE)["startup_timeout"]), params_text=sc.params_text(),
        headline=(f"scenario {sc.name}: {sc.controller}, {sc.mode} at {sc.rate_hz:g} Hz for "
                  f"{sc.duration:g} s ({sc.steps} steps)"),
        law_kernels=(None if external_controller or all(n.name != CONTROLLER_NODE for n in nodes)
                     else _frozen(kernel_setup(sc.effective(CONTROLLER_NODE)))),
    )


def _frozen(values: Mapping[str, Any] | None) -> Mapping[str, Any] | None:
    return None if values is None else MappingProxyType(dict(values))
