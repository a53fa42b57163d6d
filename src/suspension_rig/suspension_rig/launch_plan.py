"""What ``rig.launch.py`` starts, with which parameters, and in which order it stops it.

The launch file's side of a run plan (``run_plan.plan_run``, the one plan ``rig graph run``
carries out too): ``plan_launch`` turns the plan into ``ros2 run`` rows and writes its params
file; ``StopSequence`` decides at each node's exit what the launch does next. Pure Python (no
``launch`` import) so the launch file stays a thin translation into launch actions and this
logic is unit-tested without a ROS install (tests/suspension_rig/test_launch_file.py). The stop
order is the launcher's (``graph_nodes.stop_stages``), so ``ros2 launch`` and ``rig graph run``
start the same graph and stop it the same way:

1. the plant exits when it has published the state at t = ``duration`` (or fails);
2. then the road and controller nodes are asked to stop (SIGINT, SIGTERM after
   ``SIGINT_TIMEOUT``, SIGKILL ``SIGTERM_TIMEOUT`` later);
3. when both have exited, the recorder is asked to stop: it is last so that the bag holds every
   message the others sent before they exited (they wait for its acknowledgements);
4. when every node has exited, the launch shuts down.

A node other than the plant that exits before the plant is done is a failure: it is logged (the
plant carries on with its fallback command, as under the launcher) and the stop order is kept.
"""

from __future__ import annotations

import signal
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from suspension_rig.graph_nodes import SIGINT_TIMEOUT, SIGTERM_TIMEOUT
from suspension_rig.graph_nodes import stop_stages as _stop_stages
from suspension_rig.run_plan import SCENARIO_TUNING, RunPlan, plan_run
from suspension_rig.run_result import PLANT_EXIT_MEANINGS
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, Scenario
from suspension_rig.start_checks import check_view_port

ParameterSource = str | Mapping[str, Any]  # a params file path, or a dict of parameters


@dataclass(frozen=True)
class NodeLaunch:
    """One node process: ``ros2 run <package> <executable> --ros-args -r __node:=<name> ...``."""

    name: str
    package: str
    executable: str
    parameters: tuple[ParameterSource, ...]
    sigterm_timeout: float = SIGINT_TIMEOUT  # [s] after SIGINT until SIGTERM
    sigkill_timeout: float = SIGTERM_TIMEOUT  # [s] after SIGTERM until SIGKILL
    environment: tuple[tuple[str, str], ...] = ()  # added to the launch's (RIG_PROCESS_TUNING)


@dataclass(frozen=True)
class LaunchPlan:
    run: RunPlan
    params_file: Path
    nodes: tuple[NodeLaunch, ...]  # in start order

    @property
    def scenario(self) -> Scenario:
        """The scenario as the nodes read it (``RunPlan.scenario``)."""
        return self.run.scenario

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n.name for n in self.nodes)

    def node(self, name: str) -> NodeLaunch:
        return next(n for n in self.nodes if n.name == name)

    def summary(self) -> str:
        sc = self.scenario
        law = sc.controller if CONTROLLER_NODE in self.names else (
            f"an external controller (the plant waits {sc.effective(PLANT_NODE)['startup_timeout']:g} s for "
            "one subscribing to /plant/state and publishing /controller/command: "
            "docs/controller_contract.md)")
        return (f"rig scenario {sc.name}: {law}, {sc.mode} at {sc.rate_hz:g} Hz for "
                f"{sc.duration:g} s ({sc.steps} steps), nodes {', '.join(self.names)}, "
                f"params {self.params_file}")


