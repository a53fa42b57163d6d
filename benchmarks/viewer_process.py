"""The benchmark's viewer: a process of its own, as a Foxglove app would be, driven over stdin.

    c PORT   connect to ws://127.0.0.1:PORT (retrying until it listens) and subscribe to the
             layout's topics; answers "connecting"
    w        wait until subscribed (10 s at most); answers "subscribed" or "failed"
    d        disconnect; answers "closed {topic: messages received}" (JSON)
    q        quit; answers "cpu SECONDS" (this process's CPU time)

It uses the tests' protocol client (tests/helpers/foxglove_client.py), which keeps every frame.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "helpers"))

from foxglove_client import FoxgloveClient  # noqa: E402

WATCHED = ["/plant/state", "/plant/timing", "/controller/command", "/controller/status", "/rig/verdict",
           "/view/reference"]


def main() -> int:
    client: FoxgloveClient | None = None
    for line in sys.stdin:
        command = line.split()
        if not command:
            continue
        if command[0] == "c":
            client = FoxgloveClient(int(command[1]), WATCHED)
            client.__enter__()
            answer = "connecting"
        elif command[0] == "w":
            answer = "subscribed" if client is not None and client.wait_subscribed(10.0) else "failed"
        elif command[0] == "d":
            counts: dict[str, int] = {}
            if client is not None:
                client.close()
                counts = {topic: len(m) for topic, m in client.received.messages.items()}
                client = None
            answer = "closed " + json.dumps(counts)
        elif command[0] == "q":
            print(f"cpu {time.process_time():.3f}", flush=True)
            return 0
        else:
            answer = f"unknown command {command[0]!r}"
        print(answer, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
