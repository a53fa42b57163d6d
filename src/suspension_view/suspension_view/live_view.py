"""The Foxglove live view's core (no rclpy): a WebSocket server whose channels carry the rig's CDR
messages under the recorder's ``ros2msg`` schemas, the sim-time decimation, the reference lines
and the layout with the paper's panels.

Used by ``view_node`` (the running graph) and ``rig view BAG`` (a recorded run). Both give the
server the messages' CDR bytes unchanged and the schema text of ``bag_format.message_definition``
(the bag's stored text for a bag, which the recorder wrote with that same function), so a viewer
decodes exactly what a bag holds. The server speaks the Foxglove WebSocket protocol
(``foxglove-sdk``, subprotocol ``foxglove.sdk.v1``), binds to loopback unless told otherwise, and
never makes its caller wait: ``log`` hands the bytes to the SDK's own thread, which drops the
oldest queued message for a client that does not keep up (``message_backlog_size``).

Decimation (``SimTimeGrid``): the per-step topics are forwarded at most ``max_rate_hz`` times per
second of *sim* time, the first message of each cell of one grid 1/max_rate_hz wide: the state k
and the command answering it share a stamp, so they are forwarded together. The rig's status
topics (/plant/timing: counters and latency; /controller/status: theta_hat), which change slowly,
go on a coarser grid of their own (``status_rate_hz``). Every frame costs a viewer's process a
wake-up on the rig's machine, and such wake-ups beside a lockstep loop slow it
(benchmarks/bench_view.py, docs/live_view.md).
"""

from __future__ import annotations

import json
import socket
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from rig_runtime.reader_sampling import SAMPLED_PERIOD_NS, STATUS_SAMPLED_PERIOD_NS
from rig_runtime.rig_topics import (
    CONTROLLER_COMMAND,
    CONTROLLER_STATUS,
    PLANT_STATE,
    PLANT_TIMING,
    RUN_VERDICT,
    SAMPLED_COPIES,
)

DEFAULT_HOST = "127.0.0.1"  # nothing listens off this machine unless asked
DEFAULT_PORT = 8765  # foxglove_bridge's port: Foxglove's "Open connection" offers it
DEFAULT_MAX_RATE_HZ = 100.0  # [Hz of sim time] per topic; a 1 kHz run is shown at every 10th step
# 100 Hz resolves the wheel hop (about 10 Hz) in the acceleration and the command; the status
# topics carry counters, a latency sample and theta_hat, which 20 Hz draws as well.
DEFAULT_STATUS_RATE_HZ = 20.0  # [Hz of sim time] /plant/timing and /controller/status
# What the layout's panels read. /road and /clock are left out: the road height is in PlantState,
# and a reader of /clock makes the plant publish it every step.
VIEW_TOPICS = (PLANT_STATE, PLANT_TIMING, CONTROLLER_COMMAND, CONTROLLER_STATUS, RUN_VERDICT)
UNDECIMATED_TOPICS = frozenset({RUN_VERDICT})  # once per run
REFERENCE_TOPIC = "/view/reference"  # the constant lines of the panels (limits, theta*), JSON
# Frames a viewer needs less often than the data: a constant line is drawn between its points, and
# the server clock only moves Foxglove's playhead. Each is one more frame a client wakes for (with
# one of each per state, they were 40 % of all frames).
REFERENCE_PERIOD_NS = 100_000_000  # [ns of sim time] between reference messages
TIME_PERIOD_NS = 50_000_000  # [ns of sim time] between time broadcasts of a bag replay
REWIND_NS = 1_000_000_000  # [ns] a time this far before the newest is a new run or a replay's restart
SUBPROTOCOL = "foxglove.sdk.v1"
SERVER_NAME = "suspension_rig"
BACKLOG = 4096  # [messages] queued per client before the oldest is dropped
# The publishers' sampling (rig_runtime.reader_sampling: plant_node's /plant/timing,
# controller_node's /controller/status). The view's taps are in a sampler node when its status grid
# is a multiple of the publishers' 50 ms (the default 20 Hz is it), so each step's publish of those
# two topics, once the view's main cost to a lockstep rig, is no longer made for a view alone.
SAMPLED_TOPICS = frozenset({PLANT_TIMING, CONTROLLER_STATUS})
# /plant/state and /controller/command are the loop's own topics, published every step whoever
# reads them: on such a grid the view reads their sampled copies (rig_topics.SAMPLED_COPIES)
# instead, and serves them under the original names.


