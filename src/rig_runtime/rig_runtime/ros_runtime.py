"""What every rig node shares: discovery default, QoS, parameters from tables, the main loop.

Longer than 600 lines on purpose: it is the rig's one rclpy module outside the nodes (the pure
core's import check allows it by name), so all of rclpy's surface the nodes share stays in one file.

This is the one helper module that imports rclpy outside a ``*_node.py``; it lives here so the
plant, road and controller nodes can all use it (see ``node_parameters`` for why this package).

Traps of the ROS 2 wheels handled once here (docs/setup.md): discovery stays on this machine unless the
user sets ``ROS_AUTOMATIC_DISCOVERY_RANGE``; the EventsExecutor is only ever spun with a
timeout (without one it hangs at 100 % CPU and ignores SIGINT); SIGINT/SIGTERM and external
shutdown end the loop cleanly with exit code 0. SIGINT/SIGTERM are handled here, not by rclpy
(whose handler shuts the context down at once): the node's loop ends, then its publishers wait
(bounded) until every reader has acknowledged what was published, so a recorder still gets the
last messages of a node that exits right after sending them.

Process tuning (``RIG_PROCESS_TUNING``, see ``ProcessTuning``): SCHED_FIFO, nice or CPU affinity
for a node whose wake-up latency matters (the realtime plant and controller) or does not (road,
recorder). It is applied before rclpy.init, so the DDS threads inherit it; what the OS refuses
(SCHED_FIFO and a lower nice need CAP_SYS_NICE or an rtprio/nice rlimit) is logged on stderr and
the node runs on without it.
"""

from __future__ import annotations

import faulthandler
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from parameter_schema.spec import ParamSpec
from rig_runtime.node_parameters import (
    HEARD_MARK,
    PROCESS_TUNING_VARIABLE,
    SENT_MARK,
    STACK_DUMP_SIGNAL,
    TEARDOWN_MARK,
    NodeConfigError,
    ProcessTuning,
)
from rig_runtime.ros_environment import default_rig_dds
from rig_runtime.stamps import seconds as seconds  # the nodes import it from here

# (the rmw reads the discovery and profile variables when rclpy.init creates the context)


# Every rig topic is reliable and volatile. The depth is the window in which a lagging recorder
# still gets samples resent: several seconds of a lockstep run at a few thousand steps per second
# (the handshake itself never has more than a few messages in flight). It costs memory only while
# a reader lags: acknowledged samples are not kept (docs/reliability.md, "Constants").
RIG_QOS_DEPTH = 10000
SPIN_TIMEOUT = 0.1  # [s] longest a node sleeps in the executor before checking for shutdown
# [s] in all, for readers to acknowledge a node's last messages before it exits: a lagging recorder
# catches up within it (docs/reliability.md, "Constants"); the launcher allows a node 8 s
# (graph_nodes.SIGINT_TIMEOUT) to stop.
FLUSH_TIMEOUT = 5.0
ORPHAN_FLUSH_TIMEOUT = 0.5  # [s] the same when the launcher died: the recorder is stopping too
# [s] longest DDS teardown after the work is done (then stacks and exit 1); orphans: a shorter one
TEARDOWN_TIMEOUT = 3.0
ORPHAN_TEARDOWN_TIMEOUT = 1.0
# rclpy's own publishers: nobody records them, and /rosout's transient-local history need not drain
_NOT_FLUSHED = ("/rosout", "/parameter_events")


def rig_qos(depth: int = RIG_QOS_DEPTH) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


class LoopLogger:
    """A node's logger for lines written on the loop's path (incident logs): the same output
    (console, /rosout, the log file: rcutils' handlers), without rclpy's per-call caller lookup.
    rclpy's ``Logger.log`` identifies its caller through ``inspect``, which reads the source file:
    0.6 ms a line at the median here, 5 ms at p90, against 9 us for the rcutils call itself, and a
    1 kHz loop that logs its first late commands made more of them late that way."""

    def __init__(self, logger: Any, where: str = "loop") -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation
        from rclpy.logging import LoggingSeverity

        self._log_call = rclpy_implementation.rclpy_logging_rcutils_log
        self._logger = logger
        self._name = logger.name
        self._where = where
        self._severity = {"debug": LoggingSeverity.DEBUG, "info": LoggingSeverity.INFO,
                          "warning": LoggingSeverity.WARN, "error": LoggingSeverity.ERROR}

    def _log(self, level: str, message: str) -> None:
        severity = self._severity[level]
        if self._logger.is_enabled_for(severity):
            self._log_call(severity, self._name, message, self._where, __file__, 0)

    def info(self, message: str) -> None:
        self._log("info", message)

    def warning(self, message: str) -> None:
        self._log("warning", message)

    def error(self, message: str) -> None:
        self._log("error", message)


