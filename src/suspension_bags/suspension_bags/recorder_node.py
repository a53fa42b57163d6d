"""Recorder node: writes the rig's topics into a rosbag2 MCAP bag as messages arrive.

Subscriptions are ``raw=True`` (the CDR bytes exactly as received go into the bag). With an
empty ``topics`` parameter every discovered topic is recorded (ROS-internal /rosout and
/parameter_events only when named); topics are discovered again every ``discovery_period``.
The parameters are the table ``recorder_node_parameters`` (``-h`` prints it).

Timestamps (the MCAP log time, rosbag2's receive time):
- wall clock (``use_sim_time`` false): log time = system time at receipt, publish time = the
  message's header stamp if it has one, else the log time.
- sim time (``use_sim_time`` true): the bag's timeline is the simulation's. A message whose first
  field is a std_msgs/Header (all rig messages) or a Clock is logged at that stamp: the exact sim
  time of the sample, independent of the order in which DDS delivers the topics (a state can
  arrive before the /clock tick that matches it). Other messages get the /clock time at receipt,
  clamped to be non-decreasing per topic. ``stamp_source`` = ``receipt`` forces receipt times.
Per topic the log times are then monotonic (a publisher stamps its samples in order), and
readers that merge topics in log-time order (rosbags, mcap, ``ros2 bag play``) see one
monotonic sim timeline.

SIGINT/SIGTERM: stop taking new work, drain what DDS still holds, write the summary and
metadata.yaml, print the message counts, exit 0. SIGKILL: every chunk closed so far is in the
file (chunks close at ``chunk_size`` bytes and every ``flush_period`` seconds); ``rig repair``
rebuilds the rest. Exit code 2: an invalid parameter or an output directory that is not empty.

A write that fails (a full disk, a destination made read-only, an I/O error) ends the recording
at once with one line naming the file and the cause (``RIG write_error {...}`` for the launcher,
which stops the run in order) and exit code 7: what was written before is in the file, and
``rig repair BAG --out DIR`` rebuilds it elsewhere when the destination cannot take more.

A plant counts the recorder among its ``startup_observers`` by its /plant/timing reader, so the
recorder creates that reader only once it hears a publisher of /road and /controller/command
(``input_match_timeout`` at most): the plant's step 0 then waits until the recorder can take the
first command of any controller, the rig's or an external one.

For the launcher's completeness check the node prints what it has received per topic
(``RIG received {...}``) every ``RECEIVED_PERIOD`` while the counts change: the launcher stops
the recorder only once it has every message the publishers said they sent (or it stops gaining).
"""

from __future__ import annotations

import errno
import functools
import importlib
import json
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig_runtime.node_parameters import NodeConfigError
from rig_runtime.rig_topics import PLANT_TIMING, RIG_TOPIC_TYPES
from rig_runtime.ros_runtime import RigNode, declare_from_specs, main_for
from suspension_bags.definitions import (
    definition_starts_with_stamp,
    header_stamp_ns,
    split_type_name,
    type_description_hash,
)
from suspension_bags.errors import BagFormatError
from suspension_bags.metadata import TopicInfo, parse_custom_data
from suspension_bags.qos import QosProfile
from suspension_bags.recorder_node_parameters import (
    EXIT_WRITE_ERROR,
    PLANT_INPUTS,
    RECEIVED_MARK,
    RECORDER_NODE,
    RECORDER_NODE_PARAMETERS,
    WRITE_ERROR_MARK,
)
from suspension_bags.writer import BagWriter, default_bag_name

SPIN_TIMEOUT = 0.05  # [s] longest wait in the executor before the loop checks its timers
DRAIN_QUIET = 0.3  # [s] after a stop request: end when nothing arrived for this long
DRAIN_LIMIT = 3.0  # [s] ... or after this long in any case
PRESENCE_POLL = 0.01  # [s] spin timeout while the /plant/timing reader is held back (release_presence)
RECEIVED_PERIOD = 0.2  # [s] between the launcher's ``RIG received`` lines (only when counts changed)


