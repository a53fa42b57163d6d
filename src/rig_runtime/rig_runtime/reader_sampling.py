"""Per-step topics published on a sim-time grid while every reader only samples them.

A reader in a node whose name ends with ``SAMPLED_READER_SUFFIX`` (the live view's taps) asks for
the first message of each ``STATUS_SAMPLED_PERIOD_NS`` cell of sim time, not every step. While
every reader of a topic is such a sampler, its publisher sends only those grid steps (at 1 kHz
every 50th); one reader that is not (a recorder, ``ros2 topic echo``) gets every step, as without
the rule. The plant (``/plant/timing``) and the controller (``/controller/status``) publish by it
(``ReaderSampling``); the view names its node by it. The sampled copies of /plant/state and
/controller/command (``rig_topics.SAMPLED_COPIES``, ``SampledCopy``) are published on a finer
grid, ``SAMPLED_PERIOD_NS``, whoever reads them. ``GridCell`` is a grid.
Pure: the node and publisher are duck-typed rclpy objects.
"""

from __future__ import annotations

from typing import Any

SAMPLED_READER_SUFFIX = "_sampled"
SAMPLED_PERIOD_NS = 10_000_000  # [ns of sim time]: 100 Hz, the sampled copies of the loop's topics
# The status topics carry counters, a latency sample and theta_hat: the view shows them at 20 Hz
# (live_view.DEFAULT_STATUS_RATE_HZ), so a finer sample would be published only to be dropped.
STATUS_SAMPLED_PERIOD_NS = 50_000_000  # [ns of sim time]: 20 Hz, /plant/timing and /controller/status


def grid_cell(stamp: Any, period_ns: int = SAMPLED_PERIOD_NS) -> int:
    """The cell of a sampling grid a ``builtin_interfaces/Time`` stamp (sim time) falls in."""
    return (stamp.sec * 1_000_000_000 + stamp.nanosec) // period_ns


class GridCell:
    """``first(stamp)``: whether ``stamp`` is the first of its grid cell seen here (stamps rise;
    a repeated stamp, a re-sent state's, is not)."""

    def __init__(self, period_ns: int = SAMPLED_PERIOD_NS) -> None:
        self._period_ns = period_ns
        self._cell = -1

    def first(self, stamp: Any) -> bool:
        cell = grid_cell(stamp, self._period_ns)
        if cell == self._cell:
            return False
        self._cell = cell
        return True


class ReaderSampling:
    """Whether a publisher's message of a step goes out (``wanted``), by the readers it has."""

    def __init__(self, node: Any, publisher: Any) -> None:
        self._node = node
        self._publisher = publisher
        self._readers = 0  # readers at the last census
        self._every_step = False  # ... and whether one of them wants every step
        self._grid = GridCell(STATUS_SAMPLED_PERIOD_NS)

    def has_readers(self) -> bool:
        return bool(self._publisher.get_subscription_count())

    def wanted(self, stamp: Any) -> bool:
        """The message stamped ``stamp`` (sim time) goes out: every step for an ordinary reader,
        only the grid steps while every reader is a sampler, nothing for none. Node names are
        looked up only when the number of readers changes (a look-up costs more than a publish)."""
        count = self._publisher.get_subscription_count()
        if not count:
            return False
        if count != self._readers:
            readers = self._node.get_subscriptions_info_by_topic(self._publisher.topic_name)
            # the graph cache may list a matched reader a moment late: until it lists them all,
            # every step (a recorder's bag must not miss one) and look again at the next step
            self._readers = count if len(readers) >= count else 0
            self._every_step = len(readers) < count or any(
                not info.node_name.endswith(SAMPLED_READER_SUFFIX) for info in readers)
        return self._every_step or self._grid.first(stamp)


class SampledCopy:
    """A per-step topic's sampled copy (``rig_topics.SAMPLED_COPIES``): ``offer`` each step's
    message; the first of each grid cell goes out on ``publisher``, and only while it has a reader
    (the count is asked once a cell, not every step)."""

    def __init__(self, publisher: Any) -> None:
        self.publisher = publisher
        self._grid = GridCell()

    def offer(self, msg: Any) -> None:
        if self._grid.first(msg.header.stamp) and self.publisher.get_subscription_count():
            self.publisher.publish(msg)