class LoopWaiter:
    """The loop's subscriptions taken from one reused rcl wait set: ``spin_once(timeout)`` waits
    for any of them and runs their callbacks for every message taken, as the executor would, but
    without the executor on the path. Measured on the bare two-process 1 kHz loop
    (benchmarks/middleware_floor.py, interleaved, load 12-15): late at d = 1 in 0.5-0.9 % of the
    steps against 3.8-9.9 % with the EventsExecutor's ``spin_once``. Everything else of the node
    (parameter services, other subscriptions) stays with the executor: the wait set also waits
    for the node's ``services``, and a request that comes in is served by an executor turn at
    once; ``serve(executor)`` gives it the turns the messages taken here need."""

    # The executor still queues an event for each message the wait set took (its take then finds
    # nothing); one executor turn handles every queued event, so ``serve`` turns it once every
    # DRAIN_EVERY messages taken, which bounds that queue. Not every step: an EventsExecutor turn
    # costs ~35 us of CPU and, even with nothing to do, sleeps ~0.1 ms (measured here: 155 us of
    # wall time for spin_once(0)), on the loop's path in lockstep.
    DRAIN_EVERY = 256

    def __init__(self, subscriptions: Sequence[Any], context: Any = None, services: Sequence[Any] = (),
                 executor: Any = None) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation

        self._subs = list(subscriptions)
        self._executor = executor  # serves the requests to ``services`` (None: they wait for ``serve``)
        self._services = list(services) if executor is not None else []
        handle = (context or rclpy.get_default_context()).handle
        counts = (len(self._subs), 0, 0, 0, len(self._services), 0)  # subscriptions ... services, events
        self._wait_set = rclpy_implementation.WaitSet(*counts, handle)
        self._taken = 0

    def spin_once(self, timeout_sec: float = 0.0, take_until: float | None = None) -> None:
        """Wait up to ``timeout_sec`` for a message and take what is there, one message of each
        subscription per pass, in the order given, until a pass takes nothing or, with
        ``take_until`` (a ``time.perf_counter()`` instant), until that instant has passed: what
        is left waits in the reader's history for the next call."""
        ws = self._wait_set
        ws.clear_entities()
        for sub in self._subs:
            ws.add_subscription(sub.handle)
        for srv in self._services:
            ws.add_service(srv.handle)
        ws.wait(max(0, round(timeout_sec * 1e9)))
        if self._services and ws.get_ready_entities("service"):
            # a parameter request: served now (left waiting, it would end every wait at once)
            self._turn(self._executor)
        ready = ws.get_ready_entities("subscription")
        if not ready:
            return
        # One message per subscription per pass, every subscription each pass (one that was
        # empty at the wait may have had a message since), not each queue drained in turn: a
        # block of lookahead samples (the road sends 50 at a time) would otherwise hold the
        # command behind it, and the stop at ``take_until`` lets the plant wake on time with a
        # block still queued (measured: 50 road callbacks in one take made it wake 1-3 ms late)
        while True:
            took = False
            for sub in self._subs:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is not None:
                    took = True
                    self._taken += 1
                    sub.callback(taken[0])
            if not took or (take_until is not None and time.perf_counter() >= take_until):
                return

    def _turn(self, executor: Any) -> None:
        self._taken = 0
        executor.spin_once(timeout_sec=0.0)

    def serve(self, executor: Any) -> None:
        """The executor's turn when it is due: the events of DRAIN_EVERY messages taken here, and
        (without ``services`` given) whatever else the node serves."""
        if self._taken >= self.DRAIN_EVERY or not self._services:
            self._turn(executor)


def loop_waiter(executor: Any, subscriptions: Sequence[Any], services: Sequence[Any] = ()) -> Any:
    """What a node's loop waits in: a ``LoopWaiter`` over ``subscriptions`` (and the node's
    ``services``, served by ``executor``) with ``wait=set`` in ``RIG_PROCESS_TUNING``, else the
    executor itself."""
    try:
        wanted = process_tuning_from_environment().wait_set
    except NodeConfigError:
        wanted = False  # already refused at start-up
    return LoopWaiter(subscriptions, services=services, executor=executor) if wanted else executor


