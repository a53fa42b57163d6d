"""Run a planned node graph: claim the domain, start the nodes, supervise them, stop them.

``run(plan)`` takes a ``run_plan.RunPlan`` (which nodes, with which parameters, tuning, bag,
domain and timeout: decided before anything starts) and only carries it out: it writes the
plan's ROS params file, starts every node with ``sys.executable -m <module> --ros-args
--params-file ... -r __node:=<name>`` on the plan's ROS_DOMAIN_ID (discovery LOCALHOST unless
the caller's environment says otherwise), follows the plant's progress lines, and when the plant
exits stops the others, the recorder last (``node_supervision``). ``run_scenario`` is
``run(plan_run(...))`` for callers with a scenario in hand. Any node that exits before it is
asked to, exits non-zero, or has to be killed is a failure: ``GraphRunError`` (a ``RigError``)
names it, quotes the end of its log and carries the ``GraphRunResult``.

The plan's process tuning (``run_plan.REALTIME_TUNING``: the plant and controller, the realtime
loop's critical pair, on SCHED_FIFO 50 with their messages taken from a reused wait set and gc
frozen after start-up, the road at SCHED_FIFO 10, the recorder at nice 10; docs/nodes.md) reaches each node as
``RIG_PROCESS_TUNING``; a node that may not raise its priority logs that and runs without it,
and the plant's summary says what was in effect. The caller's own ``RIG_PROCESS_TUNING`` is
not passed on.

An external controller (``plan.external_controller``): no controller is started; the plant waits
for one on the domain as for its own, the domain probe expects it, and the result and the bag's
metadata name it (its node and the ``controller`` field it sends; docs/controller_contract.md).

Trust (docs/reliability.md):
- One rig per domain (``domain_claim``): the domain's lock, then a discovery probe while the
  nodes wait at a start gate, off the domain; a busy domain is refused with the names found.
  Every node of the run gets the plan's ``run_id``; a node that receives another run's messages
  fails with exit 5.
- The verdict: the run is a success only if every node ended well and the plant's verdict is
  valid (``GraphRunResult.verdict``); with a recorder it is written into the bag's metadata.yaml
  (custom_data ``rig.verdict``, ``rig.verdict_reasons``, ``rig.run_id``).
- A complete bag (``recorder_stop``): the recorder catches up with what the nodes said they
  sent before its SIGINT, and the closed bag is checked against it (``plan.bag``).
- A bag that cannot be written (a full disk, a read-only destination): the recorder stops with
  one line naming the file and the cause (exit 7) and the launcher stops the run in order.
- Lifetime: the nodes get ``RIG_PARENT_PID``, so they stop (the recorder closing its bag) when
  the launcher dies by any signal; SIGTERM to the launcher stops the rig in order like SIGINT.
  Logs go to ``log_dir`` when given; otherwise to a temporary directory that is removed after a
  valid run and kept (and named) after a failed one. Fast DDS shared-memory files that no live
  process holds are removed after every run (``fastdds shm clean``, then the port files it cannot
  see: ``rig_runtime.shm_cleanup``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Mapping

from rig_runtime.controller_contract import CONTRACT_VERSION
from rig_runtime.node_parameters import PROCESS_TUNING_VARIABLE
from rig_runtime.rig_topics import CONTROLLER_COMMAND as CONTROLLER_COMMAND_TOPIC
from rig_runtime.rig_topics import PLANT_STATE as PLANT_STATE_TOPIC
from rig_runtime.ros_environment import ros_process_environment
from rig_runtime.ros_runtime import PARENT_PID_VARIABLE, START_GATE_VARIABLE
from rig_runtime.shm_cleanup import clean_fastdds_shm
from suspension_rig import law_warm_up
from suspension_rig.domain_claim import DomainBusyError as DomainBusyError
from suspension_rig.domain_claim import DomainProbe, StartGate, check_probe, claim_domain
from suspension_rig.errors import RigError
from suspension_rig.graph_nodes import ros_arguments
from suspension_rig.node_supervision import (
    follow,
    name_external_controller,
    read_plant_summary,
    restore_sigterm,
    sigterm_as_interrupt,
    stop_all,
)
from suspension_rig.recorder_stop import check_bag_complete, record_verdict
from suspension_rig.run_plan import AUTO_DOMAIN, RunPlan, plan_run
from suspension_rig.run_plan import resolve_tuning as resolve_tuning  # the benchmarks' import
from suspension_rig.run_result import GraphRunError as GraphRunError
from suspension_rig.run_result import GraphRunResult as GraphRunResult
from suspension_rig.run_result import NodeOutcome, quiet, raise_for_outcome
from suspension_rig.scenario import Scenario
from suspension_rig.start_checks import check_can_start

Progress = Callable[[str], None]


def run_scenario(
    scenario: Path | str | Mapping[str, Any] | Scenario,
    *,
    domain_id: int | str,
    record_dir: Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    progress: Progress | None = None,
    log_dir: Path | None = None,
    process_tuning: str | Mapping[str, str] | None = None,
    view: Mapping[str, Any] | None = None,
    external_controller: bool = False,
) -> GraphRunResult:
    """``run(plan_run(scenario, ...))``: plan the run of ``scenario`` with these options
    (``run_plan.plan_run``), then run it; ``GraphRunError`` if any node failed.

    ``overrides``: ``{"plant_node.alpha_scale": 1.05}`` or ``{"plant_node": {...}}``;
    ``record_dir``: bag directory for the recorder; ``process_tuning``: a preset (``"realtime"``,
    ``"none"``) or node -> ``ProcessTuning`` text; ``domain_id``: 0..232, or ``"auto"`` for the
    first free domain (``result.domain_id`` says which); ``view``: also the Foxglove live view with
    these parameters, e.g. ``{"port": 8765}``; ``external_controller``: start no controller, the
    plant waits for one on ``domain_id``. ``log_dir``: as ``run``.
    """
    plan = plan_run(scenario, domain_id=domain_id, overrides=overrides, record_dir=record_dir,
                    tuning=process_tuning, view=view, external_controller=external_controller)
    return run(plan, progress=progress, log_dir=log_dir)


def run(plan: RunPlan, *, progress: Progress | None = None, log_dir: Path | None = None) -> GraphRunResult:
    """Run ``plan`` until the plant finishes; ``GraphRunError`` if any node failed, ``RigError``
    (before anything starts) if the machine cannot start it now or the domain is busy.

    ``log_dir``: where the params file and one log per node go (a new temporary directory if
    None, removed after a valid run)."""
    say = progress or quiet
    if plan.domain_id is None:
        raise RigError("the launcher needs a ROS_DOMAIN_ID (0..232 or auto) in the run plan")
    check_can_start(plan)
    auto = plan.domain_id == AUTO_DOMAIN
    domain_id, lock = claim_domain(plan.domain_id, say, probe=auto)  # "auto" probed while choosing
    probe = None if auto else DomainProbe(domain_id)
    own_log_dir = not log_dir
    log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix=f"rig-{plan.name}-"))
    try:
        return _run_claimed(plan, domain_id, log_dir, own_log_dir, say, probe)
    except DomainBusyError:
        if own_log_dir:
            shutil.rmtree(log_dir, ignore_errors=True)  # refused before any node ran: nothing to keep
        raise
    except KeyboardInterrupt:
        # the logs of an interrupted run are kept: the command line's last line names them, also
        # when a second Ctrl-C cut the orderly stop short
        raise KeyboardInterrupt(f"logs kept in {log_dir}") from None
    finally:
        if probe is not None:
            probe.cancel()
        lock.release()


def external_controller_wait(plan: RunPlan, domain_id: int) -> str:
    """The terminal line saying what the rig waits for when the controller is not its own."""
    return (f"waiting up to {plan.startup_timeout:g} s for an external controller on ROS_DOMAIN_ID "
            f"{domain_id}: a node subscribing to {PLANT_STATE_TOPIC} (PlantState) and publishing "
            f"{CONTROLLER_COMMAND_TOPIC} (ValveCommand), contract version {CONTRACT_VERSION} "
            "(docs/controller_contract.md)")


def _started_line(name: str, pid: int, tuning: str) -> str:
    return f"started {name} (pid {pid}" + (f", {tuning})" if tuning else ")")


def _start_nodes(plan: RunPlan, params_file: Path, log_dir: Path, env: Mapping[str, str],
                 gate: StartGate | None, processes: dict[str, subprocess.Popen], result: GraphRunResult,
                 say: Progress) -> None:
    """Start the plan's nodes in order (held at ``gate`` when given), one log each, into
    ``processes`` as each starts (a failure halfway stops those already started)."""
    for node in plan.nodes:
        log_path = log_dir / f"{node.name}.log"
        cmd = [sys.executable, "-m", node.module, "--ros-args", "--params-file", str(params_file),
               "-r", f"__node:={node.name}", *ros_arguments(node.parameters)]
        node_env = dict(env)
        node_env.pop(PROCESS_TUNING_VARIABLE, None)  # the plan decides, not the caller's shell
        node_env.update(node.environment)
        pass_fds: tuple[int, ...] = ()
        if gate is not None:
            node_env[START_GATE_VARIABLE] = str(gate.read_fd)
            pass_fds = (gate.read_fd,)
            gate.count += 1
        with log_path.open("w") as log:
            # own session: a Ctrl-C in the terminal reaches the launcher, which stops the
            # nodes in order instead of all of them dying at once
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=node_env,
                                    stdin=subprocess.DEVNULL, start_new_session=True, pass_fds=pass_fds)
        processes[node.name] = proc
        result.nodes[node.name] = NodeOutcome(node.name, node.module, proc.pid, log_path)
        if gate is None:
            say(_started_line(node.name, proc.pid, node.tuning))
        else:
            say(f"prepared {node.name} (pid {proc.pid}): importing, held at the start gate off the domain")


def _run_claimed(plan: RunPlan, domain_id: int, log_dir: Path, own_log_dir: bool, say: Progress,
                 probe: DomainProbe | None) -> GraphRunResult:
    log_dir.mkdir(parents=True, exist_ok=True)
    params_file = log_dir / f"{plan.name}.params.yaml"
    params_file.write_text(plan.params_text)
    result = GraphRunResult(
        scenario=plan.name, controller=plan.controller, mode=plan.mode, domain_id=domain_id,
        params_file=params_file, log_dir=log_dir,
        record_dir=plan.bag.directory if plan.bag else None, run_id=plan.run_id,
    )
    env = ros_process_environment(domain_id, log_dir / "ros")
    env[PARENT_PID_VARIABLE] = str(os.getpid())
    say(f"{plan.headline}, ROS_DOMAIN_ID {domain_id}, run {plan.run_id}, logs in {log_dir}")
    processes: dict[str, subprocess.Popen] = {}
    # the law compiled before the nodes join: a cold compile would outlast the plant's wait for
    # its controller; with a start gate it runs while they import and the domain is probed
    warm = law_warm_up.start(plan.law_kernels, say)
    if warm is not None and probe is None:
        warm.wait()  # no start gate: the nodes join the domain as they start
        warm = None
    started_at = time.monotonic()
    previous_sigterm = sigterm_as_interrupt()
    gate = StartGate() if probe is not None else None
    try:
        _start_nodes(plan, params_file, log_dir, env, gate, processes, result, say)
        if probe is not None and gate is not None:
            try:
                check_probe(domain_id, probe.result(), plan.external_controller)
                if warm is not None:
                    warm.wait()
            except RigError:
                for proc in processes.values():  # held at the gate: they never joined the domain
                    proc.kill()
                    proc.wait(timeout=10)
                processes.clear()
                gate.close()
                raise
            gate.open()
            say(f"ROS_DOMAIN_ID {domain_id} is free: nodes released")
            for node in plan.nodes:
                say(_started_line(node.name, processes[node.name].pid, node.tuning))
        if plan.external_controller:
            say(external_controller_wait(plan, domain_id))
        follow(processes, result, plan.wall_timeout, started_at, say)
        if plan.external_controller:
            name_external_controller(result, say)
    except KeyboardInterrupt:
        result.failures.append("interrupted (SIGINT/SIGTERM to the launcher): the rig was stopped")
        say("interrupted: stopping the rig")
        raise
    finally:
        if warm is not None:
            warm.cancel()
        if gate is not None:
            gate.close()
        try:
            stop_all(processes, result, say, plan.bag.left_out if plan.bag else None)
            read_plant_summary(result)
        finally:
            restore_sigterm(previous_sigterm)
            result.wall_time = time.monotonic() - started_at
            clean_fastdds_shm()
            check_bag_complete(result, plan.bag)
            record_verdict(result)
    if result.ok and not result.verdict["valid"]:
        result.failures.append("run invalid: " + "; ".join(result.verdict["reasons"]))
    if own_log_dir and result.ok:
        shutil.rmtree(log_dir, ignore_errors=True)  # nothing to look at after a valid run
    raise_for_outcome(result)
    return result
