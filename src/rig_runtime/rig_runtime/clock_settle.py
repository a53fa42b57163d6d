"""Start a realtime clock only once the start-up traffic has settled (no rclpy).

Right after a realtime plant's step-0 handshake the loop is not yet in its steady state: the road
node answers state 0 with its whole lookahead block (100 samples, one message each, arriving over
about 20 ms at 4-5 a period on a 2-core machine) and the first publications of every writer are
still being acknowledged. A clock started at that instant makes the first periods compete with
that burst: measured with the hop stamps, the first 20 steps had every hop slower (the state and
command hops 450-1000 us against 250-350 us later) and one or more late commands in most runs, a
stall of the burst once (50 ms without a road sample or command: 50 late steps in the deadline
trip's first window of 100). Simulated time does not move meanwhile (the plant integrates nothing
until its clock starts), so waiting costs wall time only, before the run's first period.

``settle`` spins until no message has arrived for ``quiet`` seconds, at most ``longest``: the
messages it takes are handled by their callbacks as they would be in the loop (the road samples
are kept for their steps), so nothing is lost.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

CLOCK_SETTLE_LIMIT = 1.0  # [s] the longest wait for the start-up traffic to go quiet


@dataclass(frozen=True)
class Settled:
    """What ``settle`` waited: ``waited`` [s], ``arrivals`` taken meanwhile, ``quiet`` reached."""

    waited: float
    arrivals: int
    quiet: bool


def settle(spin: Callable[[float], None], arrivals: Callable[[], int], quiet: float,
           longest: float = CLOCK_SETTLE_LIMIT, clock: Callable[[], float] = time.perf_counter) -> Settled:
    """Call ``spin(timeout)`` (take and handle at most the messages that arrive within ``timeout``
    seconds) until ``arrivals()`` (a count of the messages handled so far) has not changed for
    ``quiet`` seconds, or ``longest`` seconds have passed. ``quiet`` <= 0: return at once."""
    start = clock()
    first = last_count = arrivals()
    if quiet <= 0.0:
        return Settled(0.0, 0, True)
    give_up = start + max(longest, quiet)
    quiet_since = start
    while True:
        now = clock()
        count = arrivals()
        if count != last_count:
            last_count, quiet_since = count, now
        if now - quiet_since >= quiet:
            return Settled(now - start, count - first, True)
        if now >= give_up:
            return Settled(now - start, count - first, False)
        spin(min(quiet_since + quiet, give_up) - now)
