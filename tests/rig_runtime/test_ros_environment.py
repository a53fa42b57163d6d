"""rig_runtime.ros_environment: discovery stays local unless asked, the rig's Fast DDS profile
applies unless the user names another, the domain is read one way."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import pytest

from rig_runtime.ros_environment import (
    DISCOVERY_VARIABLE,
    PROFILES_VARIABLE,
    RIG_DDS_PROFILES,
    default_localhost_discovery,
    default_rig_dds,
    environment_domain_id,
    parse_domain_id,
    ros_process_environment,
)


def test_discovery_defaults_to_localhost_and_keeps_the_users_choice() -> None:
    env: dict[str, str] = {}
    default_localhost_discovery(env)
    assert env[DISCOVERY_VARIABLE] == "LOCALHOST"
    chosen = {DISCOVERY_VARIABLE: "SUBNET"}
    default_localhost_discovery(chosen)
    assert chosen[DISCOVERY_VARIABLE] == "SUBNET"


def test_the_rig_profile_is_the_default_and_a_users_profile_wins() -> None:
    env: dict[str, str] = {}
    default_rig_dds(env)
    assert env == {DISCOVERY_VARIABLE: "LOCALHOST", PROFILES_VARIABLE: str(RIG_DDS_PROFILES)}
    mine = {PROFILES_VARIABLE: "/etc/my_profiles.xml", DISCOVERY_VARIABLE: "SUBNET"}
    default_rig_dds(mine)
    assert mine == {PROFILES_VARIABLE: "/etc/my_profiles.xml", DISCOVERY_VARIABLE: "SUBNET"}
    assert ros_process_environment(3, base={})[PROFILES_VARIABLE] == str(RIG_DDS_PROFILES)


def test_the_profile_sets_a_short_default_writer_heartbeat_and_no_qos() -> None:
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ElementTree.parse(RIG_DDS_PROFILES).getroot()
    (writer,) = root.findall("f:profiles/f:data_writer", ns)
    assert writer.get("is_default_profile") == "true"
    period = writer.find("f:times/f:heartbeatPeriod", ns)
    assert period is not None
    seconds = (int(period.findtext("f:sec", "", ns)) + int(period.findtext("f:nanosec", "", ns)) * 1e-9)
    assert 0.0 < seconds <= 0.2  # Fast DDS's 3 s default made every node's exit wait 2-3 s
    # QoS stays the nodes' own (rig_topics): the profile must not set any policy
    assert writer.find("f:qos", ns) is None and not root.findall("f:profiles/f:participant", ns)


def test_a_child_environment_has_its_domain_local_discovery_and_its_log_dir() -> None:
    env = ros_process_environment(42, "/tmp/logs", base={"PATH": "/bin", "ROS_DOMAIN_ID": "7"})
    assert env["ROS_DOMAIN_ID"] == "42" and env[DISCOVERY_VARIABLE] == "LOCALHOST"
    assert env["ROS_LOG_DIR"] == "/tmp/logs" and env["PATH"] == "/bin"
    assert env["OPENBLAS_NUM_THREADS"] == "1" and env["OMP_NUM_THREADS"] == "1"  # no spinning BLAS workers
    assert ros_process_environment(1, base={"OMP_NUM_THREADS": "4"})["OMP_NUM_THREADS"] == "4"
    assert ros_process_environment(1, "/x", base={"ROS_LOG_DIR": "/mine"})["ROS_LOG_DIR"] == "/mine"


@pytest.mark.parametrize(("env", "expected"), [
    ({}, 0), ({"ROS_DOMAIN_ID": ""}, 0), ({"ROS_DOMAIN_ID": " 17 "}, 17), ({"ROS_DOMAIN_ID": "232"}, 232)])
def test_the_domain_id_of_an_environment(env: dict[str, str], expected: int) -> None:
    assert environment_domain_id(env) == expected


@pytest.mark.parametrize("text", ["233", "-1", "1e3", "auto", "x"])
def test_a_bad_domain_id_is_refused_with_the_value(text: str) -> None:
    with pytest.raises(ValueError, match="^ROS_DOMAIN_ID must .*") as raised:
        environment_domain_id({"ROS_DOMAIN_ID": text})
    assert text in str(raised.value)
    with pytest.raises(ValueError):
        parse_domain_id(text)
