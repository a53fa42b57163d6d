"""road_node: publishes the road under the tyre (RoadSample on /road) from a profile of the core.

timing ``on_state`` (default): each /plant/state k is answered with the sample for t_k, so the
plant gets exactly the road of its own timeline (lockstep and realtime alike), and ahead of it:
the road does not depend on the plant, so it sends blocks of samples (``road_lookahead``: when
fewer than lookahead_steps / 2 are ahead, the block up to k + lookahead_steps). That takes this
node off the critical path of the plant's handshake, and the plant takes a block of samples per
wake-up instead of one per step (measured: about 30 % more lockstep steps per second on 2 cores).
timing ``sampled``: the same samples, but the node follows the plant's sampled state copy,
/plant/state/sampled (the first state of each 10 ms of sim time), instead of waking with every
state, and keeps 10 ms of samples more ahead; the plant counts it among its state's readers at
start-up. Where that would not fit half the topics' QoS depth (above about 490 kHz) it follows
every state. Measured on a loaded 2-core VM: the road's CPU per step falls to almost nothing,
but the lockstep loop was not faster (docs/nodes.md, "Measured figures"). timing ``timer``:
a free-running timer at rate_hz on the sim clock (needs use_sim_time:=true, so the road's time
is the plant's /clock); each sample is stamped with, and numbered after, the clock time it was
taken at, and the plant holds the latest sample until the next one.

No sample goes out before /road has ``startup_subscribers`` matched readers (the plant and any
recorder), so a bag holds the road from step 0. Then (``plant_timeline``) the node asks the plant
for its rate_hz and duration: where this node has 0 it follows them, where it has another value
it refuses to start (exit 2, one line naming both), so nodes started by hand need the run's
timeline only on the plant. Every sample carries the run's ``run_id``; a
state of another run is foreign traffic and stops the node (exit 5).
"""

from __future__ import annotations

import sys
from typing import Any, Sequence

import numpy as np

from quarter_car_plant.sampled_plant import sample_time
from rig_runtime.node_parameters import NodeConfigError
from rig_runtime.peer_parameters import PeerNotFound, plant_parameters
from rig_runtime.reader_sampling import SAMPLED_PERIOD_NS
from rig_runtime.rig_topics import CLOCK, PLANT_STATE, PLANT_STATE_SAMPLED, ROAD
from rig_runtime.ros_runtime import (
    RIG_QOS_DEPTH,
    RigNode,
    declare_from_specs,
    main_for,
    rig_qos,
    stamp_for_step,
)
from rig_runtime.run_identity import FOREIGN_TRAFFIC_EXIT, RunIdentity
from rig_runtime.shared_parameters import SharedParameter, SharedParameterMismatch, agree, plant_names
from road_profile.registry import make_profile
from road_profile.road_lookahead import RoadLookahead, steps_between
from road_profile.road_node_parameters import profile_values, road_node_specs
from suspension_interfaces.msg import PlantState, RoadSample

# the run's timeline is the plant's: a road shorter than the plant's run ends its lookahead early
TIMELINE = (
    SharedParameter("rate_hz", "Hz", ("rate_hz",), lambda p: float(p["rate_hz"]), follow=0.0),
    SharedParameter("duration", "s", ("duration",), lambda p: float(p["duration"]), follow=0.0),
)
# the most samples the node keeps ahead of the plant: well inside the QoS depth of /road, whose
# writer drops its oldest unacknowledged samples beyond it
MAX_AHEAD = RIG_QOS_DEPTH // 2