def view_subscriptions(topics: Sequence[str], max_rate_hz: float) -> dict[str, str]:
    """Per topic served, the topic the view subscribes to for it: a sampled copy where the grid
    allows (``SimTimeGrid.on_sampled_grid`` of the per-step topics' grid), else the topic itself."""
    sampled = SimTimeGrid(max_rate_hz).on_sampled_grid
    return {topic: SAMPLED_COPIES.get(topic, topic) if sampled else topic for topic in topics}


def view_node_specs() -> tuple[Any, ...]:
    """view_node's ROS parameters (``ParamSpec`` table; ``rig graph run --view`` sets them)."""
    from parameter_schema.spec import ParamSpec

    nominal = Reference.nominal()
    return (
        ParamSpec("host", DEFAULT_HOST, "", "address the Foxglove WebSocket server binds to (127.0.0.1: "
                  "this machine only; 0.0.0.0 every interface)", read_only=True),
        ParamSpec("port", DEFAULT_PORT, "", "TCP port of the server (0: any free port, logged)",
                  minimum=0, maximum=65535, read_only=True),
        ParamSpec("topics", " ".join(VIEW_TOPICS), "",
                  "space-separated topics to serve (rig topics: rig_topics.RIG_TOPIC_TYPES)", read_only=True),
        ParamSpec("max_rate_hz", DEFAULT_MAX_RATE_HZ, "Hz",
                  "decimation of the per-step topics: at most this many messages per second of sim time "
                  "per topic, on one grid (a state and its command go together); 0: every message",
                  minimum=0.0, read_only=True),
        ParamSpec("status_rate_hz", DEFAULT_STATUS_RATE_HZ, "Hz",
                  f"decimation of {PLANT_TIMING} and {CONTROLLER_STATUS} (slow signals: counters, latency, "
                  "theta_hat), on a grid of their own; 0: every message", minimum=0.0, read_only=True),
        ParamSpec("sched_idle", True, "",
                  "run every thread of the view at SCHED_IDLE: it takes only CPU time the rig's processes "
                  "leave, and a loop process that wakes takes a CPU from it at once (a connected viewer "
                  "cost a lockstep loop 3-6 % without it, 0-4 % with it: docs/live_view.md); a "
                  "RIG_PROCESS_TUNING given to this node wins", read_only=True),
        ParamSpec("keep_taps", False, "",
                  "keep reading every topic while no viewer subscribes to it; false: once the run has "
                  "started, a topic no viewer has wanted for 2 s is no longer read (its publishers then "
                  "send nothing for the view) until one subscribes again", read_only=True),
        ParamSpec("poll_period", 0.02, "s",
                  "how often the queues are read and forwarded: the node wakes at this rate, not per "
                  "message", minimum=0.001, maximum=1.0, read_only=True),
        ParamSpec("queue_depth", 1000, "messages",
                  "best-effort reader history per topic; older messages are overwritten between polls",
                  minimum=1, maximum=100000, read_only=True),
        ParamSpec("travel_limit", nominal.travel_limit, "m", "reference line: suspension travel limit",
                  minimum=0.0, exclusive_minimum=True, read_only=True),
        ParamSpec("spool_limit", nominal.spool_limit, "m", "reference line: spool hard stop",
                  minimum=0.0, exclusive_minimum=True, read_only=True),
        ParamSpec("theta_true", nominal.theta_true, "N/m^3",
                  "reference line: theta* = alpha A of the true plant",
                  minimum=0.0, exclusive_minimum=True, read_only=True),
    )


class ViewError(Exception):
    """The view cannot be served (bad host or port, port busy): one line for the user."""


