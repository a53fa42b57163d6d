"""Which road samples the road node sends when it hears where the plant is.

The road does not depend on the plant, so the node sends its samples ahead of the plant's step,
in blocks: the plant has its road before it asks, and takes a block per wake-up. How far ahead
depends on how often the node hears the plant's step: between two states it hears the plant
may advance ``gap`` steps (1 for a node that hears every state, timing ``on_state``; following
the plant's sampled state copy, the first state of each 10 ms of sim time, timing ``sampled``:
10 at 1 kHz, 100 at 10 kHz). After hearing step k the node therefore keeps at least
``gap - 1 + ceil(lookahead / 2)`` samples ahead of k, and refills up to ``k + gap - 1 +
lookahead`` when fewer are left: whenever the node wakes, the plant still has half a lookahead of
samples beyond the next state the node will hear, as much slack for the node's wake-up as it had
when it heard every state.

Pure: no rclpy; ``road_node`` publishes what ``heard`` returns.
"""

from __future__ import annotations

import math


def steps_between(rate_hz: float, period_ns: int) -> int:
    """The most steps at ``rate_hz`` between the first states of two consecutive cells of a
    ``period_ns`` sim-time grid (the sampled copy's): the cell length in steps, rounded up where
    it is not a whole number (its cells then hold either count); 1 where every step is a cell's
    first."""
    per_cell = period_ns * 1e-9 * rate_hz
    whole = round(per_cell)
    if whole >= 1 and abs(per_cell - whole) < 1e-9 * per_cell:
        return int(whole)
    return max(1, math.ceil(per_cell))


class RoadLookahead:
    """The refill rule: ``heard(k)`` is the range of steps to send on hearing that the plant is at k.

    ``last_sample`` is the last step of the run's table: refills stop there unless a state asks
    for a step beyond it (then exactly that step). A step lower than the last one heard is a
    plant that started again: everything from there is sent anew.
    """

    def __init__(self, lookahead: int, gap: int = 1, last_sample: int = 0) -> None:
        """``lookahead`` [samples] >= 0, ``gap`` [steps] >= 1 between two states heard."""
        if lookahead < 0 or gap < 1:
            raise ValueError(f"lookahead must be >= 0 and gap >= 1, got {lookahead} and {gap}")
        self.lookahead = lookahead
        self.gap = gap
        self.last_sample = last_sample
        self.sent_up_to = -1  # every step up to this one has been sent
        self._last_heard = -1

    @property
    def low_water(self) -> int:
        """Fewer samples than this ahead of the step heard start a refill."""
        return self.gap - 1 + (self.lookahead + 1) // 2

    def heard(self, k: int) -> range:
        """The steps to send now (empty while enough are ahead)."""
        if k < self._last_heard:
            self.sent_up_to = -1  # the plant started again
        self._last_heard = k
        if self.sent_up_to - k >= self.low_water:
            return range(0)
        last = min(k + self.gap - 1 + self.lookahead, max(k, self.last_sample))
        first = max(k, self.sent_up_to + 1)
        self.sent_up_to = max(self.sent_up_to, last)
        return range(first, last + 1)
