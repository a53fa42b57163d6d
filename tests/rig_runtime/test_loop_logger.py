"""LoopLogger writes what the node's rclpy logger writes, at the levels the logger lets through."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.ros

CHILD = """
    import rclpy
    from rclpy.logging import LoggingSeverity
    from rig_runtime.ros_runtime import LoopLogger
    rclpy.init()
    node = rclpy.create_node("loop_logger_probe")
    log = LoopLogger(node.get_logger())
    log.warning("late command #1")
    log.error("law failure #1")
    log.info("states skipped #1")
    node.get_logger().set_level(LoggingSeverity.WARN)
    log.info("not shown: below the logger's level")
    node.get_logger().warning("through rclpy")
    node.destroy_node()
    rclpy.shutdown()
"""


def test_loop_logger_lines_are_the_nodes_log_lines(ros_env: dict[str, str]) -> None:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(CHILD)], env=ros_env, capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if "[loop_logger_probe]" in line]
    assert [line.split("]: ", 1)[1] for line in lines] == [
        "late command #1", "law failure #1", "states skipped #1", "through rclpy"]
    assert lines[0].startswith("[WARN]") and lines[1].startswith("[ERROR]") and lines[2].startswith("[INFO]")
