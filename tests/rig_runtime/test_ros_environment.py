"""rig_runtime.ros_environment: discovery stays local unless asked, the domain is read one way."""

from __future__ import annotations

import pytest

from rig_runtime.ros_environment import (
    DISCOVERY_VARIABLE,
    default_localhost_discovery,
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


def test_a_child_environment_has_its_domain_local_discovery_and_its_log_dir() -> None:
    env = ros_process_environment(42, "/tmp/logs", base={"PATH": "/bin", "ROS_DOMAIN_ID": "7"})
    assert env["ROS_DOMAIN_ID"] == "42" and env[DISCOVERY_VARIABLE] == "LOCALHOST"
    assert env["ROS_LOG_DIR"] == "/tmp/logs" and env["PATH"] == "/bin"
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
