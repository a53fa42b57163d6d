"""rig_runtime.reader_sampling: every step for an ordinary reader, a sim-time grid for samplers only."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

from rig_runtime.reader_sampling import (
    SAMPLED_READER_SUFFIX,
    STATUS_SAMPLED_PERIOD_NS,
    GridCell,
    ReaderSampling,
    SampledCopy,
    grid_cell,
)


@dataclass
class FakeGraph:
    """A node and a publisher as far as the sampling asks them (rclpy duck types)."""

    readers: list[str] = field(default_factory=list)  # node names of the readers the graph lists
    matched: int = 0  # what the publisher's subscription count says
    lookups: int = 0
    topic_name: str = "/plant/timing"

    def get_subscription_count(self) -> int:
        return self.matched

    def get_subscriptions_info_by_topic(self, topic: str) -> list[SimpleNamespace]:
        assert topic == self.topic_name
        self.lookups += 1
        return [SimpleNamespace(node_name=n) for n in self.readers]


def stamp(step: int, rate_hz: float = 1000.0) -> SimpleNamespace:
    ns = round(step * 1e9 / rate_hz)
    return SimpleNamespace(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def sent(sampling: ReaderSampling, steps: range) -> list[int]:
    return [k for k in steps if sampling.wanted(stamp(k))]


def test_nothing_goes_out_without_readers_and_every_step_to_a_recorder() -> None:
    graph = FakeGraph()
    sampling = ReaderSampling(graph, graph)
    assert not sampling.has_readers() and sent(sampling, range(5)) == []
    graph.readers, graph.matched = ["recorder"], 1
    assert sent(sampling, range(30)) == list(range(30))
    assert graph.lookups == 1  # looked up once, when the count changed


def test_samplers_alone_get_the_first_step_of_each_grid_cell() -> None:
    graph = FakeGraph(readers=[f"view_node{SAMPLED_READER_SUFFIX}"], matched=1)
    sampling = ReaderSampling(graph, graph)
    per_cell = STATUS_SAMPLED_PERIOD_NS // 1_000_000  # steps of 1 ms in a cell: 50
    assert sent(sampling, range(3 * per_cell + 5)) == [0, per_cell, 2 * per_cell, 3 * per_cell]
    # a recorder joins: every step again
    graph.readers.append("recorder")
    graph.matched = 2
    assert sent(sampling, range(200, 205)) == list(range(200, 205))


def test_a_reader_the_graph_does_not_list_yet_gets_every_step_until_it_does() -> None:
    graph = FakeGraph(readers=[f"view_node{SAMPLED_READER_SUFFIX}"], matched=2)  # one unlisted
    sampling = ReaderSampling(graph, graph)
    assert sent(sampling, range(3)) == [0, 1, 2] and graph.lookups == 3  # and asks again each step
    graph.readers.append(f"other{SAMPLED_READER_SUFFIX}")
    assert sent(sampling, range(10, 125)) == [10, 50, 100]


@dataclass
class FakePublisher:
    """A publisher as far as ``SampledCopy`` uses it: its reader count and what it published."""

    matched: int = 0
    published: list[int] = field(default_factory=list)
    counted: int = 0

    def get_subscription_count(self) -> int:
        self.counted += 1
        return self.matched

    def publish(self, msg: SimpleNamespace) -> None:
        self.published.append(msg.step)


def message(step: int, rate_hz: float = 1000.0) -> SimpleNamespace:
    return SimpleNamespace(step=step, header=SimpleNamespace(stamp=stamp(step, rate_hz)))


def test_a_sampled_copy_sends_the_first_message_of_each_cell_and_only_while_read() -> None:
    publisher = FakePublisher()
    copy = SampledCopy(publisher)
    for k in range(25):
        copy.offer(message(k))
    assert publisher.published == [] and publisher.counted == 3  # asked once a cell, not each step
    publisher.matched = 1  # a view subscribes mid-cell: from the next cell on
    for k in (25, 25, 26, 30, 30, 31, 45, 50, 50):  # re-sent states repeat a step
        copy.offer(message(k))
    assert publisher.published == [30, 45, 50]  # the first message seen in each cell
    # at 10 kHz a cell is 100 steps; whoever reads it (a recorder too) gets the grid only
    fast = FakePublisher(matched=1)
    copy = SampledCopy(fast)
    for k in range(350):
        copy.offer(message(k, 10_000.0))
    assert fast.published == [0, 100, 200, 300]


def test_grid_cells_follow_the_sim_time_stamp() -> None:
    assert [grid_cell(stamp(k)) for k in (0, 9, 10, 999, 1000, 1010)] == [0, 0, 1, 99, 100, 101]
    first = GridCell()
    assert [first.first(stamp(k)) for k in (0, 0, 5, 10, 10, 31)] == [True, False, False, True, False, True]
    assert [grid_cell(stamp(k), STATUS_SAMPLED_PERIOD_NS) for k in (0, 49, 50, 999)] == [0, 0, 1, 19]
    status = GridCell(STATUS_SAMPLED_PERIOD_NS)
    assert [k for k in range(120) if status.first(stamp(k))] == [0, 50, 100]
