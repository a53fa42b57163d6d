"""A small publisher process for the bag tests: numbered messages on a few topics.

Run as a script: ``python tests/helpers/bag_test_publisher.py --count 500 --rate 1000 [--sim]``.
Topics: /test/header (std_msgs/Header, stamp = t_k, frame_id = "k"), /test/array
(std_msgs/Float64MultiArray, data = [k, k/2]: a sequence, so its CDR has no padding slack), and
with ``--sim`` also /clock (t_k published before the step's messages). t_k = k / rate.
Waits until every topic has ``--subscribers`` matched subscriptions, then publishes, waits for
all acknowledgements and prints ``published N`` (N = messages on all topics).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64MultiArray, Header  # noqa: E402


def stamp(k: int, rate: float, offset_ns: int):
    ns = offset_ns + round(k * 1e9 / rate)
    msg = Header()
    msg.stamp.sec, msg.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--sim", action="store_true", help="publish /clock and sim-time stamps")
    parser.add_argument("--subscribers", type=int, default=1)
    parser.add_argument("--start-ns", type=int, default=0, help="sim time of k = 0 [ns]")
    parser.add_argument("--prefix", default="/test")
    args = parser.parse_args()

    rclpy.init()
    node = rclpy.create_node("bag_test_publisher")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    header_pub = node.create_publisher(Header, f"{args.prefix}/header", qos)
    array_pub = node.create_publisher(Float64MultiArray, f"{args.prefix}/array", qos)
    pubs = [header_pub, array_pub]
    clock_pub = None
    if args.sim:
        clock_pub = node.create_publisher(Clock, "/clock", qos)
        pubs.append(clock_pub)
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() < args.subscribers for p in pubs):
        if time.monotonic() > deadline:
            print("no subscribers", file=sys.stderr)
            return 1
        time.sleep(0.01)
    time.sleep(0.2)  # matched both ways: let the readers' side finish discovery too
    period = 1.0 / args.rate
    start = time.perf_counter()
    sent = 0
    for k in range(args.count):
        target = start + k * period
        while (delay := target - time.perf_counter()) > 0:
            time.sleep(min(delay, 0.001))
        base_offset = args.start_ns if args.sim else time.time_ns()
        header = stamp(k, args.rate, args.start_ns) if args.sim else stamp(0, args.rate, base_offset)
        header.frame_id = str(k)
        if clock_pub is not None:
            clock_pub.publish(Clock(clock=header.stamp))
            sent += 1
        header_pub.publish(header)
        array_pub.publish(Float64MultiArray(data=[float(k), k / 2.0]))
        sent += 2
    for p in pubs:
        p.wait_for_all_acked(Duration(seconds=5.0))
    print(f"published {sent}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
