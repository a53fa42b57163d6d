"""clock_settle.settle: the realtime clock starts only after the start-up traffic went quiet."""

from __future__ import annotations

from rig_runtime.clock_settle import settle


class FakeLoop:
    """A clock and a spin that delivers messages at given times (what the plant's wait set does)."""

    def __init__(self, arrivals_at: list[float]) -> None:
        self.now = 0.0
        self.pending = sorted(arrivals_at)
        self.handled = 0
        self.spins: list[float] = []

    def clock(self) -> float:
        return self.now

    def spin(self, timeout: float) -> None:
        assert timeout > 0.0, "settle must never spin without waiting"
        self.spins.append(timeout)
        if self.pending and self.pending[0] <= self.now + timeout:
            self.now = max(self.now, self.pending.pop(0))  # one message taken, at its arrival
            self.handled += 1
        else:
            self.now += timeout

    def count(self) -> int:
        return self.handled


def test_it_waits_until_nothing_arrived_for_the_quiet_time():
    # a burst of 100 messages, 0.2 ms apart (the road's first lookahead block)
    burst = [0.001 + 0.0002 * i for i in range(100)]
    loop = FakeLoop(burst)
    result = settle(loop.spin, loop.count, quiet=0.02, longest=1.0, clock=loop.clock)
    assert result.quiet
    assert result.arrivals == 100 and loop.handled == 100  # every message taken, none left
    assert abs(result.waited - (burst[-1] + 0.02)) < 1e-9  # quiet measured from the last arrival
    assert loop.now == result.waited


def test_it_gives_up_after_the_longest_wait_when_traffic_never_stops():
    loop = FakeLoop([0.005 * i for i in range(1, 1000)])  # a message every 5 ms, for 5 s
    result = settle(loop.spin, loop.count, quiet=0.02, longest=0.3, clock=loop.clock)
    assert not result.quiet
    assert 0.3 <= result.waited < 0.3 + 0.005
    assert result.arrivals == loop.handled > 0


def test_quiet_from_the_start_waits_the_quiet_time_once():
    loop = FakeLoop([])
    result = settle(loop.spin, loop.count, quiet=0.02, longest=1.0, clock=loop.clock)
    assert result.quiet and result.arrivals == 0
    assert abs(result.waited - 0.02) < 1e-12


def test_zero_starts_at_once_without_spinning():
    loop = FakeLoop([0.001])
    result = settle(loop.spin, loop.count, quiet=0.0, longest=1.0, clock=loop.clock)
    assert result.quiet and result.waited == 0.0
    assert loop.spins == [] and loop.handled == 0