def parse_endpoint(text: str, default_host: str = DEFAULT_HOST) -> tuple[str, int]:
    """``PORT`` or ``HOST:PORT`` -> (host, port); ``ViewError`` if it is neither (a port is always
    named, so ``--view SCENARIO`` is an error, not a host)."""
    text = text.strip()
    host, _sep, port_text = text.rpartition(":")
    if not port_text.isdigit():
        raise ViewError(f"view endpoint must be PORT or HOST:PORT, got {text!r}")
    return host.strip("[]") or default_host, check_port_number(int(port_text))


def check_port_number(port: int) -> int:
    if not 0 <= port <= 65535:
        raise ViewError(f"view port must be in 0..65535 (0: any free port), got {port}")
    return port


def port_problem(host: str, port: int) -> str:
    """Why the view could not listen on ``host:port`` ("" if it can, right now).

    Checked before a rig starts, so a busy port is one line before any node runs (the view node
    checks again when it binds: another program may take the port meanwhile).
    """
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        return f"host {host!r} does not resolve ({exc})"
    family, kind, proto, _name, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        # the SDK's listener sets SO_REUSEADDR too: a port in TIME_WAIT is free for it
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as exc:
            return f"cannot listen on {host}:{port}: {exc.strerror or exc}"
    return ""


class SimTimeGrid:
    """Per topic, admit the first message of each cell of a sim-time grid ``1 / max_rate_hz`` wide
    (``max_rate_hz`` 0: every message); the status topics (``SAMPLED_TOPICS``) on a grid of
    ``status_rate_hz`` (None: the same grid). A stamp before the last admitted cell (a new run, a
    replay from the start) starts the topic over."""

    def __init__(self, max_rate_hz: float, status_rate_hz: float | None = None) -> None:
        self.period_ns = _grid_period_ns("max_rate_hz", max_rate_hz)
        self.status_period_ns = (self.period_ns if status_rate_hz is None
                                 else _grid_period_ns("status_rate_hz", status_rate_hz))
        self._last_cell: dict[str, int] = {}

    @property
    def on_sampled_grid(self) -> bool:
        """Whether every cell of the per-step topics' grid starts on a cell of the publishers'
        sampling grid, so the first sampled message of a cell is the first message of the cell
        (``SAMPLED_PERIOD_NS``): the view may then read the sampled copies of those topics."""
        return _on_sampled_grid(self.period_ns, SAMPLED_PERIOD_NS)

    @property
    def status_on_sampled_grid(self) -> bool:
        """The same for the status topics' grid and their publishers' (``STATUS_SAMPLED_PERIOD_NS``,
        50 ms): the view may then ask for their sample only (``SAMPLED_TOPICS``, its taps' node
        named as a sampler)."""
        return _on_sampled_grid(self.status_period_ns, STATUS_SAMPLED_PERIOD_NS)

    def admit(self, topic: str, stamp_ns: int) -> bool:
        period = self.status_period_ns if topic in SAMPLED_TOPICS else self.period_ns
        if not period or topic in UNDECIMATED_TOPICS:
            return True
        cell = stamp_ns // period
        if self._last_cell.get(topic) == cell:
            return False
        self._last_cell[topic] = cell
        return True


def _grid_period_ns(name: str, rate_hz: float) -> int:
    if not rate_hz >= 0.0:
        raise ViewError(f"{name} must be >= 0 (0: every message), got {rate_hz!r}")
    return round(1e9 / rate_hz) if rate_hz > 0 else 0


def _on_sampled_grid(period_ns: int, publishers_period_ns: int) -> bool:
    return period_ns > 0 and period_ns % publishers_period_ns == 0


@dataclass(frozen=True)
class Reference:
    """The panels' constant lines: the travel limits, the spool stop and the true theta."""

    travel_limit: float  # [m]
    spool_limit: float  # [m]
    theta_true: float  # [N/m^3] theta* = alpha A of the true plant

    @classmethod
    def nominal(cls) -> Reference:
        from quarter_car_plant.parameters import PlantParameters

        p = PlantParameters()
        return cls(p.travel_limit, p.spool_limit, p.theta)

    @classmethod
    def from_facts(cls, facts: Mapping[str, Any]) -> Reference:
        """From ``graph_report.plant_facts`` / a bag's custom_data (strings), nominal where absent."""
        nominal = cls.nominal()

        def value(key: str, default: float) -> float:
            try:
                return float(facts[key])
            except (KeyError, TypeError, ValueError):
                return default

        return cls(value("travel_limit", nominal.travel_limit), value("spool_limit", nominal.spool_limit),
                   value("theta_true", nominal.theta_true))

    def message(self) -> dict[str, float]:
        return {"travel_limit": self.travel_limit, "travel_limit_low": -self.travel_limit,
                "spool_limit": self.spool_limit, "spool_limit_low": -self.spool_limit,
                "theta_true": self.theta_true}


