"""A controller that speaks the contract but for one thing (``MODE``), for rig check-controller's tests.

    python tests/helpers/broken_controller.py MODE      (good | wrong_step | nan | foreign_run_id |
                                                          missing_echo | too_slow)

Like the example package it answers each /plant/state with one ValveCommand (0 V, echoing run_id,
step and stamp), except: ``wrong_step`` answers state k as k + 1; ``nan`` sends NaN;
``foreign_run_id`` stamps another run's id; ``missing_echo`` leaves run_id empty; ``too_slow``
takes 20 ms per state (twenty 1 kHz periods: late on any machine, however idle).
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from suspension_interfaces.msg import PlantState, ValveCommand

MODES = ("good", "wrong_step", "nan", "foreign_run_id", "missing_echo", "too_slow")
SLOW = 0.020  # [s] per state


class BrokenController(Node):
    def __init__(self, mode: str) -> None:
        super().__init__("broken_controller")
        self.mode = mode
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self.pub = self.create_publisher(ValveCommand, "/controller/command", qos)
        state_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        self.create_subscription(PlantState, "/plant/state", self.on_state, state_qos)
        self.get_logger().info(f"broken controller ({mode}) ready")

    def on_state(self, state: PlantState) -> None:
        if self.mode == "too_slow":
            time.sleep(SLOW)
        cmd = ValveCommand()
        cmd.header.stamp = state.header.stamp
        cmd.run_id = {"foreign_run_id": "run-foreign0000", "missing_echo": ""}.get(self.mode, state.run_id)
        cmd.state_step = state.step + 1 if self.mode == "wrong_step" else state.step
        cmd.voltage = float("nan") if self.mode == "nan" else 0.0
        cmd.controller = f"broken_{self.mode}"
        self.pub.publish(cmd)


def main() -> None:
    mode = sys.argv[1] if len(sys.argv) > 1 else "good"
    if mode not in MODES:
        sys.exit(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    rclpy.init()
    node = BrokenController(mode)
    executor = EventsExecutor()  # as the example: only the broken part differs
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


if __name__ == "__main__":
    main()
