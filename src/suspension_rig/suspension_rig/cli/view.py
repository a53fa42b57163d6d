"""`rig view`: a recorded run served to Foxglove the way the live view serves a running rig.

    rig view bags/paper_case1_nominal/ii                 ws://127.0.0.1:8765, at the original rate
    rig view BAG --rate 0.25 --port 8766 --loop          a quarter of real time, again and again
    rig view --write-layout docs/foxglove/rig_layout.json   the layout with the paper's panels

Every topic of the bag is advertised with the schema text stored in the bag (the recorder wrote
it with ``bag_format.message_definition``, the function the live view uses) and its messages are
sent as the bag holds them (CDR bytes, log time = the sim time of the sample), paced to the bag's
timeline divided by ``--rate`` and decimated like the live view (``--max-rate-hz``). Playback
starts when a viewer has subscribed (``--no-wait``: at once) and the command ends after the last
message (``--loop``: from the start again, until Ctrl-C). The panels' reference lines (travel
limits, spool stop, theta*) come from the bag's custom_data, else the nominal plant.
Open the layout in Foxglove: docs/live_view.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from rig_runtime.rig_topics import CONTROLLER_STATUS, PLANT_TIMING
from suspension_rig.cli.value_types import non_negative, positive
from suspension_rig.errors import RigError

SUBSCRIBE_GRACE = 0.5  # [s] after the first subscription: a viewer subscribes to its panels' topics in turn
LINGER = 0.5  # [s] after the last message, for the server to send what it queued


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a TCP port number, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be in 0..65535 (0: any free port), got {value}")
    return value


def write_layout(path: Path) -> Path:
    from suspension_view.live_view import layout_json

    if path.is_dir() or not path.parent.is_dir():
        raise RigError(f"--write-layout {path}: not a file in an existing directory")
    path.write_text(layout_json())
    return path


def serve_bag(bag: Path, *, host: str, port: int, rate: float, max_rate_hz: float, status_rate_hz: float,
              wait: bool, loop: bool, say: Any) -> dict[str, int]:
    """Serve ``bag`` until its end (or forever with ``loop``); returns the messages sent per topic."""
    from suspension_bags.definitions import SCHEMA_ENCODING
    from suspension_bags.errors import BagFormatError
    from suspension_bags.metadata import SERIALIZATION_FORMAT
    from suspension_bags.reader import BagReader
    from suspension_view.live_view import Reference, SimTimeGrid, ViewError, ViewServer

    try:
        reader = BagReader(bag)
    except BagFormatError as exc:
        raise RigError(str(exc)) from None
    with reader:
        topics = {name: t for name, t in reader.topics.items()
                  if t.definition and t.info.serialization_format == SERIALIZATION_FORMAT}
        if not topics or not reader.message_count:
            raise RigError(f"bag {reader.bag_dir} has no {SCHEMA_ENCODING}/{SERIALIZATION_FORMAT} messages "
                           "to serve")
        schemas = {name: (topic.info.type, topic.definition) for name, topic in sorted(topics.items())}
        try:
            reference = Reference.from_facts(reader.custom_data)
            server = ViewServer(host, port, topics=schemas, reference=reference)
        except ViewError as exc:
            raise RigError(str(exc)) from None
        try:
            say(f"serving {reader.bag_dir} ({reader.message_count} messages, {reader.duration / 1e9:.3f} s) "
                f"on {server.url} at rate {rate:g}: open it in Foxglove with docs/foxglove/rig_layout.json"
                + ("; playback starts when a viewer subscribes" if wait else ""))
            if wait:
                while not server.any_subscribed():
                    time.sleep(0.02)
                time.sleep(SUBSCRIBE_GRACE)
            while True:
                _play(reader, server, list(topics), rate, SimTimeGrid(max_rate_hz, status_rate_hz))
                time.sleep(LINGER)
                if not loop:
                    break
                say("from the start again (--loop)")
            say(f"sent {server.counts_text()}")
            return dict(server.forwarded)
        except BagFormatError as exc:
            raise RigError(str(exc)) from None
        finally:
            server.close()


def _play(reader: Any, server: Any, topics: list[str], rate: float, grid: Any) -> None:
    from suspension_view.live_view import TIME_PERIOD_NS

    started = time.monotonic()
    first = None
    for message in reader.messages(topics):
        if first is None:
            first = message.log_time
        due = started + (message.log_time - first) / 1e9 / rate
        ahead = due - time.monotonic()
        if ahead > 0.001:  # behind the timeline: send at once, the pace catches up by itself
            time.sleep(ahead)
        if grid.admit(message.topic, message.log_time):
            server.log(message.topic, message.data, message.log_time)
            server.sync_time(TIME_PERIOD_NS)
    server.sync_time()  # the bag's last time


def cmd_view(args: argparse.Namespace) -> int:
    if args.write_layout:
        path = write_layout(Path(args.write_layout))
        print(f"wrote {path}")
        if not args.bag:
            return 0
    if not args.bag:
        raise RigError("give a bag to serve (rig view BAG) or --write-layout FILE")
    serve_bag(Path(args.bag), host=args.host, port=args.port, rate=args.rate, max_rate_hz=args.max_rate_hz,
              status_rate_hz=args.status_rate_hz,
              wait=not args.no_wait, loop=args.loop,
              say=lambda message: print(f"rig view: {message}", file=sys.stderr, flush=True))
    return 0


def register(subparsers: Any) -> None:
    from suspension_view.live_view import (
        DEFAULT_HOST,
        DEFAULT_MAX_RATE_HZ,
        DEFAULT_PORT,
        DEFAULT_STATUS_RATE_HZ,
    )

    p = subparsers.add_parser(
        "view", help="serve a recorded bag to Foxglove at its original rate (the live view's panels)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("bag", nargs="?", metavar="BAG", help="bag directory or .mcap file")
    p.add_argument("--rate", type=positive, default=1.0, metavar="R",
                   help="playback speed: 1 = the bag's own timeline (default), 0.5 = half as fast")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to listen on (default {DEFAULT_HOST}: this machine only)")
    p.add_argument("--port", type=_port, default=DEFAULT_PORT, help=f"TCP port (default {DEFAULT_PORT})")
    p.add_argument("--max-rate-hz", type=non_negative, default=DEFAULT_MAX_RATE_HZ, metavar="HZ",
                   help=f"decimation: at most this many messages per topic and second of the bag's time "
                        f"(default {DEFAULT_MAX_RATE_HZ:g}; 0: every message)")
    p.add_argument("--status-rate-hz", type=non_negative, default=DEFAULT_STATUS_RATE_HZ, metavar="HZ",
                   help=f"the same for {PLANT_TIMING} and {CONTROLLER_STATUS} "
                        f"(default {DEFAULT_STATUS_RATE_HZ:g})")
    p.add_argument("--no-wait", action="store_true", help="start at once, not when a viewer subscribes")
    p.add_argument("--loop", action="store_true", help="play the bag again and again until Ctrl-C")
    p.add_argument("--write-layout", metavar="FILE", help="write the Foxglove layout (JSON) to FILE")
    p.set_defaults(func=cmd_view)