REFERENCE_SCHEMA = {
    "title": "suspension_rig view reference",
    "type": "object",
    "properties": {
        "travel_limit": {"type": "number", "description": "suspension travel limit [m]"},
        "travel_limit_low": {"type": "number", "description": "-travel_limit [m]"},
        "spool_limit": {"type": "number", "description": "spool hard stop |x6| [m]"},
        "spool_limit_low": {"type": "number", "description": "-spool_limit [m]"},
        "theta_true": {"type": "number", "description": "theta* = alpha A of the true plant [N/m^3]"},
    },
}


class ViewServer:
    """A Foxglove WebSocket server with one channel per topic (``topics``: topic -> (``pkg/msg/Type``,
    its ros2msg schema text)), in an SDK context of its own (nothing else of the process, such as
    an MCAP writer, logs into it). Every channel exists before the server listens, so a client
    that connects at once gets them all in its first ``advertise``."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *,
                 topics: Mapping[str, tuple[str, str]], name: str = SERVER_NAME,
                 reference: Reference | None = None) -> None:
        import foxglove

        check_port_number(port)
        self.context = foxglove.Context()
        self.channels: dict[str, Any] = {}
        self.forwarded: dict[str, int] = {}
        for topic, (type_name, definition) in topics.items():
            schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=definition.encode("utf-8"))
            self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                                    context=self.context)
            self.forwarded[topic] = 0
        self._reference: Any = None
        self._reference_bytes = b""
        if reference is not None:
            self._reference = foxglove.Channel(REFERENCE_TOPIC, schema=REFERENCE_SCHEMA,
                                               message_encoding="json", context=self.context)
            self._reference_bytes = json.dumps(reference.message()).encode()
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, context=self.context,
                capabilities=[foxglove.Capability.Time], message_backlog_size=BACKLOG,
            )
        except RuntimeError as exc:
            reason = str(exc).removeprefix("FoxgloveError: ")
            raise ViewError(f"cannot serve the Foxglove view on {host}:{port}: {reason}") from None
        self.host = host
        self._newest = -1  # [ns] the newest sim time logged
        self._time_sent = -1  # [ns] the last time broadcast
        self._reference_sent = -1  # [ns] the time of the last reference message

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def subscribed(self, topic: str) -> bool:
        """Whether a client listens on ``topic`` (nothing to do for it otherwise)."""
        channel = self.channels.get(topic)
        return channel is not None and channel.has_sinks()

    def any_subscribed(self) -> bool:
        return any(channel.has_sinks() for channel in self.channels.values())

    def log(self, topic: str, data: bytes, log_ns: int) -> None:
        """Forward one CDR message at sim time ``log_ns``; with a /plant/state, the reference
        lines at the same time, every ``REFERENCE_PERIOD_NS`` of it. The server's clock is moved by
        ``sync_time``. Topics may interleave a little out of time order (the view node forwards a
        poll's messages topic by topic); a time ``REWIND_NS`` before the newest starts over."""
        self.channels[topic].log(data, log_time=log_ns)
        self.forwarded[topic] += 1
        if log_ns < self._newest - REWIND_NS:
            self._newest = self._time_sent = self._reference_sent = -1
        self._newest = max(self._newest, log_ns)
        if (topic == PLANT_STATE and self._reference is not None
                and (self._reference_sent < 0 or abs(log_ns - self._reference_sent) >= REFERENCE_PERIOD_NS)):
            self._reference.log(self._reference_bytes, log_time=log_ns)
            self._reference_sent = log_ns

    def sync_time(self, min_step_ns: int = 0) -> None:
        """Broadcast the newest sim time logged if it moved ``min_step_ns`` or more since the last
        broadcast (0: if it moved at all)."""
        if self._newest >= 0 and self._newest != self._time_sent and (
                self._time_sent < 0 or self._newest - self._time_sent >= min_step_ns):
            self.server.broadcast_time(self._newest)
            self._time_sent = self._newest

    def counts_text(self) -> str:
        return ", ".join(f"{topic}={count}" for topic, count in sorted(self.forwarded.items()))

    def close(self) -> None:
        self.server.stop()


# ---------------------------------------------------------------------------------------------
# The layout (docs/foxglove/rig_layout.json is this, written by `rig view --write-layout`)

def rig_layout() -> Any:
    """The Foxglove layout with the paper's panels, built with ``foxglove.layouts``."""
    import foxglove.layouts as fl

    state, ref = PLANT_STATE, REFERENCE_TOPIC

    def series(path: str, label: str, color: str, **extra: Any) -> Any:
        return fl.PlotSeries(value=path, label=label, color=color, timestamp_method="receiveTime", **extra)

    def plot(title: str, y_label: str, paths: list[Any], **extra: Any) -> Any:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=paths, y_axis_label=y_label, show_legend=True, legend_display="floating",
            is_synced=True, time_window_mode="automatic", **extra))

    def limit(path: str, label: str, **extra: Any) -> Any:
        return series(path, label, "#555555", line_style="dotted", line_size=1.0, **extra)

    panels = [
        plot("Body acceleration x2'", "m/s^2", [series(f"{state}.body_acceleration", "x2'", "#1f77b4")]),
        plot("Suspension travel x1 - x3 (limits +-8 cm)", "m", [
            series(f"{state}.suspension_travel", "x1 - x3", "#d62728"),
            limit(f"{ref}.travel_limit", "+limit"), limit(f"{ref}.travel_limit_low", "-limit")]),
        plot("Wheel travel x3 and road r", "m", [
            series(f"{state}.wheel_position", "x3", "#2ca02c"),
            series(f"{state}.road_height", "road r", "#7f7f7f")]),
        plot("theta_hat against theta*", "N/m^3", [
            series(f"{CONTROLLER_STATUS}.theta_hat", "theta_hat", "#9467bd"),
            limit(f"{ref}.theta_true", "theta* (true)")]),
        plot("Valve command u and spool x6 (stop)", "V", [
            series(f"{CONTROLLER_COMMAND}.voltage", "u [V]", "#ff7f0e", line_interpolation="step"),
            series(f"{state}.spool_position", "x6 [m]", "#17becf", y_axis_id="spool"),
            limit(f"{ref}.spool_limit", "+stop [m]", y_axis_id="spool"),
            limit(f"{ref}.spool_limit_low", "-stop [m]", y_axis_id="spool")],
            secondary_axes=[fl.PlotSecondaryAxis(id="spool", label="m")]),
        plot("Rig timing: late commands and command latency", "steps", [
            series(f"{PLANT_TIMING}.late_commands", "late commands", "#d62728", line_interpolation="step"),
            series(f"{PLANT_TIMING}.command_latency", "latency [s]", "#1f77b4", y_axis_id="latency")],
            secondary_axes=[fl.PlotSecondaryAxis(id="latency", label="s")]),
    ]
    rows = [fl.SplitContainer(direction="row", items=[fl.SplitItem(content=a, proportion=1),
                                                      fl.SplitItem(content=b, proportion=1)])
            for a, b in zip(panels[0::2], panels[1::2])]
    grid = fl.SplitContainer(direction="column", items=[fl.SplitItem(content=r, proportion=1) for r in rows])
    verdict = fl.RawMessagesPanel(title="Run verdict", config=fl.RawMessagesConfig(topic_path=RUN_VERDICT))
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(content=grid, proportion=4), fl.SplitItem(content=verdict, proportion=1)]))


def layout_json() -> str:
    """The layout as committed: indented, keys in the SDK's order, one trailing newline."""
    return json.dumps(json.loads(rig_layout().to_json()), indent=2) + "\n"