def stamp_for_step(step: int, rate_hz: float) -> Time:
    """Sim time of sample k, t_k = k / rate_hz, rounded to the nanosecond."""
    ns = round(step * 1_000_000_000 / rate_hz)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _descriptor(spec: ParamSpec, description: str | None = None) -> ParameterDescriptor:
    desc = ParameterDescriptor(description=description or spec.describe(), read_only=spec.read_only)
    if spec.kind == "float" and (spec.minimum is not None or spec.maximum is not None):
        desc.floating_point_range = [
            FloatingPointRange(
                from_value=-sys.float_info.max if spec.minimum is None else float(spec.minimum),
                to_value=sys.float_info.max if spec.maximum is None else float(spec.maximum),
                step=0.0,
            )
        ]
    elif spec.kind == "int" and (spec.minimum is not None or spec.maximum is not None):
        desc.integer_range = [
            IntegerRange(
                from_value=-(2**63) if spec.minimum is None else int(spec.minimum),
                to_value=2**63 - 1 if spec.maximum is None else int(spec.maximum),
                step=1,
            )
        ]
    if spec.choices:
        desc.additional_constraints = "one of: " + ", ".join(spec.choices)
    return desc


def _ros_value(spec: ParamSpec) -> Any:
    default = spec.default
    return list(default) if isinstance(default, tuple) else default


