"""Player node: republishes a rosbag2 MCAP bag with its original timing (like ``ros2 bag play``).

Messages go out as the CDR bytes stored in the bag, in log-time order, at wall times
``start + (log_time - bag_start - start_offset) / rate``; publishers offer the recorded
reliability and durability. The parameters are the table ``player_node_parameters`` (``-h``
prints it).

``road_from_bag``: road replay instead of playback. The node is then the rig's road node in
lockstep (what road_node does with timing on_state, on the same QoS, run identity and start
handshake): it answers every /plant/state with the /road sample at that state's stamp (same
step and stamp), from the bag's recorded road (``recorded_road.RecordedRoad``), and subscribes
to the states only once /road has a matched reader, so no answer is lost to a plant whose
subscription has not matched yet.

Exit code 0 after the last message (all acknowledged), 2 for a bad bag or parameter or readers
that did not come within ``wait_timeout``, 5 (road replay) for another run's states.
"""

from __future__ import annotations

import sys
import time
from typing import Any, Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig_runtime.node_parameters import NodeConfigError
from rig_runtime.rig_topics import CLOCK, PLANT_STATE, ROAD
from rig_runtime.ros_runtime import RigNode, declare_from_specs, main_for, rig_qos
from rig_runtime.run_identity import FOREIGN_TRAFFIC_EXIT, RunIdentity
from rig_runtime.stamps import seconds
from suspension_bags.errors import BagFormatError
from suspension_bags.playback import PlaybackPlan, parse_remaps
from suspension_bags.player_node_parameters import PLAYER_NODE, PLAYER_NODE_PARAMETERS
from suspension_bags.reader import BagMessage, BagReader, BagTopic
from suspension_bags.recorder_node import message_class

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


class PlayerNode(RigNode):
    def __init__(self) -> None:
        super().__init__(PLAYER_NODE)
        values = declare_from_specs(self, PLAYER_NODE_PARAMETERS)
        if not values["bag"]:
            raise NodeConfigError(f"{PLAYER_NODE}: parameter bag (a bag directory or .mcap file) is required")
        self.road_mode: bool = values["road_from_bag"]
        self.publish_clock: bool = values["clock"]
        self.clock_rate: float = values["clock_rate"]
        self.loop: bool = values["loop"]
        self.wait_for_subscribers: int = values["wait_for_subscribers"]
        self.wait_timeout: float = values["wait_timeout"]
        self.start_delay: float = values["start_delay"]
        self.published = 0
        self._preloaded: list[BagMessage] | None = None
        self.bag_publishers: dict[str, Any] = {}
        self.clock_publisher: Any = None
        try:
            self.reader = BagReader(values["bag"])
            try:
                if self.road_mode:
                    self._setup_road_mode(values["road_topic"], values["run_id"])
                else:
                    self._setup_playback(values)
            except BaseException:
                self.reader.close()
                raise
        except (ValueError, BagFormatError) as exc:  # a bag that is not there, a topic it lacks
            raise NodeConfigError(f"{PLAYER_NODE}: {exc}") from None

    def _setup_playback(self, values: dict[str, Any]) -> None:
        self.plan = PlaybackPlan.create(
            self.reader,
            topics=[t for t in values["topics"] if t],
            remaps=parse_remaps([r for r in values["remap"] if r]),
            rate=values["rate"],
            start_offset=values["start_offset"],
            drop_bag_clock=self.publish_clock,
        )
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

    def run(self, executor: Any) -> int:
        """Play (or answer states, in road replay) until done or SIGINT/SIGTERM (``main_for``)."""
        try:
            if self.road_mode:
                return self._run_road_mode(executor)
            return self._run_playback(executor)
        finally:
            self.reader.close()

    # -- playback ---------------------------------------------------------------------------

    def _run_playback(self, executor: Any) -> int:
        publishers = [*self.bag_publishers.values()]
        if self.clock_publisher is not None:
            publishers.append(self.clock_publisher)
        if self.wait_for_subscribers > 0:
            missing = self.wait_for_matches(
                executor, [(p, self.wait_for_subscribers) for p in publishers], self.wait_timeout
            )
            if missing:
                print(f"player: error: subscribers not matched {missing}", file=sys.stderr, flush=True)
                return 2
        end = time.monotonic() + self.start_delay
        while time.monotonic() < end and self.running():
            executor.spin_once(timeout_sec=min(SPIN_TIMEOUT, max(0.0, end - time.monotonic())))
        if not self.running():
            return self.exit_code()
        self.messages()  # preload before the clock starts
        print(f"player ready: {len(self.bag_publishers)} topics from {self.reader.path}", flush=True)
        while self.running():
            self.play_once()
            if not self.loop:
                break
        # every reader has what was sent (bounded) before the line that says so
        self.flush_publishers()
        print(f"player: published {self.published} messages", flush=True)
        return self.exit_code()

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
            if not self.running():
                return
            target = wall_start + plan.wall_offset(message.log_time)
            while True:
                now = time.perf_counter()
                if self.clock_publisher is not None and self.clock_rate > 0 and now >= next_clock_wall:
                    self._publish_clock(plan.bag_time_at(now - wall_start))
                    next_clock_wall += 1.0 / self.clock_rate
                remaining = target - now
                if remaining <= 0 or not self.running():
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

    # -- road replay (the lockstep road node) ---------------------------------------------

    def _setup_road_mode(self, road_topic: str, run_id: str) -> None:
        from suspension_bags.recorded_road import RecordedRoad
        from suspension_interfaces.msg import RoadSample

        self.road = RecordedRoad.from_bag(self.reader.path, topic=road_topic)
        self.identity = RunIdentity(run_id)
        self.road_publisher = self.create_publisher(RoadSample, ROAD, rig_qos())
        self._road_msg = RoadSample()
        self._road_msg.header.frame_id = "road"
        self.get_logger().info(
            f"road replay from {self.reader.path} ({self.road.times.size} samples, "
            f"{self.road.times[0]:.3f}..{self.road.end_time:.3f} s): answering {PLANT_STATE} on {ROAD}"
        )

    def _run_road_mode(self, executor: Any) -> int:
        from suspension_interfaces.msg import PlantState

        print("player ready: road replay", flush=True)
        # As road_node: subscribing only once /road has its readers is the signal the plant waits
        # for (it counts /plant/state readers before step 0), so no answer goes to an unmatched plant.
        wanted = max(1, self.wait_for_subscribers)
        while self.running() and self.road_publisher.get_subscription_count() < wanted:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        if self.running():
            # depth 1: a replay that fell behind answers the newest state, as road_node does
            self.create_subscription(PlantState, PLANT_STATE, self.on_plant_state, rig_qos(depth=1))
        code = super().run(executor)
        print(f"player: published {self.published} messages", flush=True)
        return code

    def on_plant_state(self, state: Any) -> None:
        reason = self.identity.check(state.run_id, "plant state")
        if reason:
            self.fail(FOREIGN_TRAFFIC_EXIT, reason)
            return
        stamp = state.header.stamp
        height, rate = self.road.sample(seconds(stamp))
        sample = self._road_msg  # reused: filling a message costs less than building one
        sample.header.stamp = stamp
        sample.run_id = self.identity.run_id
        sample.step = state.step
        sample.height = height
        sample.height_rate = rate
        self.road_publisher.publish(sample)
        self.published += 1


def main(args: Sequence[str] | None = None) -> int:
    return main_for(PlayerNode, args, __doc__ or "", lambda: PLAYER_NODE_PARAMETERS)


if __name__ == "__main__":
    sys.exit(main())
