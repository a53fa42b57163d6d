"""view_node: the running rig, live in Foxglove (a WebSocket bridge for the rig's topics).

Subscribes to the rig's topics as serialized messages (``raw=True``: the CDR bytes DDS delivered,
never decoded) and serves each as a Foxglove channel (``foxglove-sdk``, Foxglove WebSocket
protocol) with the ``ros2msg`` schema text the recorder writes into bags
(``bag_format.message_definition``) and the message's header stamp, the sim time, as its time.
Open ``ws://127.0.0.1:8765`` in Foxglove with docs/foxglove/rig_layout.json (docs/live_view.md).

The rig never waits on a viewer, and pays for the view only while someone looks:
- the subscriptions are best effort (no acknowledgements, no resends: a publisher neither
  blocks nor waits at exit for this node) with a bounded history (``queue_depth``);
- they belong to a node no executor spins: DDS fills their queues on its own threads and this
  node reads them every ``poll_period`` (not one Python wake-up per message), and only for
  topics a client has subscribed to;
- a topic no viewer has wanted for ``TAP_LINGER`` (2 s) once the run has started is no longer
  read (``keep_taps`` false), so its publishers send nothing for the view until a viewer
  subscribes again; every tap exists from the start, where the launcher counts it;
- the per-step topics are decimated on a sim-time grid (``max_rate_hz``, 100 Hz), the status
  topics on a coarser one (``status_rate_hz``, 20 Hz): a viewer's process on the rig's machine
  wakes for every frame, and those wake-ups slow a loop beside it;
- on a status grid that is a multiple of 50 ms (the default) the taps' node is named
  ``view_node_sampled``, which asks the plant and the controller for a sample of /plant/timing
  and /controller/status (rig_runtime.reader_sampling): without a recorder they publish those
  only on the 50 ms grid, not every step; on a grid for the loop's topics that is a multiple of
  10 ms (the default), /plant/state and /controller/command, which the loop needs every step,
  are read from their sampled copies (/plant/state/sampled, /controller/command/sampled,
  published on the 10 ms grid, ``live_view.view_subscriptions``) and served under their own names;
- every thread of the view runs at SCHED_IDLE (``sched_idle``): a plant or a controller that
  wakes never waits for a core the view holds;
- the SDK's server thread sends to clients from a bounded backlog, dropping the oldest message
  for a client that does not keep up.
``/rig/verdict`` (once, transient local) is read reliably so a late viewer still gets it.

A port that is busy or a host that does not resolve: one line, exit 2.

The teardown is bounded and quiet: the view owns no data (it only reads), so stopping the SDK's
server waits at most ``SERVER_STOP_TIMEOUT`` (a client that never answers the close must not hold
the rig's stop; one line says so), and the DDS teardown after it is bounded as every node's, but
without the stack dump (``main_for(..., teardown_stacks=False)``): a viewer's hung socket is not a
fault of the run.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, Sequence

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig_runtime.node_parameters import NodeConfigError, ProcessTuning
from rig_runtime.reader_sampling import SAMPLED_READER_SUFFIX
from rig_runtime.rig_topics import RIG_TOPIC_TYPES, RUN_VERDICT
from rig_runtime.ros_runtime import (
    RigNode,
    declare_from_specs,
    main_for,
    process_tuning_from_environment,
    tune_process,
)
from suspension_bags.definitions import definition_starts_with_stamp, header_stamp_ns, message_definition
from suspension_bags.errors import BagFormatError
from suspension_bags.recorder_node import message_class
from suspension_view.live_view import (
    SAMPLED_TOPICS,
    Reference,
    SimTimeGrid,
    ViewError,
    ViewServer,
    view_node_specs,
    view_subscriptions,
)

ONCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stream_qos(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def _never_called(_data: bytes) -> None:
    """The taps' callback: their node is never spun, the queues are read by ``ViewNode.poll``."""


