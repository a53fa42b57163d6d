"""The ROS parameter rows several nodes share, declared once (pure Python, no rclpy).

Each node table takes these rows from here instead of spelling them again, so a row's name, type,
unit, range and read-only flag are the same in every node; a node says only what differs: its
default and the sentence that names its own topics and who it waits for. ``COMMON_ROWS`` lists
the names (a packaging test fails when a node table declares one of them itself).
"""

from __future__ import annotations

import dataclasses

from parameter_schema.spec import ParamSpec

# Launcher-set start-up counts: readers and observers a node waits for before it starts; 100 is
# far beyond any graph the rig starts (a plant, a road, a controller, a few recorders and viewers)
STARTUP_COUNT_MAX = 100
RATE_HZ_MAX = 1.0e6  # [Hz] the fastest sample rate of the rig's timeline
SUBSTEPS_MAX = 10000  # RK4 substeps per sample
PIPELINE_STEPS_MAX = 100  # [samples] the longest declared transport delay d

_STARTUP_SUBSCRIBERS = ParamSpec("startup_subscribers", 1, "1", "", minimum=0, maximum=STARTUP_COUNT_MAX,
                                 read_only=True)
_STARTUP_OBSERVERS = ParamSpec("startup_observers", 0, "1", "", minimum=0, maximum=STARTUP_COUNT_MAX,
                               read_only=True)
_STARTUP_SAMPLE_READERS = ParamSpec("startup_sample_readers", 0, "1", "", minimum=0,
                                    maximum=STARTUP_COUNT_MAX, read_only=True)
_STARTUP_TIMEOUT = ParamSpec("startup_timeout", 30.0, "s", "", minimum=0.0, exclusive_minimum=True,
                             read_only=True)
_RUN_ID = ParamSpec("run_id", "", "", "", read_only=True)
_RATE_HZ = ParamSpec("rate_hz", 1000.0, "Hz", "", minimum=1.0, maximum=RATE_HZ_MAX, read_only=True)
_SUBSTEPS = ParamSpec("substeps", 10, "1", "", minimum=1, maximum=SUBSTEPS_MAX, read_only=True)
_PIPELINE_STEPS = ParamSpec("pipeline_steps", 0, "samples", "", minimum=0, maximum=PIPELINE_STEPS_MAX,
                            read_only=True)

COMMON_ROWS: tuple[ParamSpec, ...] = (_STARTUP_SUBSCRIBERS, _STARTUP_OBSERVERS, _STARTUP_SAMPLE_READERS,
                                      _STARTUP_TIMEOUT, _RUN_ID, _RATE_HZ, _SUBSTEPS, _PIPELINE_STEPS)


def startup_subscribers(default: int, description: str) -> ParamSpec:
    """Matched subscriptions of the node's main topic to wait for before it starts."""
    return dataclasses.replace(_STARTUP_SUBSCRIBERS, default=default, description=description)


def startup_observers(description: str) -> ParamSpec:
    """Recorders or observers that must also have subscribed before the node starts (0 by default)."""
    return dataclasses.replace(_STARTUP_OBSERVERS, description=description)


def startup_sample_readers(sampled_topic: str, before: str) -> ParamSpec:
    """Readers of the node's 100 Hz sampled copy (a live view) to wait for before ``before``."""
    return dataclasses.replace(
        _STARTUP_SAMPLE_READERS,
        description=f"readers of {sampled_topic} (its 100 Hz sample: a live view) to wait for before "
                    f"{before} (the launcher: 1 with --view)")


def startup_timeout(waited_for: str) -> ParamSpec:
    """Wall time to wait for ``waited_for`` before giving up (exit 3)."""
    return dataclasses.replace(_STARTUP_TIMEOUT,
                               description=f"wall time to wait for {waited_for} before giving up (exit 3)")


def run_id(description: str) -> ParamSpec:
    """The run the node belongs to (the launcher sets it): what ``run_identity`` checks."""
    return dataclasses.replace(_RUN_ID, description=description)


def rate_hz(description: str, default: float = 1000.0, minimum: float = 1.0) -> ParamSpec:
    """The sample rate of the rig timeline (``minimum`` 0 where 0 means: the plant's)."""
    return dataclasses.replace(_RATE_HZ, default=default, minimum=minimum, description=description)


def substeps(description: str) -> ParamSpec:
    """The plant's RK4 substeps per sample."""
    return dataclasses.replace(_SUBSTEPS, description=description)


def pipeline_steps(description: str, default: int = 0, minimum: int = 0) -> ParamSpec:
    """d, the declared transport delay in whole periods (``minimum`` 1 where it is pipelined only)."""
    return dataclasses.replace(_PIPELINE_STEPS, default=default, minimum=minimum, description=description)
