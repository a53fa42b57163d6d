"""suspension_rig.domain_claim.domain_busy: which probed participants make a domain busy."""

from __future__ import annotations

import pytest

from suspension_rig.domain_claim import DomainBusyError, check_probe, domain_busy


@pytest.mark.parametrize("node", ["/plant_node", "/road_node", "/controller_node", "/recorder", "/player",
                                  "/ns/player"])
def test_a_rig_node_by_its_ros_name_makes_the_domain_busy(node: str) -> None:
    assert node in domain_busy({"nodes": [node]})
    with pytest.raises(DomainBusyError, match="ROS_DOMAIN_ID 7 is in use"):
        check_probe(7, {"nodes": [node]})


def test_a_publisher_on_a_rig_topic_makes_it_busy_and_passive_observers_do_not() -> None:
    assert "publishers on /plant/state" in domain_busy({"nodes": ["/someone"], "published": ["/plant/state"]})
    # a viewer, a test's subscriber or the executable's name (the player's ROS name is "player")
    assert domain_busy({"nodes": ["/view_node_sampled", "/listener", "/player_node"],
                        "published": ["/chatter"]}) == ""
    check_probe(7, {"nodes": [], "published": []})