def plan_launch(
    scenario: Path | str | Mapping[str, Any] | Scenario,
    *,
    params_dir: Path,
    overrides: Mapping[str, Any] | Iterable[str] | None = None,
    record_dir: str | Path | None = None,
    tuning: str | Mapping[str, str] | None = None,
    view: Mapping[str, Any] | None = None,
    external_controller: bool = False,
) -> LaunchPlan:
    """The nodes to start for ``scenario`` (``run_plan.plan_run``); writes its params file into
    ``params_dir``.

    ``overrides`` as ``Scenario.with_overrides`` (``["plant_node.alpha_scale=1.05"]``);
    ``record_dir``: also start the recorder, writing its bag there; ``tuning``: a preset
    ``none``/``realtime`` or node -> text (None or "": the scenario's ``rig.tuning``, else none);
    ``view``: also start the Foxglove live view with these parameters (``{}``: port 8765 on
    127.0.0.1; its port is checked now); ``external_controller``: no controller node, the plant
    waits for the one on the domain. RigError if invalid.
    """
    plan = plan_run(scenario, overrides=overrides, record_dir=record_dir or None,
                    tuning=tuning or SCENARIO_TUNING, view=view, external_controller=external_controller)
    check_view_port(plan)
    params_file = plan.scenario.write_params_file(Path(params_dir) / f"{plan.scenario.name}.params.yaml")
    nodes = []
    for node in plan.nodes:
        params: tuple[ParameterSource, ...] = (str(params_file),)
        if node.parameters:
            params += (dict(node.parameters),)
        nodes.append(NodeLaunch(node.name, node.package, node.executable, params,
                                environment=node.environment))
    return LaunchPlan(plan, params_file, tuple(nodes))


def stop_stages(names: Sequence[str]) -> list[tuple[str, ...]]:
    """After the plant: the others in the graph's stop stages (``graph_nodes.stop_stages``)."""
    return _stop_stages([n for n in names if n != PLANT_NODE])


@dataclass(frozen=True)
class Log:
    message: str
    failure: bool = False


@dataclass(frozen=True)
class Stop:
    nodes: tuple[str, ...]


@dataclass(frozen=True)
class Finish:
    reason: str


Step = Log | Stop | Finish


@dataclass
class StopSequence:
    """Decides, at each node's exit, what the launch does next (``exited`` returns the steps)."""

    names: tuple[str, ...]
    running: set[str] = field(init=False)
    asked_to_stop: set[str] = field(default_factory=set, init=False)
    plant_done: bool = field(default=False, init=False)
    finished: bool = field(default=False, init=False)
    failures: list[str] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        if PLANT_NODE not in self.names:
            raise ValueError(f"the stop sequence is driven by {PLANT_NODE}, which is not among {self.names}")
        self.running = set(self.names)

    def exited(self, name: str, returncode: int, *, shutting_down: bool = False) -> list[Step]:
        """``name`` exited with ``returncode``. ``shutting_down``: the launch is already shutting
        down (Ctrl-C): every node got SIGINT at once, so only failures are logged."""
        self.running.discard(name)
        steps: list[Step] = []
        if name == PLANT_NODE:
            self.plant_done = True
            if returncode == 0:
                steps.append(Log(f"{PLANT_NODE} finished the scenario"))
            else:
                meaning = PLANT_EXIT_MEANINGS.get(returncode, _signal_meaning(returncode) or "see its output")
                steps.append(self._failure(f"{PLANT_NODE} exited with code {returncode} ({meaning})"))
        elif not self.plant_done and not shutting_down:
            steps.append(self._failure(
                f"{name} exited with code {returncode} before {PLANT_NODE} finished "
                f"({_signal_meaning(returncode) or 'nobody asked it to stop'}); the plant carries on "
                f"with its fallback and the others are stopped in order when it is done"
            ))
        elif returncode != 0:
            meaning = _signal_meaning(returncode)
            steps.append(self._failure(f"{name} exited with code {returncode} when stopped"
                                       + (f" ({meaning})" if meaning else "")))
        if self.plant_done and not shutting_down:
            steps.extend(self._advance())
        return steps

    def _failure(self, message: str) -> Log:
        self.failures.append(message)
        return Log(message, failure=True)

    def _advance(self) -> list[Step]:
        for stage in stop_stages(self.names):
            alive = [n for n in stage if n in self.running]
            if alive:
                ask = tuple(n for n in alive if n not in self.asked_to_stop)
                self.asked_to_stop.update(ask)
                return [Stop(ask)] if ask else []  # wait until this stage has exited
        if self.finished:
            return []
        self.finished = True
        if self.failures:
            return [Log(f"rig: {len(self.failures)} failure(s): " + "; ".join(self.failures), failure=True),
                    Finish(f"rig done with {len(self.failures)} failure(s)")]
        return [Finish("rig done: every node exited cleanly")]


def _signal_meaning(returncode: int) -> str:
    if returncode >= 0:
        return ""
    try:
        name = signal.Signals(-returncode).name
    except ValueError:
        return f"killed by signal {-returncode}"
    hint = "; `fastdds shm clean` removes the shared memory it left" if name == "SIGKILL" else ""
    return f"killed by {name}{hint}"
