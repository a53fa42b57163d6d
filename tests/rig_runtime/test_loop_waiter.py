"""The loop's wait set (rig_runtime.ros_runtime.LoopWaiter) in one process over real DDS: it takes
every message, turns the executor only when it is due (a parameter request, or DRAIN_EVERY
messages taken), and a parameter request is served while the loop waits in it."""

from __future__ import annotations

import time
from typing import Any, Callable

from rig_runtime.ros_runtime import LoopWaiter


class CountingExecutor:
    """The node's EventsExecutor, counting the turns the waiter gives it."""

    def __init__(self, executor: Any) -> None:
        self.executor = executor
        self.turns = 0

    def spin_once(self, timeout_sec: float = 0.0) -> None:
        self.turns += 1
        self.executor.spin_once(timeout_sec=timeout_sec)


def until(condition: Callable[[], bool], step: Callable[[], None], timeout: float, what: str) -> None:
    give_up = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < give_up, f"no {what} within {timeout} s"
        step()


def test_the_loop_takes_every_message_and_turns_the_executor_only_when_due(rclpy_context: Any) -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from std_msgs.msg import Float64

    loop_node = rclpy.create_node("loop_node", context=rclpy_context)
    peer = rclpy.create_node("peer", context=rclpy_context)
    executor = EventsExecutor(context=rclpy_context)
    peer_executor = rclpy.executors.SingleThreadedExecutor(context=rclpy_context)
    try:
        loop_node.declare_parameter("gain", 1.0)
        got: list[float] = []
        sub = loop_node.create_subscription(Float64, "/loop", lambda m: got.append(m.data), 100)
        pub = peer.create_publisher(Float64, "/loop", 100)
        executor.add_node(loop_node)
        peer_executor.add_node(peer)
        counting = CountingExecutor(executor)
        waiter = LoopWaiter([sub], context=rclpy_context, services=list(loop_node.services),
                            executor=counting)
        waiter.DRAIN_EVERY = 8  # (the instance's: the class keeps its own)
        until(lambda: pub.get_subscription_count() == 1, lambda: time.sleep(0.02), 10.0, "match")

        for i in range(5):
            pub.publish(Float64(data=float(i)))
        until(lambda: len(got) == 5, lambda: waiter.spin_once(0.05), 10.0, "5 messages")
        waiter.serve(counting)
        assert got == [0.0, 1.0, 2.0, 3.0, 4.0] and counting.turns == 0  # 5 taken: no turn due yet
        for i in range(5, 10):
            pub.publish(Float64(data=float(i)))
        until(lambda: len(got) == 10, lambda: waiter.spin_once(0.05), 10.0, "10 messages")
        waiter.serve(counting)
        assert counting.turns == 1  # 10 >= DRAIN_EVERY: one turn drains the executor's events
        waiter.serve(counting)
        assert counting.turns == 1  # and counting starts again
        assert got == [float(i) for i in range(10)]  # every message once, through the waiter

        client = AsyncParameterClient(peer, "loop_node")
        until(lambda: client.services_are_ready(), lambda: peer_executor.spin_once(timeout_sec=0.05),
              10.0, "the parameter services")
        future = client.set_parameters([Parameter("gain", value=2.5)])

        def both() -> None:  # the loop waits in the waiter only; the peer in its own executor
            waiter.spin_once(0.02)
            peer_executor.spin_once(timeout_sec=0.02)

        until(future.done, both, 10.0, "the answer to set_parameters")
        assert all(r.successful for r in future.result().results)
        assert loop_node.get_parameter("gain").value == 2.5
        assert counting.turns >= 2  # the request was served by an executor turn from the waiter
    finally:
        executor.shutdown(timeout_sec=1.0)
        peer_executor.shutdown(timeout_sec=1.0)
        loop_node.destroy_node()
        peer.destroy_node()


def test_a_block_on_one_subscription_does_not_hold_the_other_and_taking_stops_at_take_until(
        rclpy_context: Any) -> None:
    import rclpy
    from std_msgs.msg import Float64

    node = rclpy.create_node("loop_node_block", context=rclpy_context)
    peer = rclpy.create_node("peer_block", context=rclpy_context)
    try:
        order: list[str] = []
        urgent_sub = node.create_subscription(Float64, "/urgent", lambda m: order.append("urgent"), 100)
        block_sub = node.create_subscription(Float64, "/block", lambda m: order.append("block"), 100)
        urgent = peer.create_publisher(Float64, "/urgent", 100)
        block = peer.create_publisher(Float64, "/block", 100)
        waiter = LoopWaiter([urgent_sub, block_sub], context=rclpy_context)
        until(lambda: urgent.get_subscription_count() == 1 and block.get_subscription_count() == 1,
              lambda: time.sleep(0.02), 10.0, "match")

        for _ in range(20):
            block.publish(Float64(data=0.0))
        urgent.publish(Float64(data=1.0))
        time.sleep(0.5)  # all 21 delivered to the readers' histories before the first take
        waiter.spin_once(1.0)
        # the urgent message is taken in the first pass, beside the block's first, not after 20
        assert "urgent" in order[:2], order
        assert order.count("block") == 20 and len(order) == 21

        order.clear()
        for _ in range(20):
            block.publish(Float64(data=0.0))
        time.sleep(0.5)
        waiter.spin_once(1.0, take_until=time.perf_counter())  # already due: one pass, then stop
        assert order == ["block"]
        until(lambda: len(order) == 20, lambda: waiter.spin_once(0.05), 10.0, "the rest of the block")
    finally:
        node.destroy_node()
        peer.destroy_node()
