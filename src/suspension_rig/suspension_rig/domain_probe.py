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

from quarter_car_plant.node_parameters import NodeConfigError
from quarter_car_plant.ros_runtime import start_rclpy

PROBE_NODE = "rig_domain_probe"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m suspension_rig.domain_probe", description=__doc__)
    parser.add_argument("--wait", type=float, default=0.6, help="seconds to wait for discovery")
    args = parser.parse_args(argv)
    if not 0.0 < args.wait <= 30.0:
        print("domain_probe: --wait must be in (0, 30] s", file=sys.stderr)
        return 2
    try:
        start_rclpy("domain_probe", [sys.argv[0]])
    except NodeConfigError as exc:
        print(f"domain_probe: {exc}", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.node import Node

    node = Node(PROBE_NODE, start_parameter_services=False, enable_rosout=False)
    try:
        time.sleep(args.wait)
        nodes = sorted(f"{ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces()
                       if name != PROBE_NODE)
        topics = {name: types for name, types in node.get_topic_names_and_types()
                  if name not in ("/rosout", "/parameter_events")}
        # who publishes: a passive observer (subscriptions only) is no second rig
        published = sorted(name for name in topics if node.count_publishers(name) > 0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps({"nodes": nodes, "topics": topics, "published": published}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