def declare_from_specs(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """Declare every parameter with its descriptor; returns name -> starting value.

    A value from a params file or ``-p`` that breaks the table's rules (choices, strict
    bounds) stops the node with a ``NodeConfigError`` naming the parameter.
    """
    values: dict[str, Any] = {}
    for spec in specs:
        default = _ros_value(spec)
        if spec.kind == "str_array" and not default:
            # rclpy would type an empty list as a byte array and then refuse `-p name:=['a']`:
            # declared by type instead, unset until given (None: empty)
            default = Parameter.Type.STRING_ARRAY
        param = node.declare_parameter(spec.name, default, _descriptor(spec))
        value = param.value
        if spec.kind == "float_array":
            value = tuple(float(v) for v in value)
        elif spec.kind == "str_array":
            value = tuple(value or ())
        reason = spec.validate(value)
        if reason:
            raise NodeConfigError(f"{node.get_name()}: {reason}")
        values[spec.name] = value
    return values


def table_validator(
    specs: dict[str, ParamSpec],
    extra: Callable[[dict[str, Any]], str | None] | None = None,
) -> Callable[[Sequence[Parameter]], SetParametersResult]:
    """An on-set-parameters callback that checks changes against the table, without side effects.

    ``extra`` sees the proposed name -> value changes and returns a reason to reject them.
    """

    def validate(params: Sequence[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        for p in params:
            spec = specs.get(p.name)
            if spec is None:
                continue  # use_sim_time and other rclpy-owned parameters
            try:
                changes[p.name] = spec.check(p.value)
            except (ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if extra is not None:
            reason = extra(changes)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    return validate


def _thread_ids() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:  # not Linux: the calling thread only
        return [0]


def apply_process_tuning(tuning: ProcessTuning) -> tuple[str, list[str]]:
    """Apply the scheduling part of ``tuning`` to every thread of this process.

    Returns (what is in effect, e.g. ``"fifo=50,cpus=1"``, and one message per refused item).
    Never raises for a refusal: a node without privileges runs as it would have without tuning.
    """
    applied: dict[str, Any] = {}
    refused: list[str] = []
    threads = _thread_ids()
    if tuning.cpus is not None:
        try:
            for tid in threads:
                os.sched_setaffinity(tid, tuning.cpus)
            applied["cpus"] = tuning.cpus
        except (OSError, AttributeError) as exc:
            refused.append(f"CPU affinity {tuning.cpus} refused ({exc})")
    if tuning.fifo_priority is not None:
        try:
            for tid in threads:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(tuning.fifo_priority))
            applied["fifo_priority"] = tuning.fifo_priority
        except (OSError, AttributeError) as exc:
            refused.append(
                f"SCHED_FIFO priority {tuning.fifo_priority} refused ({exc}): needs CAP_SYS_NICE or "
                "an rtprio limit (ulimit -r); running with the default scheduler"
            )
    if tuning.nice is not None:
        try:
            for tid in threads:  # per thread: on Linux a nice value belongs to a thread
                os.setpriority(os.PRIO_PROCESS, tid, tuning.nice)
            applied["nice"] = tuning.nice
        except (OSError, AttributeError) as exc:
            refused.append(f"nice {tuning.nice} refused ({exc}): a lower nice value needs CAP_SYS_NICE")
    if tuning.idle:
        try:
            for tid in threads:
                os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
            applied["idle"] = True
        except (OSError, AttributeError) as exc:
            refused.append(f"SCHED_IDLE refused ({exc}); running with the default scheduler")
    return ProcessTuning(**applied).text() or "default", refused


def apply_started_tuning(name: str, tuning: ProcessTuning | None = None) -> str:
    """The part of ``tuning`` (default ``RIG_PROCESS_TUNING``) that needs the built node: the DDS
    threads' priority (every thread but the Python one, ``dds=P``) and ``gc=freeze``; logged on
    stderr like ``tune_process``. Returns what is in effect ("" for nothing)."""
    import gc
    import threading

    if tuning is None:
        tuning = process_tuning_from_environment()
    applied: list[str] = []
    if tuning.dds_fifo_priority is not None:
        main = threading.main_thread().native_id
        try:
            for tid in _thread_ids():
                if tid != main:
                    os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(tuning.dds_fifo_priority))
            applied.append(f"dds={tuning.dds_fifo_priority}")
        except (OSError, AttributeError) as exc:
            print(f"{name}: process tuning: DDS threads' SCHED_FIFO {tuning.dds_fifo_priority} "
                  f"refused ({exc})",
                  file=sys.stderr, flush=True)
    if tuning.wait_set:
        applied.append("wait=set")  # the nodes' loops read it back (loop_waiter)
    if tuning.gc_freeze:
        gc.collect()
        gc.freeze()  # start-up's objects (messages, the law, numba's) are never scanned again
        applied.append("gc=freeze")
    if applied:
        print(f"{name}: after start-up: {','.join(applied)}", file=sys.stderr, flush=True)
    return ",".join(applied)


def process_tuning_from_environment() -> ProcessTuning:
    """The tuning ``RIG_PROCESS_TUNING`` asks for; ``NodeConfigError`` if it does not parse."""
    try:
        return ProcessTuning.parse(os.environ.get(PROCESS_TUNING_VARIABLE))
    except ValueError as exc:
        raise NodeConfigError(f"{PROCESS_TUNING_VARIABLE}: {exc}") from None


def tune_process(name: str, tuning: ProcessTuning | None = None) -> str:
    """Apply ``tuning`` (default: ``RIG_PROCESS_TUNING``, to be called before rclpy.init) to every
    thread of this process; log the outcome on stderr.

    Returns what is in effect (``"default"`` for nothing).
    """
    if tuning is None:
        tuning = process_tuning_from_environment()
    if tuning.empty:
        return "default"
    applied, refused = apply_process_tuning(tuning)
    for message in refused:
        print(f"{name}: process tuning: {message}", file=sys.stderr, flush=True)
    print(f"{name}: process tuning {tuning.text()} requested, in effect: {applied}",
          file=sys.stderr, flush=True)
    return applied


PROCESS_TUNING_IN_EFFECT = "default"  # set by start_rclpy: what the plant reports in its summary


PARENT_PID_VARIABLE = "RIG_PARENT_PID"  # set by the launcher: the node stops when that process is gone
START_GATE_VARIABLE = "RIG_START_FD"  # set by the launcher: wait for one byte here before joining DDS
PARENT_POLL_PERIOD = 0.2  # [s]


class _StopRequest:
    """Set by SIGINT/SIGTERM (or the parent watchdog); the rclpy context stays valid so publishers
    can still be flushed."""

    requested = False
    reason = ""

    @classmethod
    def handle(cls, signum: int, _frame: object) -> None:
        cls.requested = True
        cls.reason = cls.reason or signal.Signals(signum).name

    @classmethod
    def request(cls, reason: str) -> None:
        cls.reason = cls.reason or reason
        cls.requested = True


def _watch_parent(parent_pid: int) -> None:
    # A launcher that dies by SIGKILL cannot stop its nodes; they notice that they were orphaned
    # (re-parented to init or a subreaper) and stop as on SIGTERM: the recorder closes its bag.
    while not _StopRequest.requested:
        if os.getppid() != parent_pid:
            print(f"parent process {parent_pid} is gone: stopping", file=sys.stderr, flush=True)
            _StopRequest.request("parent died")
            return
        time.sleep(PARENT_POLL_PERIOD)


def start_parent_watchdog() -> None:
    """Stop this process (as on SIGTERM) once the process named by ``RIG_PARENT_PID`` is gone."""
    text = os.environ.get(PARENT_PID_VARIABLE, "")
    if not text:
        return
    try:
        parent = int(text)
    except ValueError:
        raise NodeConfigError(f"{PARENT_PID_VARIABLE} must be a process id, got {text!r}") from None
    if os.getppid() != parent:  # died before we got here
        _StopRequest.request("parent died")
        return
    threading.Thread(target=_watch_parent, args=(parent,), name="rig-parent-watchdog", daemon=True).start()


def _stamp_ns(msg: Any) -> int | None:
    """A message's sim-time stamp in ns: its header's, a Clock's, else None (raw bytes too)."""
    stamp = getattr(getattr(msg, "header", None), "stamp", None) or getattr(msg, "clock", None)
    if stamp is None:
        return None
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class CountedPublisher(Publisher):
    """A publisher that counts what it sent (and the first and last stamps): a node says at its
    exit what a complete bag of the run must hold (``SENT_MARK``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.sent = 0
        self.first_ns: int | None = None
        self.last_ns: int | None = None

    def publish(self, msg: Any) -> None:
        super().publish(msg)
        stamp = _stamp_ns(msg)
        if self.sent == 0:
            self.first_ns = stamp
        self.sent += 1
        self.last_ns = stamp


class HeardCount:
    """What a subscription took while ``hearing`` (a count and the first and last stamps), in the
    form of ``CountedPublisher``'s: a node's ``heard_counts`` for topics whose publishers may not
    say at their exit what they sent."""

    def __init__(self) -> None:
        self.hearing = False
        self.count = 0
        self.first_ns: int | None = None
        self.last_ns: int | None = None

    def take(self, msg: Any) -> None:
        if not self.hearing:
            return
        stamp = _stamp_ns(msg)
        if stamp is not None:
            self.first_ns = stamp if self.first_ns is None else min(self.first_ns, stamp)
            self.last_ns = stamp if self.last_ns is None else max(self.last_ns, stamp)
        self.count += 1

    def record(self) -> dict[str, Any]:
        return {"count": self.count, "first_ns": self.first_ns, "last_ns": self.last_ns}


class RigNode(Node):
    """A node with a loop: ``run(executor)`` spins with timeouts and returns the exit code.

    ``fail(code, message)`` (from a callback too) logs the message once and ends the loop with
    that exit code: how a node stops on foreign traffic or a fault it cannot carry on through.
    """

    failure: tuple[int, str] | None = None

    def running(self) -> bool:
        """False once SIGINT/SIGTERM arrived, the node failed or the context was shut down."""
        return rclpy.ok() and not _StopRequest.requested and self.failure is None

    def fail(self, code: int, message: str) -> None:
        if self.failure is None:
            self.failure = (code, message)
            self.get_logger().error(message)

    def exit_code(self, normal: int = 0) -> int:
        return normal if self.failure is None else self.failure[0]

    def run(self, executor: Any) -> int:
        while self.running():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        return self.exit_code()

    def wait_for_matches(self, executor: Any, wanted: Sequence[tuple[Any, int]], timeout: float) -> str:
        """Wait until every publisher in ``wanted`` has at least its count of matched readers.

        A publisher whose readers are not matched yet would drop what it sends (volatile QoS): a
        recorder that matches late misses the run's first samples. ``executor`` is not spun (DDS
        matches on its own threads), so no callback can publish early; what arrives meanwhile
        waits in the subscriptions' queues. Returns "" when matched, else what is missing (also
        "" at once when stopped: the caller's loop ends on ``running``).
        """
        give_up = time.monotonic() + timeout

        def missing() -> list[str]:
            return [f"{pub.topic_name} has {pub.get_subscription_count()} of {count} subscribers"
                    for pub, count in wanted if pub.get_subscription_count() < count]

        while self.running():
            lacking = missing()
            if not lacking:
                return ""
            if time.monotonic() > give_up:
                return f"after {timeout:g} s: " + ", ".join(lacking)
            time.sleep(0.02)
        return ""

    def create_publisher(self, *args: Any, **kwargs: Any) -> Any:
        """rclpy's, counting what is sent (``CountedPublisher``) unless another class is asked for."""
        kwargs.setdefault("publisher_class", CountedPublisher)
        return super().create_publisher(*args, **kwargs)

    def sent_counts(self) -> dict[str, dict[str, Any]]:
        """topic -> {count, first_ns, last_ns} of every counted publisher but rclpy's own."""
        out: dict[str, dict[str, Any]] = {}
        for pub in self.publishers:
            if pub.topic_name in _NOT_FLUSHED or not isinstance(pub, CountedPublisher):
                continue
            entry = out.setdefault(pub.topic_name, {"count": 0, "first_ns": None, "last_ns": None})
            entry["count"] += pub.sent
            for key, value, pick in (("first_ns", pub.first_ns, min), ("last_ns", pub.last_ns, max)):
                if value is not None:
                    entry[key] = value if entry[key] is None else pick(entry[key], value)
        return out

    def heard_counts(self) -> dict[str, dict[str, Any]]:
        """topic -> {count, first_ns, last_ns} of what the node took during its run (``HEARD_MARK``);
        none by default (a node overrides it for the topics whose publishers may not say)."""
        return {}

    def flush_publishers(self, timeout: float = FLUSH_TIMEOUT, warn: bool = True) -> list[str]:
        """Wait until every reader acknowledged the rig publishers' messages, ``timeout`` for all of
        them together; returns the topics that were not (a reader that died without leaving keeps
        its writer waiting until then), and logs them unless ``warn`` is False. Needs no executor:
        the acknowledgements are DDS's own."""
        if not rclpy.ok():
            return []  # an invalid context: rcl refuses the call
        deadline = time.monotonic() + timeout
        late = []
        for pub in self.publishers:
            if pub.topic_name in _NOT_FLUSHED:
                continue
            remaining = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(seconds=remaining)):
                late.append(pub.topic_name)
        if late and warn:
            self.get_logger().warning(
                f"exiting with messages not acknowledged within {timeout:g} s on {', '.join(late)}"
            )
        return late


