"""Launch the rig's node graph for a scenario on a ROS 2 Jazzy install.

    ros2 launch suspension_rig rig.launch.py scenario:=paper_case1_nominal
    ros2 launch suspension_rig rig.launch.py scenario:=realtime_1khz_demo \
        set:="duration=60.0 controller_node.controller=backstepping" record:=/tmp/bags/demo

``scenario`` is a name (share/suspension_rig/scenarios, ros2_ws/scenarios, $RIG_SCENARIO_PATH)
or a YAML file. The scenario is validated and its ROS params file written without the ``rig:``
section (rcl refuses a section without ros__parameters); road_node, controller_node and
plant_node get it with ``--params-file``. The launch ends when the plant finishes its
``duration`` (its exit shuts the launch down, which stops the other nodes with SIGINT).

Without a ROS install (the PyPI wheels have no ros2launch) use ``rig graph run``, which does the
same through ``suspension_rig.launcher``.
"""

from __future__ import annotations

import os
import shlex
import tempfile
from pathlib import Path

from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchContext, LaunchDescription
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE, resolve


def _graph(context: LaunchContext) -> list:
    scenario = resolve(LaunchConfiguration("scenario").perform(context))
    overrides = shlex.split(LaunchConfiguration("set").perform(context))
    record = LaunchConfiguration("record").perform(context)
    if record:
        subscribers = scenario.with_overrides(overrides).effective(PLANT_NODE)["startup_subscribers"]
        overrides.append(f"{PLANT_NODE}.startup_subscribers={subscribers + 1}")
    scenario = scenario.with_overrides(overrides)
    params_dir = Path(tempfile.mkdtemp(prefix="rig-launch-"))
    params = scenario.write_params_file(params_dir / f"{scenario.name}.yaml")
    nodes = [
        Node(package="road_profile", executable="road_node", name=ROAD_NODE,
             parameters=[str(params)], output="screen"),
        Node(package="suspension_controllers", executable="controller_node", name=CONTROLLER_NODE,
             parameters=[str(params)], output="screen"),
    ]
    if record:
        nodes.append(Node(package="suspension_rig", executable="recorder_node", name="recorder",
                          parameters=[{"output": record, "use_sim_time": True}], output="screen"))
    plant = Node(package="quarter_car_plant", executable="plant_node", name=PLANT_NODE,
                 parameters=[str(params)], output="screen")
    return [
        LogInfo(msg=f"rig scenario {scenario.name}: {scenario.controller}, {scenario.mode} at "
                    f"{scenario.rate_hz:g} Hz for {scenario.duration:g} s (params {params})"),
        *nodes,
        plant,
        RegisterEventHandler(OnProcessExit(
            target_action=plant,
            on_exit=[EmitEvent(event=Shutdown(reason="plant_node finished the scenario"))],
        )),
    ]


def generate_launch_description() -> LaunchDescription:
    # the nodes inherit the launch's environment: keep discovery on this machine unless asked
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="paper_case1_nominal",
                              description="scenario name or YAML file"),
        DeclareLaunchArgument("set", default_value="",
                              description="space-separated overrides node.param=value "
                                          "(as rig graph run --set)"),
        DeclareLaunchArgument("record", default_value="",
                              description="bag directory: also start the recorder (rosbag2 MCAP)"),
        OpaqueFunction(function=_graph),
    ])
