"""Who else is on this ROS_DOMAIN_ID? A short-lived participant that lists the graph it discovers.

``python -m suspension_rig.domain_probe [--wait S]`` joins the domain named by ROS_DOMAIN_ID (with
LOCALHOST discovery unless the environment says otherwise), waits ``--wait`` seconds for
discovery (on loopback other participants answer a newcomer within tens of milliseconds), and
prints one JSON line: ``{"nodes": [...], "topics": {name: [types]}, "published": [topics with a
publisher]}`` without itself. The
launcher runs it before starting a rig, so a second rig on a busy domain is refused before any of
its nodes could consume the first rig's messages.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Sequence

from rig_runtime.node_parameters import NodeConfigError
from rig_runtime.ros_runtime import start_rclpy

PROBE_NODE = "rig_domain_probe"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m suspension_rig.domain_probe", description=__doc__)
    parser.add_argument("--wait", type=float, default=1.0,
                        help="least seconds to wait for discovery; then on until the graph is stable")
    parser.add_argument("--stable", type=float, default=0.5,
                        help="seconds without a change in the discovered graph that end the wait")
    parser.add_argument("--max-wait", type=float, default=4.0, help="most seconds to wait")
    args = parser.parse_args(argv)
    if not (0.0 < args.wait <= args.max_wait <= 30.0 and 0.0 < args.stable <= 30.0):
        print("domain_probe: need 0 < --wait <= --max-wait <= 30 s and 0 < --stable <= 30 s", file=sys.stderr)
        return 2
    try:
        start_rclpy("domain_probe", [sys.argv[0]])
    except NodeConfigError as exc:
        print(f"domain_probe: {exc}", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.node import Node

    node = Node(PROBE_NODE, start_parameter_services=False, enable_rosout=False)
    def snapshot() -> tuple[list[str], dict[str, list[str]], list[str]]:
        nodes = sorted(f"{ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces()
                       if name != PROBE_NODE)
        topics = {name: types for name, types in node.get_topic_names_and_types()
                  if name not in ("/rosout", "/parameter_events")}
        # who publishes: a passive observer (subscriptions only) is no second rig
        published = sorted(name for name in topics if node.count_publishers(name) > 0)
        return nodes, topics, published

    try:
        # Participants answer a newcomer within milliseconds, but the node names (ros_discovery_info)
        # and the endpoints come in over the next few hundred: one look after a fixed sleep missed
        # a running rig 4 times in 6. Look until nothing changed for --stable seconds.
        started = time.monotonic()
        last = snapshot()
        changed = started
        while True:
            time.sleep(0.05)
            now = time.monotonic()
            current = snapshot()
            if current != last:
                last, changed = current, now
            elapsed = now - started
            if elapsed >= args.max_wait or (elapsed >= args.wait and now - changed >= args.stable):
                break
        nodes, topics, published = last
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps({"nodes": nodes, "topics": topics, "published": published}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