def print_help(description: str, specs: Iterable[ParamSpec]) -> None:
    """The node's purpose and its parameter table (for ``--help`` before ``--ros-args``)."""
    print(description.strip())
    print("\nusage: ros2 run <package> <executable> --ros-args [--params-file FILE] [-p NAME:=VALUE ...] "
          "[-r __node:=NAME]\n\nparameters:")
    for spec in specs:
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        ro = ", read-only" if spec.read_only else ""
        print(f"  {spec.name} ({spec.kind}, default {default}{ro}): {spec.describe()}")


def wait_at_start_gate(name: str) -> None:
    """With ``RIG_START_FD`` (the launcher's ``StartGate``): block until the launcher lets this node
    join the domain (it probes the domain for another rig meanwhile). End of file means the
    launcher refused the domain or died: exit without touching DDS."""
    text = os.environ.pop(START_GATE_VARIABLE, "")
    if not text:
        return
    try:
        fd = int(text)
        token = os.read(fd, 1)
        os.close(fd)
    except (ValueError, OSError) as exc:
        raise NodeConfigError(f"{START_GATE_VARIABLE}={text!r} is not a readable pipe: {exc}") from None
    if token != b"g":
        print(f"{name}: the launcher did not release this node (domain refused or launcher gone): exiting",
              file=sys.stderr, flush=True)
        raise SystemExit(0)


