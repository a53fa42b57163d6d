# Copyright 2026 Active suspension rig maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""A skyhook controller from outside the rig, speaking the controller contract, version 1.

It knows only the messages (suspension_interfaces) and docs/controller_contract.md: it answers
every /plant/state with one /controller/command that echoes the state's run_id, step and stamp.
The law: the actuator should push like a damper to the sky, F_d = -sky_damping * body_velocity;
a proportional loop on the load pressure turns that into the valve command,
u = pressure_gain * (F_d / piston_area - load_pressure), clipped to the amplifier's +-1 V.

Every parameter has a default: the node starts without any (the contract's parameter-free start).
"""

import math

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from suspension_interfaces.msg import PlantState, ValveCommand

CONTRACT_VERSION = '1'
COMMAND_LIMIT = 1.0  # [V] the rig's servo amplifier saturation (plant_node command_limit)


def skyhook_command(body_velocity: float, load_pressure: float, sky_damping: float,
                    pressure_gain: float, piston_area: float) -> float:
    """Valve command [V] for the state: skyhook force through a pressure loop, within +-1 V."""
    desired_pressure = -sky_damping * body_velocity / piston_area
    u = pressure_gain * (desired_pressure - load_pressure)
    if not math.isfinite(u):
        return 0.0  # never send NaN: the valve to centre instead
    return max(-COMMAND_LIMIT, min(COMMAND_LIMIT, u))


class SkyhookController(Node):

    def __init__(self) -> None:
        super().__init__('skyhook_controller')
        self.declare_parameter('controller_contract', CONTRACT_VERSION)
        self.declare_parameter('sky_damping', 3000.0)  # [N s/m]
        self.declare_parameter('pressure_gain', 2.0e-10)  # [V/Pa] (decays at 500 Hz to 10 kHz, d = 0 or 1)
        self.declare_parameter('piston_area', 3.35e-4)  # [m^2] the rig's nominal A
        # the contract's QoS: reliable and volatile both ways; depth 1 on the states, so a
        # controller that fell behind answers the newest state, not a backlog
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        # the publisher first: the plant starts once its state has our subscription, and its
        # first state must find our commands' publisher already there
        self.publisher_ = self.create_publisher(ValveCommand, '/controller/command', qos)
        state_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        self.subscription = self.create_subscription(
            PlantState, '/plant/state', self.state_callback, state_qos)
        self.read_gains()
        self.add_post_set_parameters_callback(self.read_gains)
        self.command = ValveCommand()
        self.command.controller = 'skyhook'
        self.command.pipeline_steps = 0  # planned for no delay: the plant takes it as it comes
        self.get_logger().info(f'skyhook controller ready, contract version {CONTRACT_VERSION}')

    def state_callback(self, state: PlantState) -> None:
        command = self.command
        command.header.stamp = state.header.stamp  # the echo: this command answers that state
        command.header.frame_id = state.header.frame_id
        command.run_id = state.run_id
        command.state_step = state.step
        command.voltage = skyhook_command(
            state.body_velocity, state.load_pressure, *self.gains)
        self.publisher_.publish(command)

    def read_gains(self, _changed: object = None) -> None:
        # read once per change, not per state: a parameter lookup costs a share of the 1 ms period
        self.gains = tuple(
            float(self.get_parameter(name).value)
            for name in ('sky_damping', 'pressure_gain', 'piston_area'))


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = SkyhookController()
    # the EventsExecutor answers in about a third of the default executor's time, which matters
    # at the rig's 1 kHz; it must be spun with a timeout (without one it ignores Ctrl-C)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
