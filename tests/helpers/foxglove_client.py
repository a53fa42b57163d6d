"""A small Foxglove WebSocket protocol client for the view tests (the SDK has a server, no client).

Speaks the protocol as the Foxglove app does (https://github.com/foxglove/ws-protocol, subprotocol
``foxglove.sdk.v1``, the SDK server's): reads ``serverInfo`` and ``advertise``, subscribes to the
topics asked for as soon as they are advertised, and collects the binary message frames (opcode
1: subscription id u32, log time u64, payload) per topic. Runs in a thread of its own, so a test
can start it before the rig and read what it received afterwards. Messages are decoded with
``mcap-ros2-support`` from the schema the server advertised, never with the rig's own code.
"""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import websockets
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01
TIME = 0x02
CLOSE_TIMEOUT = 1.0  # [s] for the server to answer our close frame; websockets waits 10 s by default
STOP_POLL = 0.05  # [s] how soon close() is acted on


@dataclass
class Received:
    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # topic -> advertised channel
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)  # topic -> (log ns, CDR)
    times: list[int] = field(default_factory=list)  # the server's time broadcasts [ns]
    subscribed_at: float | None = None  # monotonic time of the last subscribe sent
    connected: bool = False
    error: str = ""

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        """(log time, message) of ``topic``, decoded with the advertised ros2msg schema."""
        channel = self.channels[topic]
        assert channel["schemaEncoding"] == "ros2msg" and channel["encoding"] == "cdr", channel
        schema = Schema(id=channel["id"], name=channel["schemaName"], encoding="ros2msg",
                        data=channel["schema"].encode())
        decoder = DecoderFactory().decoder_for("cdr", schema)
        assert decoder is not None
        return [(t, decoder(data)) for t, data in self.messages.get(topic, [])]


class FoxgloveClient:
    """``with FoxgloveClient(port, topics) as client: ...``; ``client.received`` afterwards."""

    def __init__(self, port: int, topics: list[str], host: str = "127.0.0.1", connect_timeout: float = 60.0):
        self.url = f"ws://{host}:{port}"
        self.topics = list(topics)
        self.connect_timeout = connect_timeout
        self.received = Received()
        self._subscribed: dict[str, int] = {}  # topic -> subscription id
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)

    def __enter__(self) -> FoxgloveClient:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def wait_subscribed(self, timeout: float) -> bool:
        """True once every topic was advertised and subscribed to."""
        give_up = time.monotonic() + timeout
        while time.monotonic() < give_up and not self._stop.is_set():
            if self.received.subscribed_at is not None and set(self.topics) <= set(self._subscribed):
                return True
            time.sleep(0.02)
        return False

    def wait_for(self, topic: str, count: int, timeout: float) -> bool:
        give_up = time.monotonic() + timeout
        while time.monotonic() < give_up:
            if len(self.received.messages.get(topic, [])) >= count:
                return True
            time.sleep(0.02)
        return False

    async def _connect(self) -> Any:
        give_up = time.monotonic() + self.connect_timeout
        while True:  # the server starts with the rig: try until it listens
            try:
                return await websockets.connect(self.url, subprotocols=[SUBPROTOCOL], max_size=None,
                                              close_timeout=CLOSE_TIMEOUT)
            except OSError:
                if time.monotonic() > give_up or self._stop.is_set():
                    raise
                await asyncio.sleep(0.02)

    async def _main(self) -> None:
        r = self.received
        by_subscription: dict[int, str] = {}
        try:
            ws = await self._connect()
        except OSError as exc:
            r.error = f"could not connect to {self.url}: {exc}"
            return
        r.connected = True
        assert ws.subprotocol == SUBPROTOCOL, ws.subprotocol

        async def close_when_stopped() -> None:
            while not self._stop.is_set():
                await asyncio.sleep(STOP_POLL)
            await ws.close()

        # one task for the stop, not a timeout per frame: a timeout per frame costs this process
        # more than the frame, and the benchmark runs the client beside the rig (bench_view)
        closer = asyncio.create_task(close_when_stopped())
        async with ws:
            try:
                async for frame in ws:
                    await self._take(ws, frame, by_subscription)
            except websockets.ConnectionClosed:
                pass
        closer.cancel()

    async def _take(self, ws: Any, frame: str | bytes, by_subscription: dict[int, str]) -> None:
        r = self.received
        if isinstance(frame, str):
            message = json.loads(frame)
            if message["op"] == "serverInfo":
                r.server_info = message
            elif message["op"] == "advertise":
                wanted = []
                for channel in message["channels"]:
                    r.channels[channel["topic"]] = channel
                    if channel["topic"] in self.topics and channel["topic"] not in self._subscribed:
                        sub_id = len(by_subscription) + 1
                        by_subscription[sub_id] = channel["topic"]
                        self._subscribed[channel["topic"]] = sub_id
                        wanted.append({"id": sub_id, "channelId": channel["id"]})
                if wanted:
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
                    r.subscribed_at = time.monotonic()
            return
        opcode = frame[0]
        if opcode == MESSAGE_DATA:
            sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
            topic = by_subscription[sub_id]
            r.messages.setdefault(topic, []).append((log_time, bytes(frame[13:])))
        elif opcode == TIME:
            r.times.append(struct.unpack_from("<Q", frame, 1)[0])