def start_rclpy(name: str, args: Sequence[str] | None = None) -> list[str]:
    """The start of every rig process; returns its argv.

    ``RIG_PROCESS_TUNING`` first (before rclpy.init, so the DDS threads inherit it), LOCALHOST
    discovery and the rig's Fast DDS profile unless the environment says otherwise, rclpy.init
    without rclpy's signal handlers, and SIGINT/SIGTERM setting ``stop_requested()``: the context
    stays valid, so a node can still drain its subscriptions and flush its publishers before it
    exits. ``STACK_DUMP_SIGNAL``
    (SIGUSR1) prints every thread's stack. ``NodeConfigError`` for an invalid tuning.
    """
    global PROCESS_TUNING_IN_EFFECT
    argv = list(sys.argv if args is None else args)
    wait_at_start_gate(name)
    PROCESS_TUNING_IN_EFFECT = tune_process(name)
    default_rig_dds()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _StopRequest.handle)
    signal.signal(signal.SIGTERM, _StopRequest.handle)
    start_parent_watchdog()
    # `kill -USR1 PID`: every thread's Python stack to stderr (the node's log), even while a
    # thread is stuck in C; the launcher does it to a node that does not stop before SIGTERM
    faulthandler.register(STACK_DUMP_SIGNAL, all_threads=True)
    return argv


