"""The road node's ROS parameters (pure table, built from the profile registry).

Every profile's parameters are declared, namespaced by the profile (``bump.amplitude``,
``iso8608.seed``, ...); ``profile`` picks the one that is published.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

from parameter_schema.spec import ParamSpec
from rig_runtime.common_parameters import rate_hz, run_id, startup_subscribers, startup_timeout
from rig_runtime.rig_topics import PLANT_STATE, PLANT_STATE_SAMPLED, ROAD
from road_profile.registry import PROFILES

ROAD_TIMINGS = ("on_state", "sampled", "timer")


def road_node_specs() -> tuple[ParamSpec, ...]:
    specs = [
        ParamSpec("profile", "bump", "", "road profile to publish", choices=tuple(PROFILES), read_only=True),
        ParamSpec(
            "timing", "on_state", "",
            f"on_state: answer each {PLANT_STATE} with the sample for its step (lockstep and realtime); "
            f"sampled: the same samples, following the state's 100 Hz sampled copy "
            f"({PLANT_STATE_SAMPLED}) instead of waking with every state; "
            "timer: free-running timer at rate_hz on the sim clock (needs use_sim_time:=true; the plant "
            "extrapolates the latest sample to its t_k)",
            choices=ROAD_TIMINGS, read_only=True,
        ),
        rate_hz("the plant's sample rate, t_k = k / rate_hz; 0: the plant's, asked at start-up "
                "(plant_timeline); another value than the plant's is refused (exit 2)",
                default=0.0, minimum=0.0),
        ParamSpec("lookahead_steps", 100, "samples",
                  "on_state: the road does not depend on the plant, so answering state k the node also "
                  "sends samples ahead, in blocks up to k + lookahead_steps whenever fewer than half of "
                  "that are left: the plant has its road before it asks and takes a block per wake-up; "
                  "0 sends exactly each state's sample",
                  minimum=0, maximum=500, read_only=True),
        ParamSpec("duration", 0.0, "s",
                  "the samples of t = 0..duration are computed at startup as one array, as the offline "
                  "simulator does (same numbers bit for bit); later ones one at a time. 0: the plant's, "
                  "asked at start-up (plant_timeline); another value than the plant's is refused (exit 2)",
                  minimum=0.0, maximum=3600.0, read_only=True),
        ParamSpec("plant_timeline", True, "",
                  f"at start-up ask the plant (the node publishing {PLANT_STATE}) for its rate_hz and "
                  "duration: follow them where this node has 0, refuse to start (exit 2) where they "
                  "differ; false: no plant to ask, rate_hz and duration must be set",
                  read_only=True),
        startup_subscribers(1, f"matched subscriptions of {ROAD} to wait for before the first sample (the "
                               "plant; one more per recorder): a sample sent before a reader matched is lost "
                               "to it"),
        startup_timeout("them"),
        run_id("the run this node belongs to: states of another run are foreign traffic (exit 5); "
               "empty: follow the first run heard from"),
    ]
    # each profile's own specs (registry), renamed into the node's namespace: nothing copied by hand
    for profile, spec in PROFILES.items():
        specs += [dataclasses.replace(p, name=f"{profile}.{p.name}",
                                      description=f"{profile}: {p.description}", read_only=True)
                  for p in spec.parameters]
    return tuple(specs)


def profile_values(values: Mapping[str, object], profile: str) -> dict[str, object]:
    """The ``profile.*`` entries of a parameter mapping, as ``make_profile`` keyword arguments."""
    prefix = profile + "."
    return {k[len(prefix):]: v for k, v in values.items() if k.startswith(prefix)}