def write_error_text(path: Path, exc: OSError) -> str:
    """One line: the file and the cause, e.g. ``cannot write bag_0.mcap: No space left on device``."""
    cause = exc.strerror or str(exc) or type(exc).__name__
    code = errno.errorcode.get(exc.errno or 0, "")
    return f"cannot write {exc.filename or path}: {cause}" + (f" ({code})" if code else "")


def message_class(type_name: str) -> Any:
    """The generated Python class of ``pkg/msg/Type``; ImportError if not installed."""
    package, namespace, name = split_type_name(type_name)
    module = importlib.import_module(f"{package}.{namespace}")
    try:
        return getattr(module, name)
    except AttributeError:
        raise ImportError(f"{package}.{namespace} has no message {name}") from None


def qos_from_rclpy(profile: QoSProfile) -> QosProfile:
    """An endpoint's QoS as rosbag2 stores it (version-9 policy names, durations in ns)."""
    name = QosProfile.policy_name
    return QosProfile(
        history=name("history", int(profile.history)),
        depth=int(profile.depth),
        reliability=name("reliability", int(profile.reliability)),
        durability=name("durability", int(profile.durability)),
        deadline_ns=int(profile.deadline.nanoseconds),
        lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=name("liveliness", int(profile.liveliness)),
        liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def request_qos(offers: Sequence[QosProfile], depth: int) -> QoSProfile:
    """rosbag2's adapt_request_to_offers: reliable / transient-local only if every publisher is."""
    reliable = all(o.reliability == "reliable" for o in offers) if offers else True
    transient = all(o.durability == "transient_local" for o in offers) if offers else False
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


class _TopicRecording:
    """What the recorder keeps per subscribed topic."""

    def __init__(self, name: str, type_name: str, stamped: bool) -> None:
        self.name = name
        self.type_name = type_name
        self.stamped = stamped
        self.received = 0
        self.last_log_time = 0
        self.subscription: Any = None


class RecorderNode(RigNode):
    closed = True  # nothing to close until the bag is open

    def __init__(self) -> None:
        super().__init__(RECORDER_NODE)
        values = declare_from_specs(self, RECORDER_NODE_PARAMETERS)
        output = values["output"] or default_bag_name()
        self.topics_requested: list[str] = [t for t in values["topics"] if t]
        self.exclude = set(values["exclude"])
        self.discovery_period: float = values["discovery_period"]
        self.flush_period: float = values["flush_period"]
        self.stamp_source: str = values["stamp_source"]
        self.queue_depth: int = values["queue_depth"]
        self.status_period: float = values["status_period"]
        self.presence_due = time.monotonic() + values["input_match_timeout"]
        self.presence_held = True  # the reader of PLANT_TIMING not created yet
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.use_stamps = self.stamp_source == "header" or (self.stamp_source == "auto" and self.sim_time)
        try:
            self.writer = BagWriter(
                Path(output),
                chunk_size=values["chunk_size"],
                compression=values["compression"],
                custom_data=parse_custom_data(c for c in values["custom_data"] if c),
            )
        except (ValueError, BagFormatError) as exc:  # a malformed custom_data entry, an output in use
            raise NodeConfigError(f"{RECORDER_NODE}: {exc}") from None
        self.closed = False
        self.write_error = ""
        self._reported: dict[str, int] = {}
        self.bag_dir = self.writer.bag_dir
        self.recordings: dict[str, _TopicRecording] = {}
        self.unrecordable: dict[str, str] = {}
        self.last_arrival = time.monotonic()
        self.discover()
        self.get_logger().info(
            f"recording to {self.bag_dir} ({'sim' if self.sim_time else 'wall'} time, "
            f"{'header stamps' if self.use_stamps else 'receipt times'}); "
            f"topics: {', '.join(sorted(self.recordings)) or 'waiting for discovery'}"
        )

    # -- discovery and subscriptions --------------------------------------------------------

    def wanted(self, topic: str) -> bool:
        if self.topics_requested:
            return topic in self.topics_requested
        return topic not in self.exclude

    def discover(self) -> None:
        """Subscribe to every wanted topic whose type is known (discovered or a rig topic)."""
        discovered = {name: types for name, types in self.get_topic_names_and_types()}
        candidates = set(discovered)
        # The rig's topics are subscribed at once, before their publishers are discovered (the
        # types are known): discovery can take seconds on a loaded machine, and a lockstep run
        # that started meanwhile would lose its first steps on a topic found late.
        candidates.update(RIG_TOPIC_TYPES)
        for topic in sorted(candidates):
            if topic in self.recordings or topic in self.unrecordable or not self.wanted(topic):
                continue
            if topic == PLANT_TIMING and self.presence_held:
                continue  # release_presence() subscribes them
            types = discovered.get(topic) or [RIG_TOPIC_TYPES[topic]]
            if topic not in discovered and not self._type_available(types[0]):
                continue  # a rig topic whose interface package is not installed here
            if len(types) > 1:
                self._skip(topic, f"has several types {types}")
                continue
            self._subscribe(topic, types[0])

    def release_presence(self) -> None:
        """Subscribe to ``PLANT_TIMING`` once every recorded plant input has a matched publisher
        (or ``input_match_timeout`` passed): only then can a plant that counts this recorder start."""
        if not self.presence_held:
            return
        unheard = [t for t in PLANT_INPUTS
                   if t in self.recordings and self.recordings[t].subscription.get_publisher_count() < 1]
        if unheard and time.monotonic() < self.presence_due:
            return
        if unheard:
            # a warning where a plant is known to wait for us, else a note (a recording of other topics)
            logger = self.get_logger()
            log = logger.warning if self.count_publishers(PLANT_TIMING) else logger.info
            log(f"no publisher of {', '.join(unheard)} heard within input_match_timeout: subscribing to "
                f"{PLANT_TIMING} anyway (a plant waiting for this recorder starts now; what the bag "
                "misses makes the run invalid)")
        self.presence_held = False
        self.discover()

    @staticmethod
    def _type_available(type_name: str) -> bool:
        try:
            message_class(type_name)
        except ImportError:
            return False
        return True

    def _skip(self, topic: str, reason: str) -> None:
        self.unrecordable[topic] = reason
        self.get_logger().warning(f"not recording {topic}: {reason}")

    def _subscribe(self, topic: str, type_name: str) -> None:
        try:
            msg_type = message_class(type_name)
            definition = self.writer.definition(type_name)
        except (ImportError, ValueError, BagFormatError) as exc:
            self._skip(topic, f"type {type_name} is not available here ({exc})")
            return
        stamped = definition_starts_with_stamp(definition)
        recording = _TopicRecording(topic, type_name, stamped)
        offers = [qos_from_rclpy(e.qos_profile) for e in self.get_publishers_info_by_topic(topic)]
        recording.subscription = self.create_subscription(
            msg_type,
            topic,
            functools.partial(self.on_message, recording),
            request_qos(offers, self.queue_depth),
            raw=True,
        )
        self.recordings[topic] = recording

    def _register_in_bag(self, recording: _TopicRecording) -> None:
        """The bag's channel is created at the first message, when the publishers are known."""
        endpoints = self.get_publishers_info_by_topic(recording.name)
        offers = [qos_from_rclpy(e.qos_profile) for e in endpoints]
        type_hash = next((e.topic_type_hash for e in endpoints if e.topic_type_hash), "")
        type_hash = str(type_hash) or type_description_hash(recording.type_name)
        self.writer.add_topic(TopicInfo(recording.name, recording.type_name, offers, type_hash))

    # -- messages ---------------------------------------------------------------------------

    def on_message(self, recording: _TopicRecording, data: bytes) -> None:
        stamp_ns = None
        if recording.stamped:
            try:
                stamp_ns = header_stamp_ns(data)
            except ValueError:
                stamp_ns = None
        if self.use_stamps and stamp_ns is not None:
            log_ns = stamp_ns
        else:
            log_ns = max(self.get_clock().now().nanoseconds, recording.last_log_time)
        if self.write_error:
            recording.received += 1  # received, not written: the bag says what it holds
            return
        try:
            if not self.writer.has_topic(recording.name):
                self._register_in_bag(recording)
            self.writer.write(
                recording.name,
                log_ns,
                data,
                stamp_ns if stamp_ns is not None else log_ns,
                sequence=recording.received,
            )
        except OSError as exc:
            self._write_failed(exc)
        recording.received += 1
        recording.last_log_time = log_ns
        self.last_arrival = time.monotonic()

    def _write_failed(self, exc: OSError) -> None:
        """A full disk or a read-only destination: stop recording, say so in one line, exit 7."""
        if self.write_error:
            return
        self.write_error = write_error_text(self.writer.path, exc)
        record = {"file": str(exc.filename or self.writer.path), "error": self.write_error}
        print(f"{WRITE_ERROR_MARK} {json.dumps(record)}", flush=True)
        self.fail(EXIT_WRITE_ERROR, f"{self.write_error}; recording stopped (what was written before is in "
                                    f"the file: `rig repair {self.bag_dir} --out DIR` rebuilds it elsewhere)")

    def _report_received(self) -> None:
        counts = {name: r.received for name, r in sorted(self.recordings.items())}
        if counts != self._reported:
            print(f"{RECEIVED_MARK} {json.dumps(counts)}", flush=True)
            self._reported = counts

    @property
    def received(self) -> int:
        return sum(r.received for r in self.recordings.values())

    def counts_text(self) -> str:
        return ", ".join(f"{name}={r.received}" for name, r in sorted(self.recordings.items()))

    # -- the loop ---------------------------------------------------------------------------

    def run(self, executor: Any) -> int:
        """Record until SIGINT/SIGTERM, then drain and close the bag (``main_for`` calls this).

        The stop leaves the context alive (``start_rclpy``), so the messages already in flight
        can still be taken and written before the bag is closed.
        """
        print(f"recorder ready: {self.bag_dir}", flush=True)
        try:
            next_discovery = next_flush = next_status = next_report = time.monotonic()
            while self.running():
                executor.spin_once(timeout_sec=SPIN_TIMEOUT if not self.presence_held else PRESENCE_POLL)
                self.release_presence()
                now = time.monotonic()
                if now >= next_discovery:
                    self.discover()
                    next_discovery = now + self.discovery_period
                if now >= next_flush:
                    self._flush()
                    next_flush = now + self.flush_period
                if now >= next_report:
                    self._report_received()
                    next_report = now + RECEIVED_PERIOD
                if self.status_period > 0 and now >= next_status:
                    if now > next_status or self.received:
                        self.get_logger().info(f"received {self.received}: {self.counts_text()}")
                    next_status = now + self.status_period
            # Drain: DDS may still hold messages published just before the stop request.
            stopped_at = time.monotonic()
            while rclpy.ok() and not self.write_error:
                now = time.monotonic()
                if now - stopped_at > DRAIN_LIMIT or now - max(self.last_arrival, stopped_at) > DRAIN_QUIET:
                    break
                executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        finally:
            self.close()
            self._report_received()
        return self.exit_code()

    def _flush(self) -> None:
        if self.write_error:
            return
        try:
            self.writer.flush()
        except OSError as exc:
            self._write_failed(exc)

    def close(self) -> None:
        """Write the bag's summary and metadata.yaml and say what it holds (once)."""
        if self.closed:
            return
        self.closed = True
        for recording in self.recordings.values():
            self.destroy_subscription(recording.subscription)
        if not self.write_error:
            try:
                self.writer.close()
            except OSError as exc:  # the summary or metadata.yaml did not fit
                self._write_failed(exc)
        if self.write_error:
            self.writer.abandon()
            written = self.writer.message_count
            print(f"recorder: {self.write_error}; {self.bag_dir} holds at most the {written} messages "
                  f"written before, without its summary ({self.counts_text()} received)", flush=True)
            return
        print(
            f"recorder: wrote {self.writer.message_count} messages on {len(self.writer.topics)} topics "
            f"to {self.bag_dir} ({self.counts_text()})",
            flush=True,
        )

    def destroy_node(self) -> None:
        self.close()  # a bag is closed even when its loop never ran (an exception before it)
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    return main_for(RecorderNode, args, __doc__ or "", lambda: RECORDER_NODE_PARAMETERS)


if __name__ == "__main__":
    sys.exit(main())