def orphaned() -> bool:
    """True once the launcher that started this process is gone (``RIG_PARENT_PID``): stop fast."""
    return _StopRequest.reason == "parent died"


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM arrived (see ``start_rclpy``)."""
    return _StopRequest.requested


def main_for(
    node_factory: Callable[[], RigNode],
    args: Sequence[str] | None = None,
    description: str = "",
    specs: Callable[[], Iterable[ParamSpec]] | None = None,
    teardown_stacks: bool = True,
) -> int:
    """Init rclpy, build the node, run it with an EventsExecutor, shut down cleanly.

    ``-h``/``--help`` before ``--ros-args`` prints ``description`` and the parameter table.
    ``teardown_stacks`` False: a teardown that hangs still exits after ``TEARDOWN_TIMEOUT``, but
    without every thread's stack in the log (a node that owns no data: the live view).
    """
    global PROCESS_TUNING_IN_EFFECT
    from rclpy.experimental import EventsExecutor

    argv = list(sys.argv if args is None else args)
    own = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in own or "--help" in own:
        print_help(description, specs() if specs else ())
        return 0
    try:
        start_rclpy(Path(argv[0]).stem if argv else "node", argv)
    except NodeConfigError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return 2
    node: RigNode | None = None
    executor = None
    code = 0
    finished = False  # False while an unexpected exception propagates: its traceback exits 1
    try:
        node = node_factory()
        executor = EventsExecutor()
        executor.add_node(node)
        started = apply_started_tuning(Path(argv[0]).stem if argv else "node")
        if started:
            PROCESS_TUNING_IN_EFFECT = ",".join(
                t for t in (PROCESS_TUNING_IN_EFFECT, started) if t != "default")
        code = node.run(executor)
        # orphaned (the launcher died): the promise is to be gone within 2 s, so a short flush
        node.flush_publishers(ORPHAN_FLUSH_TIMEOUT if orphaned() else FLUSH_TIMEOUT)
        # what it sent, for the launcher's check that the bag holds it all
        print(f"{SENT_MARK} {json.dumps(node.sent_counts())}", flush=True)
        heard = node.heard_counts()
        if heard:
            print(f"{HEARD_MARK} {json.dumps(heard)}", flush=True)
        finished = True
    except (KeyboardInterrupt, ExternalShutdownException):
        code, finished = 0, True
    except (NodeConfigError, ParameterException) as exc:  # bad parameters: one line, no traceback
        print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
        code, finished = 2, True
    finally:
        _tear_down(executor, node, code if finished else None, teardown_stacks)
    return code


def _tear_down(executor: Any, node: RigNode | None, declared: int | None, stacks: bool = True) -> None:
    """Release the executor, the node and DDS, bounded by ``TEARDOWN_TIMEOUT``.

    Everything the node had to deliver is flushed before this; what is left is DDS teardown,
    which has been seen to hang for good inside ``destroy_node`` (1 run in about 60 under CI
    load). The guard is faulthandler's own C thread: it needs no GIL, writes every thread's
    stack to stderr (the node's log) and exits 1. The launcher reads the code declared in the
    log before the teardown (``TEARDOWN_MARK``), so a node that finished its work is not counted
    as failed for a hung teardown, only reported.
    """
    if declared is not None:
        print(f"{TEARDOWN_MARK} {declared}", file=sys.stderr, flush=True)
    timeout = ORPHAN_TEARDOWN_TIMEOUT if orphaned() else TEARDOWN_TIMEOUT
    # without stacks the guard writes them where nobody reads (it needs a file; exit=True still
    # ends the process after the timeout, with code 1)
    sink = sys.stderr if stacks else open(os.devnull, "w")  # noqa: SIM115 (open until the guard is cancelled)
    faulthandler.dump_traceback_later(timeout, exit=True, file=sink)
    try:
        if executor is not None:
            executor.shutdown(timeout_sec=0.3 if orphaned() else 1.0)
            if node is not None:
                executor.remove_node(node)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        faulthandler.cancel_dump_traceback_later()
        if sink is not sys.stderr:
            sink.close()