class RoadNode(RigNode):
    def __init__(self) -> None:
        super().__init__("road_node")
        values = declare_from_specs(self, road_node_specs())
        self.profile_name: str = values["profile"]
        self.rate_hz: float = values["rate_hz"]
        self.timing: str = values["timing"]
        settings = profile_values(values, self.profile_name)
        try:
            self.profile = make_profile(self.profile_name, **settings)
        except ValueError as exc:
            raise NodeConfigError(f"road_node: {exc}") from None
        self.duration: float = values["duration"]
        self.plant_timeline: bool = values["plant_timeline"]
        if not self.plant_timeline and not (self.rate_hz and self.duration):
            raise NodeConfigError("road_node: with plant_timeline:=false, rate_hz and duration must be set "
                                  f"(got rate_hz {self.rate_hz:g} Hz, duration {self.duration:g} s)")
        self._table: tuple[list[float], list[float]] = ([], [])
        self.road_pub = self.create_publisher(RoadSample, ROAD, rig_qos())
        self._last_step: int | None = None  # timer mode: the last sample published
        self._sent_up_to = -1  # on_state: every sample up to this step has been sent
        self._last_state = -1
        self.lookahead: int = values["lookahead_steps"]
        self.startup_subscribers: int = values["startup_subscribers"]
        self.startup_timeout: float = values["startup_timeout"]
        self.identity = RunIdentity(values["run_id"])
        self._msg = RoadSample()
        self._msg.header.frame_id = "road"
        if self.timing == "timer" and not self.get_parameter("use_sim_time").value:
            raise NodeConfigError(f"road_node: timing timer needs use_sim_time:=true (road time = {CLOCK})")
        self._settings = settings
        if not self.plant_timeline:
            self._build_table()

    def _follow_plant(self, executor: Any) -> None:
        """rate_hz and duration from the plant, or NodeConfigError naming the mismatch."""
        try:
            plant, plant_values = plant_parameters(self, executor, plant_names(TIMELINE),
                                                   self.startup_timeout)
        except PeerNotFound as exc:
            raise NodeConfigError(f"road_node: plant_timeline: {exc}") from None
        try:
            resolved = agree("road_node", plant, {"rate_hz": self.rate_hz, "duration": self.duration},
                             plant_values, TIMELINE)
        except SharedParameterMismatch as exc:
            raise NodeConfigError(str(exc)) from None
        self.rate_hz, self.duration = float(resolved["rate_hz"]), float(resolved["duration"])

    def _build_table(self) -> None:
        # one vectorised evaluation, like the offline simulator: summed profiles (iso8608) give
        # other last bits when evaluated one time at a time
        n = round(self.duration * self.rate_hz) + 1
        heights, rates = self.profile.sample(np.arange(n) / self.rate_hz)
        self._table = (np.asarray(heights, dtype=float).tolist(), np.asarray(rates, dtype=float).tolist())
        self.get_logger().info(f"{self.profile_name} {self._settings}, timing {self.timing}, "
                               f"{self.rate_hz:g} Hz for {self.duration:g} s")

    def run(self, executor: Any) -> int:
        wanted = [(self.road_pub, self.startup_subscribers)]
        missing = self.wait_for_matches(executor, wanted, self.startup_timeout)
        if missing:
            self.get_logger().error(f"{ROAD} readers not matched: {missing}")
            return 3
        if self.plant_timeline:
            self._follow_plant(executor)  # the plant is up: it subscribed to /road
            self._build_table()
        # Subscribing only now is the signal the plant waits for: it counts the readers of its
        # state before step 0 (this node on the sampled copy too), so it cannot start while a
        # reader of /road (a recorder) is unmatched.
        if self.timing in ("on_state", "sampled"):
            # sampled: one state in gap steps (every state where that gap would take the lookahead
            # past MAX_AHEAD). Depth 1: a road that fell behind follows the newest state (and
            # sends ahead from there) instead of working through old ones
            gap, topic = 1, PLANT_STATE
            if self.timing == "sampled":
                gap, topic = steps_between(self.rate_hz, SAMPLED_PERIOD_NS), PLANT_STATE_SAMPLED
                if gap - 1 + self.lookahead > MAX_AHEAD:
                    gap, topic = 1, PLANT_STATE
            self._ahead = RoadLookahead(self.lookahead, gap, len(self._table[0]) - 1)
            self.get_logger().info(f"following {topic}: samples sent in blocks, at least "
                                   f"{self._ahead.low_water} ahead of the step heard")
            self.create_subscription(PlantState, topic, self._on_state, rig_qos(depth=1))
        else:
            self.create_timer(1.0 / self.rate_hz, self._on_timer)
        return super().run(executor)

    def _publish(self, k: int) -> None:
        heights, rates = self._table
        if k < len(heights):
            height, rate = heights[k], rates[k]
        else:
            height, rate = self.profile.sample(sample_time(k, self.rate_hz))
        msg = self._msg  # reused: filling a message costs less than building one
        msg.header.stamp = stamp_for_step(k, self.rate_hz)
        msg.run_id = self.identity.run_id
        msg.step = k
        msg.height = float(height)
        msg.height_rate = float(rate)
        self.road_pub.publish(msg)
        self._last_step = k

    def _on_state(self, msg: PlantState) -> None:
        reason = self.identity.check(msg.run_id, "plant state")
        if reason:
            self.fail(FOREIGN_TRAFFIC_EXIT, reason)
            return
        k = int(msg.step)
        if k == self._last_state:
            self._publish(k)  # a re-sent state: its answer may have been lost, send it again
        self._last_state = k
        for step in self._ahead.heard(k):  # a block ahead (the plant takes a burst per wake-up)
            self._publish(step)

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        k = round(now * self.rate_hz)
        if k != self._last_step and k >= 0:
            self._publish(k)


def main(args: Sequence[str] | None = None) -> int:
    return main_for(RoadNode, args, __doc__ or "", road_node_specs)


if __name__ == "__main__":
    sys.exit(main())

