"""What every fault run shares: the base scenario, the timing constants, how the matrix runs
(``FaultSettings``) and what one fault is (``Fault``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from rig_runtime.rig_topics import (
    CLOCK,
    CONTROLLER_COMMAND,
    CONTROLLER_STATUS,
    PLANT_STATE,
    PLANT_TIMING,
    ROAD,
    RUN_VERDICT,
)
from suspension_rig.errors import RigError
from suspension_rig.faults.rows import FaultRow
from suspension_rig.graph_nodes import RECORDER_NODE
from suspension_rig.scenario import CONTROLLER_NODE, PLANT_NODE, ROAD_NODE

Progress = Callable[[str], None]

BASE_SCENARIO = "realtime_1khz_demo"  # the paper's bump at 0.5-0.75 s
# the faults' own loop, whatever the demo runs: I&I with the rig_1khz gains, one plain command per
# period and the mode's own timing (lockstep: same period, so a command acts in the step it answers;
# realtime: pipelined), so the steps the checks name and the figures stay comparable between versions
BASE_OVERRIDES = {"controller_node.controller": "ii", "controller_node.gain_set": "rig_1khz",
                  "controller_node.compensation": "none", "plant_node.timing": "auto"}
BUMP_START, BUMP_END = 0.5, 0.75  # [s] the base scenario's bump
KILL_AT = 0.51  # [s] sim time past which a victim is killed: just past the bump start, mid-bump
HOLD_KILL_AT = 0.55  # [s] the hold fault's kill: well into the bump, where the command is not 0 V
PROGRESS_INTERVAL = 0.01  # [s] the plant's progress lines in a fault run (the kill trigger)
NAN_AT = 0.3  # [s] the NaN fault's step, as a time
NAN_RUN_DURATION = 0.6  # [s] the NaN fault's two runs last at most this long
MIN_DURATION, MAX_DURATION = 0.8, 10.0  # [s] a run must reach past the bump start and its fallback
LATENCY_SLACK = 0.5  # [s] a fallback may come this long after command_timeout on a loaded machine
NODES_GONE_WITHIN = 2.0  # [s] after the launcher died (docs/reliability.md: "its nodes stop within 2 s")
# [s] after SIGTERM to the launcher, which stops the rig in order (each node flushes what its
# readers have not acknowledged; docs/reliability.md, "Constants")
ORDERLY_STOP_WITHIN = 10.0
PROCESS_EXIT_WAIT = 5.0  # [s] at a fault's end, for the processes it started to be gone
INTRUDER_AT = 0.3  # [s] sim time at which the second commander starts publishing
INTRUDER_RUN_DURATION = 3.0  # [s] its run: long enough in lockstep for the outsider to join mid-run
INTRUDER_VALUES = (1e30, -1e30, 1e308, -5.0)  # [V] finite and absurd, as an outside probe sent
INTRUDER_ROAD_VALUES = (0.5, -0.5)  # [m] road heights far off the run's bump
ABSURD_GAINS = (("ii.p1", 1e308), ("backstepping.c1", 1e308),
                ("adaptive_backstepping.adaptation_gain", 1e300))
HAND_RIG_TIMEOUT = 45.0  # [s] for two hand-started rigs on one domain to reach their end
SUBPROCESS_TIMEOUT = 120.0  # [s] any rig command line run by a fault
RECORDER = RECORDER_NODE
GRAPH_NODES = (ROAD_NODE, CONTROLLER_NODE, RECORDER, PLANT_NODE)
STEPPED_TOPICS = (PLANT_STATE, ROAD, CONTROLLER_COMMAND, CONTROLLER_STATUS, PLANT_TIMING,
                  CLOCK)
TOPIC_LABELS = {PLANT_STATE: "state", ROAD: "road", CONTROLLER_COMMAND: "command",
                CONTROLLER_STATUS: "status", PLANT_TIMING: "timing", CLOCK: "clock",
                RUN_VERDICT: "verdict"}  # the verdict: one per run


@dataclass(frozen=True)
class FaultSettings:
    """How the matrix runs: sim duration of each run, the ROS domain, where logs go, progress."""

    duration: float = 1.0  # [s] sim time of every run (1 kHz lockstep unless the fault says)
    domain_id: int | str = "auto"
    keep_dir: Path | None = None  # keep every fault's logs and bags in keep_dir/<fault>
    progress: Progress | None = None
    # [s] the orphans' promise after a SIGKILLed launcher: `rig faults` checks the 2 s the rig
    # promises; the test suite checks the mechanism with a looser bound (a shared, loaded CI machine
    # is no place for a timed assertion: 2.38 s was seen there with 34 % steal)
    orphans_gone_within: float = NODES_GONE_WITHIN

    def __post_init__(self) -> None:
        if not (isinstance(self.orphans_gone_within, (int, float)) and self.orphans_gone_within > 0):
            raise RigError(f"orphans_gone_within must be a positive number of seconds, "
                           f"got {self.orphans_gone_within!r}")
        d = self.duration
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not MIN_DURATION <= d <= MAX_DURATION:
            raise RigError(f"duration must be a number of seconds in {MIN_DURATION:g}..{MAX_DURATION:g} "
                           f"(the faults strike at {KILL_AT:g} s), got {d!r}")
        dom = self.domain_id
        if dom != "auto" and (isinstance(dom, bool) or not isinstance(dom, int) or not 0 <= dom <= 232):
            raise RigError(f"domain_id must be 'auto' or an integer in 0..232, got {dom!r}")


@dataclass(frozen=True)
class Fault:
    name: str
    title: str
    promise: str
    how: str  # how it is injected and checked (docs/reliability.md)
    run: Callable[[FaultSettings], FaultRow]


