"""The late share a realtime run tolerates, stated against the machine's floor.

A realtime scenario declares two things (``realtime_1khz_demo``):

- ``plant_node.verdict.max_late_share``: the share of late commands a run of the rig tolerates
  on a machine whose floor allows it (0.1 %);
- ``rig.late_share_floor_factor``: how far above the machine's own floor a run may be, as a
  factor (3: the benchmark's d = 1 target, "at most 3x the OS floor's share late by more than
  0.5 ms").

The OS floor is what a process that only sleeps to 1 ms deadlines at the plant's priority
(``rig_runtime.wakeup_floor``) measures: the share of its wake-ups later than the slack the
run's timing leaves a command (0.5 ms at pipelined d = 1). No rig can be less late than that, so
a tolerance below it only says that the machine is too noisy, not that the rig is wrong.

The tolerance is ``max(max_late_share, late_share_floor_factor x floor share)``, computed once for
a section from one floor measured before its runs, printed with the floor's figures beside every
run, and handed to each run's plant as its ``verdict.max_late_share``: the plant's verdict
judges the run against it. It never depends on the run it judges, and never falls below the
declared share; without a floor measurement (or without a factor) it is the declared share
alone. A machine whose floor makes the tolerance above ``CEILING`` cannot host valid realtime
runs at all: the tolerance is capped there and the report says that the floor alone puts valid
runs out of reach (whatever the rig does: it does not say the rig would be within the factor).
Pure: no rclpy.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rig_runtime.wakeup_floor import SLACK_MS

# [1] 2 %: a choice, not a measurement: a run held once in 50 steps or more is no longer the loop the
# law was designed for, whatever the fidelity bounds say of one case
CEILING = 0.02
FLOOR_SECONDS = 20.0  # [s] the floor measured before a section (60 s in the benchmark)


@dataclass(frozen=True)
class Tolerance:
    """The late share a section's runs tolerate and where it comes from."""

    late_share: float  # what each run's plant gets as verdict.max_late_share
    declared: float  # the scenario's plant_node.verdict.max_late_share
    floor_factor: float | None  # the scenario's rig.late_share_floor_factor
    floor_share: float | None  # the OS floor's share late by more than the slack (None: not measured)
    slack_ms: float  # the slack the floor's share is counted beyond
    capped: bool = False  # factor x floor was above CEILING: the floor alone rules valid runs out

    @property
    def from_floor(self) -> bool:
        """The floor, not the declared share, set the tolerance."""
        return self.late_share > self.declared

    def describe(self) -> str:
        """One line: the tolerance and how it was derived."""
        declared = f"{100 * self.declared:g} % declared"
        if self.floor_factor is None:
            return f"{100 * self.late_share:.3g} % ({declared})"
        if self.floor_share is None:
            return f"{100 * self.late_share:.3g} % ({declared}; the OS floor was not measured)"
        floor = (f"{self.floor_factor:g} x the OS floor's {100 * self.floor_share:.3f} % of wake-ups "
                 f"late by more than {self.slack_ms:g} ms")
        if self.capped:
            return (f"{100 * self.late_share:.3g} % (capped: {floor} is above {100 * CEILING:g} %; "
                    "this machine's floor alone puts valid realtime runs out of reach)")
        return f"{100 * self.late_share:.3g} % (the larger of {declared} and {floor})"


def tolerance(declared: float, floor_factor: float | None, floor_share: float | None,
              pipeline_steps: int = 1) -> Tolerance:
    """The tolerated late share: ``max(declared, floor_factor * floor_share)``, at most ``CEILING``
    (and never below ``declared``); ``declared`` alone without a factor or a finite floor share."""
    if not 0.0 <= declared <= 1.0:
        raise ValueError(f"the declared late share must be in [0, 1], got {declared!r}")
    slack = SLACK_MS.get(pipeline_steps, SLACK_MS[max(SLACK_MS)])
    share = floor_share if floor_share is not None and math.isfinite(floor_share) else None
    if floor_factor is None or share is None:
        return Tolerance(declared, declared, floor_factor, share, slack)
    wanted = floor_factor * share
    capped = wanted > CEILING
    return Tolerance(max(declared, min(wanted, CEILING)), declared, floor_factor, share, slack, capped)


def measure_os_floor(seconds: float = FLOOR_SECONDS) -> dict[str, Any] | None:
    """``rig_runtime.wakeup_floor`` for ``seconds`` in a child process (it sets its own scheduling);
    its figures, or None when it failed (the tolerance is then the declared share alone)."""
    with tempfile.TemporaryDirectory(prefix="rig-floor-") as tmp:
        out = Path(tmp) / "floor.json"
        try:
            done = subprocess.run([sys.executable, "-m", "rig_runtime.wakeup_floor",
                                   "--seconds", f"{seconds:g}", "--json", str(out)],
                                  capture_output=True, text=True, timeout=seconds + 60, check=False)
        except (OSError, subprocess.TimeoutExpired):
            return None
        if done.returncode != 0 or not out.exists():
            return None
        floor: dict[str, Any] = json.loads(out.read_text())
        floor["line"] = done.stdout.strip()
        return floor


def floor_share(floor: dict[str, Any] | None, pipeline_steps: int = 1) -> float | None:
    """The floor's share of wake-ups late by more than the slack of ``pipeline_steps``."""
    if not floor:
        return None
    slack = SLACK_MS.get(pipeline_steps, SLACK_MS[max(SLACK_MS)])
    value = floor.get("late_share_over_ms", {}).get(f"{slack:g}")
    return float(value) if value is not None else None
