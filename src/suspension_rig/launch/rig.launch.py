"""Launch the rig's node graph for a scenario on a ROS 2 Jazzy install.

    ros2 launch suspension_rig rig.launch.py scenario:=paper_case1_nominal
    ros2 launch suspension_rig rig.launch.py scenario:=realtime_1khz_demo \
        set:="duration=60.0 controller_node.controller=backstepping" record:=/tmp/bags/demo
    ros2 launch suspension_rig rig.launch.py scenario:=realtime_1khz_demo view:=true   # Foxglove, ws://127.0.0.1:8765
    ros2 launch suspension_rig rig.launch.py scenario:=paper_case1_nominal controller:=external

``scenario`` is a name (share/suspension_rig/scenarios, ros2_ws/scenarios, $RIG_SCENARIO_PATH)
or a YAML file. The scenario is validated and its ROS params file written without the ``rig:``
section (rcl refuses a section without ros__parameters) into the launch's log directory
(``launch.logging.launch_config.log_dir``, under ``ROS_LOG_DIR``); every node gets it with
``--params-file``, with one ``run_id`` for all. Which nodes, their parameters and tuning come
from the run plan (``suspension_rig.run_plan.plan_run``, the plan ``rig graph run`` carries out
too; ``rig graph run SCENARIO --dry-run`` prints it), the stop order from
``suspension_rig.launch_plan``; this file only turns them into launch actions. The stop
order: the plant exits when it has finished ``duration``; then the road and controller nodes
are stopped (SIGINT, SIGTERM after 8 s, SIGKILL 3 s later); when both have exited, the
recorder; when it has exited, the launch shuts down. A node that exits before the plant is
done is logged as a failure. (Ctrl-C in the terminal still reaches
every node at once.) ``view:=true`` also starts ``view_node``, the Foxglove live view on
``view_port`` (8765) of 127.0.0.1 (docs/live_view.md); it is stopped with road and controller.
``controller:=external`` starts no controller: the plant waits up to its ``startup_timeout`` for
one on the domain (docs/controller_contract.md).

Without a ROS install (the PyPI wheels have no ros2launch) use ``rig graph run``, which does the
same through ``suspension_rig.launcher``.
"""

from __future__ import annotations

import shlex
from pathlib import Path

from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown, matches_action
from launch.events.process import ShutdownProcess
from launch.logging import launch_config
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchContext, LaunchDescription
from rig_runtime.ros_environment import default_rig_dds
from suspension_rig import law_warm_up
from suspension_rig.launch_plan import Finish, Log, Step, Stop, StopSequence, plan_launch


def _actions(steps: list[Step], nodes: dict[str, Node]) -> list:
    actions: list = []
    for step in steps:
        if isinstance(step, Log):
            # LogInfo is the only log action in Jazzy's launch: failures carry a prefix instead of a level
            actions.append(LogInfo(msg=("[rig] FAILURE: " if step.failure else "[rig] ") + step.message))
        elif isinstance(step, Stop):
            actions.extend(EmitEvent(event=ShutdownProcess(process_matcher=matches_action(nodes[name])))
                           for name in step.nodes)
        elif isinstance(step, Finish):
            actions.append(EmitEvent(event=Shutdown(reason=step.reason)))
    return actions


def _view(context: LaunchContext) -> dict | None:
    if LaunchConfiguration("view").perform(context).strip().lower() not in ("true", "1", "yes"):
        return None
    port = LaunchConfiguration("view_port").perform(context).strip()
    if not port.isdigit():
        raise ValueError(f"view_port must be a TCP port number, got {port!r}")
    return {"port": int(port)}


def _graph(context: LaunchContext) -> list:
    plan = plan_launch(
        LaunchConfiguration("scenario").perform(context),
        # the launch's own log directory (ROS_LOG_DIR conventions: ~/.ros/log/<launch>/): the params
        # file stays with the logs of the run it started, not in a stray temp directory
        params_dir=Path(launch_config.log_dir) / "rig",
        overrides=shlex.split(LaunchConfiguration("set").perform(context)),
        record_dir=LaunchConfiguration("record").perform(context) or None,
        tuning=LaunchConfiguration("tuning").perform(context),
        view=_view(context),
        external_controller=LaunchConfiguration("controller").perform(context) == "external",
    )
    # the run's compiled law before any node starts, as the launcher does: a cold compile outlasts
    # the plant's wait for its controller (suspension_rig.law_warm_up)
    warm = law_warm_up.start(plan.run.law_kernels, lambda m: print(f"[rig] {m}", flush=True))
    if warm is not None:
        warm.wait()
    nodes = {
        n.name: Node(package=n.package, executable=n.executable, name=n.name,
                     parameters=list(n.parameters),
                     output="screen", sigterm_timeout=str(n.sigterm_timeout),
                     sigkill_timeout=str(n.sigkill_timeout), additional_env=dict(n.environment))
        for n in plan.nodes
    }
    sequence = StopSequence(plan.names)

    def on_exit(name: str):
        return lambda event, ctx: _actions(
            sequence.exited(name, event.returncode, shutting_down=ctx.is_shutdown), nodes)

    handlers = [RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit(name)))
                for name, node in nodes.items()]
    # handlers first: a node that dies at once must still be seen
    return [LogInfo(msg="[rig] " + plan.summary()), *handlers, *nodes.values()]


def generate_launch_description() -> LaunchDescription:
    # the nodes inherit the launch's environment: discovery on this machine and the rig's DDS
    # profile unless asked otherwise
    default_rig_dds()
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="paper_case1_nominal",
                              description="scenario name or YAML file"),
        DeclareLaunchArgument("set", default_value="",
                              description="space-separated overrides node.param=value "
                                          "(as rig graph run --set)"),
        DeclareLaunchArgument("record", default_value="",
                              description="bag directory: also start the recorder (rosbag2 MCAP)"),
        DeclareLaunchArgument("tuning", default_value="", choices=["", "none", "realtime"],
                              description="process tuning: realtime = plant and controller on "
                                          "SCHED_FIFO where allowed, road at SCHED_FIFO 10, recorder at "
                                          "nice 10; "
                                          "empty: the scenario's rig.tuning, else none"),
        DeclareLaunchArgument("view", default_value="false", choices=["true", "false"],
                              description="also start view_node: the Foxglove live view (docs/live_view.md)"),
        DeclareLaunchArgument("view_port", default_value="8765",
                              description="TCP port of the live view on 127.0.0.1"),
        DeclareLaunchArgument("controller", default_value="rig", choices=["rig", "external"],
                              description="rig: start controller_node; external: start none and run "
                                          "against the controller on the domain "
                                          "(docs/controller_contract.md)"),
        OpaqueFunction(function=_graph),
    ])