TAP_LINGER = 2.0  # [s] a tap no viewer has wanted for this long is dropped (keep_taps false)
SERVER_STOP_TIMEOUT = 1.0  # [s] the SDK server's stop (it releases the GIL while it waits)


class _Tap:
    """One topic served: the topic read for it, its subscription (never spun; None while dropped),
    whether its messages start with a stamp, whether one has arrived yet, and since when no
    viewer has wanted it (None: one does)."""

    def __init__(self, source: str, msg_type: Any, qos: QoSProfile, stamped: bool) -> None:
        self.source = source
        self.msg_type = msg_type
        self.qos = qos
        self.stamped = stamped
        self.subscription: Any = None
        self.flowing = False
        self.unwatched_since: float | None = time.monotonic()


class ViewNode(RigNode):
    def __init__(self) -> None:
        super().__init__("view_node")
        values = declare_from_specs(self, view_node_specs())
        if values["sched_idle"] and process_tuning_from_environment().empty:
            # every thread that exists now (rclpy's, DDS's); the SDK's, started below, inherit it
            tune_process("view_node", ProcessTuning(idle=True))
        self.topics = values["topics"].split()
        unknown = [t for t in self.topics if t not in RIG_TOPIC_TYPES]
        if unknown or not self.topics:
            raise NodeConfigError(f"view_node: topics must name rig topics ({', '.join(RIG_TOPIC_TYPES)}), "
                                  f"got {values['topics']!r}")
        self.poll_period: float = values["poll_period"]
        self.grid = SimTimeGrid(values["max_rate_hz"], values["status_rate_hz"])
        reference = Reference(values["travel_limit"], values["spool_limit"], values["theta_true"])
        schemas: dict[str, tuple[str, str]] = {}
        for topic in self.topics:
            try:
                type_name = RIG_TOPIC_TYPES[topic]
                schemas[topic] = (type_name, message_definition(type_name))
            except BagFormatError as exc:
                raise NodeConfigError(f"view_node: cannot serve {topic}: {exc}") from None
        try:
            self.server = ViewServer(values["host"], values["port"], topics=schemas, reference=reference)
        except ViewError as exc:
            raise NodeConfigError(f"view_node: {exc}") from None
        # The subscriptions live on a node of their own that no executor spins (see the module
        # doc); without the process's global arguments, so `-r __node:=...` does not rename it too.
        # Named as a sampler on a grid the publishers' sampling serves (see SAMPLED_READER_SUFFIX).
        self.sampled = self.grid.status_on_sampled_grid
        tap_name = f"{self.get_name()}{SAMPLED_READER_SUFFIX if self.sampled else '_tap'}"
        self.tap_node = Node(tap_name, use_global_arguments=False, context=self.context)
        self.read: dict[str, int] = {topic: 0 for topic in self.topics}  # messages taken per topic
        self.taps: dict[str, _Tap] = {}
        subscribed = view_subscriptions(self.topics, values["max_rate_hz"])
        for topic, (type_name, definition) in schemas.items():
            try:
                msg_type = message_class(type_name)
            except ImportError as exc:
                self.server.close()
                raise NodeConfigError(f"view_node: cannot serve {topic}: {exc}") from None
            qos = ONCE_QOS if topic == RUN_VERDICT else stream_qos(values["queue_depth"])
            tap = _Tap(subscribed[topic], msg_type, qos, definition_starts_with_stamp(definition))
            self._open(tap)  # every tap from the start: the launcher counts them (run_plan.view_topics)
            self.taps[topic] = tap
        self.keep_taps: bool = values["keep_taps"]
        self.get_logger().info(
            f"serving {', '.join(self.topics)} on {self.server.url} (max {values['max_rate_hz']:g} messages "
            f"per sim second per topic, {values['status_rate_hz']:g} for {', '.join(sorted(SAMPLED_TOPICS))}"
            + (f"; {', '.join(sorted(SAMPLED_TOPICS & set(self.topics)))} sampled by their publishers"
               if self.sampled and SAMPLED_TOPICS & set(self.topics) else "")
            + "".join(f"; {topic} read from {source}" for topic, source in subscribed.items()
                      if source != topic)
            + "); open it in Foxglove with docs/foxglove/rig_layout.json"
        )
        print(f"view_node ready: {self.server.url}", flush=True)

    def _open(self, tap: _Tap) -> None:
        tap.subscription = self.tap_node.create_subscription(tap.msg_type, tap.source, _never_called, tap.qos,
                                                             raw=True)

    def _take(self, tap: _Tap) -> Any:
        sub = tap.subscription
        with sub.handle:
            return sub.handle.take_message(sub.msg_type, True)

    def _unwatched(self, topic: str, tap: _Tap, now: float) -> None:
        """No viewer wants ``topic``: drop its tap ``TAP_LINGER`` after the last one left, so the
        publishers stop sending for the view (no reader, no copy: reader_sampling), but only once
        the run has started (a message arrived): the rig's start counted this reader."""
        if tap.subscription is None:
            return
        if tap.unwatched_since is None:
            tap.unwatched_since = now
        if not tap.flowing:
            tap.flowing = self._take(tap) is not None  # one message a poll at most, not forwarded
        if (tap.flowing and not self.keep_taps and topic != RUN_VERDICT
                and now - tap.unwatched_since >= TAP_LINGER):
            self.tap_node.destroy_subscription(tap.subscription)
            tap.subscription = None
            self.get_logger().info(f"no viewer on {topic}: stopped reading {tap.source}")

    def poll(self) -> None:
        """Forward what arrived on every topic a client subscribed to (decimated); drop the taps no
        viewer wants and take them again when one does."""
        now = time.monotonic()
        for topic, tap in self.taps.items():
            if not self.server.subscribed(topic):
                self._unwatched(topic, tap, now)
                continue
            tap.unwatched_since = None
            if tap.subscription is None:
                self._open(tap)
                self.get_logger().info(f"a viewer on {topic}: reading {tap.source} again")
                continue  # DDS matches the new reader meanwhile
            while True:
                taken = self._take(tap)
                if taken is None:
                    break
                tap.flowing = True  # a message, not a viewer: a viewer may come and go before step 0
                data, info = taken
                self.read[topic] += 1
                stamp = header_stamp_ns(data) if tap.stamped else int(info["source_timestamp"])
                if self.grid.admit(topic, stamp):
                    self.server.log(topic, data, stamp)
        self.server.sync_time()  # once a poll: the playhead moves with the poll, not per message

    def run(self, executor: Any) -> int:
        next_poll = time.monotonic()
        while self.running():
            # the executor serves this node's parameter services; its timeout paces the polls
            executor.spin_once(timeout_sec=max(0.0, next_poll - time.monotonic()))
            now = time.monotonic()
            if now >= next_poll:
                self.poll()
                next_poll = now + self.poll_period
        self.poll()
        read = ", ".join(f"{topic}={count}" for topic, count in sorted(self.read.items()))
        print(f"view_node: read {read}; forwarded {self.server.counts_text()}", flush=True)
        return self.exit_code()

    def destroy_node(self) -> None:
        self._stop_server()
        self.tap_node.destroy_node()
        super().destroy_node()

    def _stop_server(self) -> None:
        """Stop the Foxglove server, waiting at most ``SERVER_STOP_TIMEOUT``: the SDK's stop waits
        for every client's close, and a client that never answers must not hold the rig's stop
        (the server's threads end with the process)."""
        stopper = threading.Thread(target=self.server.close, name="view-server-stop", daemon=True)
        stopper.start()
        stopper.join(SERVER_STOP_TIMEOUT)
        if stopper.is_alive():
            print(f"view_node: the Foxglove server did not stop within {SERVER_STOP_TIMEOUT:g} s "
                  "(a client did not close); exiting without it", file=sys.stderr, flush=True)


def main(args: Sequence[str] | None = None) -> int:
    return main_for(ViewNode, args, __doc__ or "", view_node_specs, teardown_stacks=False)


if __name__ == "__main__":
    sys.exit(main())
