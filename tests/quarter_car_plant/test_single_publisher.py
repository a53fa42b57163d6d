"""One publisher per plant input: a second one cuts the input off, counts what it refused, and the
verdict says so."""

from __future__ import annotations

from quarter_car_plant.single_publisher import SinglePublisher
from quarter_car_plant.verdict import RunCounters, VerdictCriteria, judge


def test_one_publisher_at_the_start_is_the_run_s_and_its_messages_pass() -> None:
    source = SinglePublisher("/controller/command")
    assert source.start(["/controller_node"]) == ""
    assert all(source.admit(1, step) for step in range(5))
    assert not source.cut_off and source.refused == 0 and source.reason == ""


def test_two_publishers_at_the_start_are_refused_with_their_names() -> None:
    reason = SinglePublisher("/road").start(["/road_node", "/player"])
    assert "2 publishers on /road at the start" in reason and "/player" in reason


def test_a_second_publisher_cuts_the_input_off_for_good_and_every_later_message_is_refused() -> None:
    source = SinglePublisher("/controller/command")
    source.start(["/controller_node"])
    assert source.admit(1, 10)
    # its first message finds two publishers in the graph: refused, and the input cut off
    assert not source.admit(2, 11, ["/controller_node", "_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_"])
    assert source.cut_off and source.cut_off_at == 11
    assert "a node not yet named" in source.reason
    # the intruder leaves: the input stays cut off (which publisher was which is not known)
    assert not source.admit(1, 12) and not source.admit(1, 13)
    assert source.refused == 3
    source.name_newcomers(["/controller_node", "/evil"])
    assert "new: /evil" in source.reason and "from step 11" in source.reason


def test_a_publisher_seen_only_in_the_graph_cuts_the_input_off_too() -> None:
    source = SinglePublisher("/road")
    source.start(["/road_node"])
    assert not source.observe_graph(1, 5)
    assert source.observe_graph(2, 6, ["/road_node", "/intruder"])
    assert not source.observe_graph(3, 7)  # latched once
    assert source.cut_off_at == 6 and "/intruder" in source.reason


def test_the_verdict_is_invalid_with_the_reason_and_status_foreign_traffic() -> None:
    counters = RunCounters(steps=100, expected_steps=100,
                           foreign_publishers=("foreign traffic: a second publisher on /road from step 6",))
    verdict = judge(counters, VerdictCriteria())
    assert not verdict.valid and verdict.status == "foreign_traffic"
    assert verdict.reasons == ("foreign traffic: a second publisher on /road from step 6",)
    assert judge(RunCounters(steps=100, expected_steps=100), VerdictCriteria()).valid


def test_without_a_publisher_at_the_start_the_first_one_is_the_run_s_and_a_second_is_not() -> None:
    source = SinglePublisher("/road")
    assert source.start([]) == ""
    assert source.admit(1, 0, ["/road_node"])
    assert source.publishers == ("/road_node",)
    assert not source.admit(2, 1, ["/road_node", "/player"]) and source.cut_off
