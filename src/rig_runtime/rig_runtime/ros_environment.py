"""The environment of every ROS process the rig starts (pure: no rclpy).

One place for the variables every process needs set right: DDS discovery stays on this machine
unless the user chose otherwise (docs/setup.md), Fast DDS reads the rig's profile
(``fastdds_profiles.xml``: a 0.1 s writer heartbeat instead of the default 3 s, so a node's exit
does not wait seconds for its readers' acknowledgements) unless the user named another, and the
domain comes from ``ROS_DOMAIN_ID`` read one way (unset or empty: 0; anything but 0-232: an
error with the value).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, MutableMapping

DISCOVERY_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DOMAIN_VARIABLE = "ROS_DOMAIN_ID"
DOMAIN_ID_RANGE = (0, 232)  # ROS 2 domain ids (Fast DDS ports exist for these)
# Fast DDS 2.x (Jazzy's) reads this name; the FASTDDS_ spelling is 3.x's and is ignored by 2.14
PROFILES_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
RIG_DDS_PROFILES = Path(__file__).with_name("fastdds_profiles.xml")
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")


def default_localhost_discovery(env: MutableMapping[str, str] | None = None) -> None:
    """Keep DDS discovery on this machine unless the user chose otherwise (``env``: default this
    process's environment; the rmw reads it when rclpy.init creates the context)."""
    (os.environ if env is None else env).setdefault(DISCOVERY_VARIABLE, "LOCALHOST")


def default_rig_dds(env: MutableMapping[str, str] | None = None) -> None:
    """LOCALHOST discovery and the rig's Fast DDS profile, each unless ``env`` (default this
    process's environment) already sets it; before rclpy.init, which reads both."""
    env = os.environ if env is None else env
    default_localhost_discovery(env)
    if not env.get(PROFILES_VARIABLE):
        env[PROFILES_VARIABLE] = str(RIG_DDS_PROFILES)


def ros_process_environment(domain_id: int, log_dir: str | Path | None = None,
                            base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A child's environment: ``base`` (default this process's) on ``domain_id``, discovery on this
    machine and the rig's DDS profile unless ``base`` says otherwise, ROS logs in ``log_dir``
    unless ``base`` sets them."""
    env = dict(os.environ if base is None else base)
    env[DOMAIN_VARIABLE] = str(domain_id)
    default_rig_dds(env)
    if log_dir is not None:
        env.setdefault("ROS_LOG_DIR", str(log_dir))
    env["PYTHONUNBUFFERED"] = "1"
    # one BLAS thread: OpenBLAS's workers (scipy, under the LQR baseline's design at a controller's
    # start) spin while they wait, and in a SCHED_FIFO node they inherit its priority: on 2 cores
    # they starved every other process (load average 44, nodes alive minutes after SIGKILL)
    for variable in BLAS_THREAD_VARIABLES:
        env.setdefault(variable, "1")
    return env


def parse_domain_id(text: str, alternative: str = "") -> int:
    """A domain id 0-232 from text; ValueError saying why otherwise (``alternative``: what else the
    caller accepts, named in the message, e.g. "auto")."""
    try:
        value = int(text.strip())
    except ValueError:
        accepted = f"an integer 0-232 or {alternative}" if alternative else "an integer 0-232"
        raise ValueError(f"must be {accepted}, got {text!r}") from None
    if not DOMAIN_ID_RANGE[0] <= value <= DOMAIN_ID_RANGE[1]:
        raise ValueError(f"must be in 0-232 (ROS 2 domain ids), got {value}")
    return value


def environment_domain_id(env: Mapping[str, str] | None = None) -> int:
    """``ROS_DOMAIN_ID`` of ``env`` (default this process's): 0 when unset or empty, as rmw reads it."""
    text = (os.environ if env is None else env).get(DOMAIN_VARIABLE, "") or "0"
    try:
        return parse_domain_id(text)
    except ValueError as exc:
        raise ValueError(f"{DOMAIN_VARIABLE} {exc}") from None
