"""Player node: republishes a rosbag2 MCAP bag with its original timing (like ``ros2 bag play``).

Messages go out as the CDR bytes stored in the bag, in log-time order, at wall times
``start + (log_time - bag_start - start_offset) / rate``. Parameters:

- ``bag`` (string, required): bag directory or .mcap file.
- ``rate`` (double, 1.0): playback speed factor; ``loop`` (bool): start again at the end.
- ``start_offset`` (double, 0.0 s): skip this much of the bag's beginning.
- ``topics`` (string array, empty = all): topics to play; an unknown topic is an error.
- ``remap`` (string array of ``from:=to``): publish a bag topic under another name.
- ``clock`` (bool): publish /clock with the bag time (the bag's own /clock is then not played);
  ``clock_rate`` (double, 0.0 Hz): 0 = a /clock tick before every message with a new time,
  otherwise ticks at this wall rate.
- ``wait_for_subscribers`` (int, 0): before starting, wait until every played topic has this
  many subscribers (at most ``wait_timeout`` s); ``start_delay`` (double, 0.5 s) for discovery.
- ``road_from_bag`` (bool): road-replay mode instead of playback. The node then acts as the
  rig's road node in lockstep: it answers every /plant/state with the /road sample for that
  step (same step and stamp), from the bag's recorded road (``recorded_road.RecordedRoad``).

Exit code 0 after the last message (all acknowledged), 2 for a bad bag or parameter.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, Sequence

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from rig_runtime.node_parameters import NodeConfigError  # noqa: E402
from rig_runtime.rig_topics import CLOCK, PLANT_STATE, ROAD  # noqa: E402
from rig_runtime.ros_runtime import start_rclpy, stop_requested  # noqa: E402
from suspension_bags.errors import BagFormatError  # noqa: E402
from suspension_bags.playback import PlaybackPlan, parse_remaps  # noqa: E402
from suspension_bags.reader import BagMessage, BagReader, BagTopic  # noqa: E402
from suspension_bags.recorder_node import message_class  # noqa: E402

PUBLISH_DEPTH = 1000
SPIN_TIMEOUT = 0.05
BUSY_WAIT = 0.0005  # [s] the last stretch before a message's time is spun, not slept
PRELOAD_LIMIT = 2_000_000  # messages; a longer selection is read while playing


def offered_qos(topic: BagTopic) -> QoSProfile:
    """rosbag2's adapt_offer_to_recorded_offers: the recorded publishers' reliability/durability."""
    offers = topic.info.offered_qos_profiles
    reliable = all(o.reliability != "best_effort" for o in offers)
    transient = bool(offers) and all(o.durability == "transient_local" for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=PUBLISH_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


class PlayerNode(Node):
    def __init__(self) -> None:
        super().__init__("player")
        self.declare_parameter("bag", "")
        self.declare_parameter("rate", 1.0)
        self.declare_parameter("loop", False)
        self.declare_parameter("start_offset", 0.0)
        self.declare_parameter("topics", [""])
        self.declare_parameter("remap", [""])
        self.declare_parameter("clock", False)
        self.declare_parameter("clock_rate", 0.0)
        self.declare_parameter("wait_for_subscribers", 0)
        self.declare_parameter("wait_timeout", 30.0)
        self.declare_parameter("start_delay", 0.5)
        self.declare_parameter("road_from_bag", False)
        self.declare_parameter("road_topic", ROAD)
        value = lambda name: self.get_parameter(name).value  # noqa: E731
        bag = str(value("bag"))
        if not bag:
            raise ValueError("parameter bag (a bag directory or .mcap file) is required")
        self.reader = BagReader(bag)
        self.road_mode = bool(value("road_from_bag"))
        self.road_topic = str(value("road_topic"))
        self.publish_clock = bool(value("clock"))
        self.clock_rate = float(value("clock_rate"))
        self.loop = bool(value("loop"))
        self.wait_for_subscribers = int(value("wait_for_subscribers"))
        self.wait_timeout = float(value("wait_timeout"))
        self.start_delay = float(value("start_delay"))
        self.plan = PlaybackPlan.create(
            self.reader,
            topics=[t for t in value("topics") if t],
            remaps=parse_remaps([r for r in value("remap") if r]),
            rate=float(value("rate")),
            start_offset=float(value("start_offset")),
            drop_bag_clock=self.publish_clock,
        )
        if self.clock_rate < 0:
            raise ValueError(f"clock_rate must be >= 0 Hz, got {self.clock_rate}")
        self.published = 0
        self._preloaded: list[BagMessage] | None = None
        self.bag_publishers: dict[str, Any] = {}
        self.clock_publisher = None
        if self.road_mode:
            self._setup_road_mode()
            return
        for bag_topic, out_topic in self.plan.topic_map.items():
            topic = self.reader.topics[bag_topic]
            try:
                msg_type = message_class(topic.info.type)
            except (ImportError, ValueError) as exc:
                raise ValueError(
                    f"cannot publish {bag_topic}: type {topic.info.type} not installed ({exc})"
                ) from None
            self.bag_publishers[bag_topic] = self.create_publisher(msg_type, out_topic, offered_qos(topic))
        if self.publish_clock:
            from rosgraph_msgs.msg import Clock

            self.clock_publisher = self.create_publisher(Clock, CLOCK, QoSProfile(depth=PUBLISH_DEPTH))

    # -- playback ---------------------------------------------------------------------------

    def wait_for_readers(self, executor: Any) -> None:
        deadline = time.monotonic() + self.wait_timeout
        publishers = [
            *self.bag_publishers.values(),
            *([self.clock_publisher] if self.clock_publisher else []),
        ]
        while self.wait_for_subscribers > 0 and not stop_requested():
            if all(p.get_subscription_count() >= self.wait_for_subscribers for p in publishers):
                break
            if time.monotonic() > deadline:
                missing = [
                    p.topic_name for p in publishers if p.get_subscription_count() < self.wait_for_subscribers
                ]
                raise TimeoutError(
                    f"no {self.wait_for_subscribers} subscriber(s) on {', '.join(missing)} "
                    f"after {self.wait_timeout:g} s"
                )
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        end = time.monotonic() + self.start_delay
        while time.monotonic() < end and not stop_requested():
            executor.spin_once(timeout_sec=min(SPIN_TIMEOUT, max(0.0, end - time.monotonic())))

    def _publish_clock(self, time_ns: int) -> None:
        from rosgraph_msgs.msg import Clock

        if self.clock_publisher is None:  # only called where the clock is published
            return
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(int(time_ns), 1_000_000_000)
        self.clock_publisher.publish(clock)

    def play_once(self) -> None:
        plan = self.plan
        wall_start = time.perf_counter()
        last_clock = -1
        next_clock_wall = wall_start
        for message in self.messages():
            if stop_requested():
                return
            target = wall_start + plan.wall_offset(message.log_time)
            while True:
                now = time.perf_counter()
                if self.clock_publisher is not None and self.clock_rate > 0 and now >= next_clock_wall:
                    self._publish_clock(plan.bag_time_at(now - wall_start))
                    next_clock_wall += 1.0 / self.clock_rate
                remaining = target - now
                if remaining <= 0 or stop_requested():
                    break
                if remaining > BUSY_WAIT:
                    limit = remaining - BUSY_WAIT
                    if self.clock_publisher is not None and self.clock_rate > 0:
                        limit = min(limit, max(0.0, next_clock_wall - now))
                    time.sleep(limit)
            if self.clock_publisher is not None and self.clock_rate == 0 and message.log_time > last_clock:
                self._publish_clock(message.log_time)
                last_clock = message.log_time
            self.bag_publishers[message.topic].publish(message.data)
            self.published += 1

    def messages(self) -> Sequence[BagMessage] | Any:
        """The messages to play. A bag up to PRELOAD_LIMIT messages is read into memory first:
        reading a chunk takes milliseconds, which would otherwise delay every chunk's first message."""
        if self._preloaded is not None:
            return self._preloaded
        selected = sum(self.reader.topics[t].message_count for t in self.plan.bag_topics)
        stream = self.reader.messages(self.plan.bag_topics, start_time=self.plan.start_time)
        if selected > PRELOAD_LIMIT:
            return stream
        self._preloaded = list(stream)
        return self._preloaded

    def finish(self) -> None:
        for publisher in [*self.bag_publishers.values(), self.clock_publisher]:
            if publisher is not None:
                publisher.wait_for_all_acked(Duration(seconds=5.0))

    # -- road replay (lockstep road node) -------------------------------------------------

    def _setup_road_mode(self) -> None:
        from suspension_bags.recorded_road import RecordedRoad
        from suspension_interfaces.msg import PlantState, RoadSample

        self.road = RecordedRoad.from_bag(self.reader.path, topic=self.road_topic)
        self.road_message = RoadSample
        qos = QoSProfile(depth=PUBLISH_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.road_publisher = self.create_publisher(RoadSample, ROAD, qos)
        self.create_subscription(PlantState, PLANT_STATE, self.on_plant_state, qos)
        self.get_logger().info(
            f"road replay from {self.reader.path} ({self.road.times.size} samples, "
            f"{self.road.times[0]:.3f}..{self.road.end_time:.3f} s): answering {PLANT_STATE} on {ROAD}"
        )

    def on_plant_state(self, state: Any) -> None:
        stamp = state.header.stamp
        height, rate = self.road.sample(stamp.sec + stamp.nanosec * 1e-9)
        sample = self.road_message()
        sample.header.stamp = stamp
        sample.header.frame_id = "road"
        sample.step = state.step
        sample.height = height
        sample.height_rate = rate
        self.road_publisher.publish(sample)
        self.published += 1


def main(args: Sequence[str] | None = None) -> int:
    # SIGINT/SIGTERM end the replay but leave the context alive (start_rclpy), so the last
    # messages can still go out
    try:
        start_rclpy("player", args)
    except NodeConfigError as exc:
        print(f"player: error: {exc}", file=sys.stderr, flush=True)
        return 2
    from rclpy.experimental import EventsExecutor

    node: PlayerNode | None = None
    executor = None
    try:
        try:
            node = PlayerNode()
        except (ValueError, BagFormatError, ImportError) as exc:
            print(f"player: error: {exc}", file=sys.stderr, flush=True)
            return 2
        executor = EventsExecutor()
        executor.add_node(node)
        if node.road_mode:
            print("player ready: road replay", flush=True)
            while rclpy.ok() and not stop_requested():
                executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        else:
            try:
                node.wait_for_readers(executor)
            except TimeoutError as exc:
                print(f"player: error: {exc}", file=sys.stderr, flush=True)
                return 2
            node.messages()  # preload before the clock starts
            print(f"player ready: {len(node.bag_publishers)} topics from {node.reader.path}", flush=True)
            while not stop_requested():
                node.play_once()
                if not node.loop:
                    break
            node.finish()
        print(f"player: published {node.published} messages", flush=True)
        return 0
    finally:
        if node is not None:
            node.reader.close()
            if executor is not None:
                executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
