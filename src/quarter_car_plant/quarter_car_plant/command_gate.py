"""The plant side of the per-step handshake: what the integrator holds over step k.

Pure logic, no ROS. ``CommandGate`` admits only a finite command that answers the current
step; everything else (non-finite, stale, wrong step, missing, late) is replaced before it can
reach the integrator. ``RoadInput`` does the same for road samples. The plant node feeds them
with messages and asks them for the values of step k.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

FALLBACK_POLICIES = ("zero", "hold")


@dataclass(frozen=True)
class CommandDecision:
    """The command held over one step, and why."""

    voltage: float  # [V] u_k, finite
    fallback: bool  # the step's own command was replaced (missing, invalid or late)
    reason: str  # "" for a valid command, else why it was replaced


class CommandGate:
    """Chooses the valve command u_k of each step; only finite answers to that step pass.

    fallback ``zero`` applies 0 V (spool to centre, the valve closes); ``hold`` repeats the last
    valid command. A late command in realtime mode is always replaced by the previous command
    (a one-sample hold), as a real-time loop would do. An extra transport delay is not this
    class's business: ``SampledPlant`` applies u_(k-d) to whatever this gate decided.
    """

    def __init__(self, fallback: str = "zero") -> None:
        if fallback not in FALLBACK_POLICIES:
            raise ValueError(f"fallback must be one of {', '.join(FALLBACK_POLICIES)}, got {fallback!r}")
        self.fallback = fallback
        self.rejected = 0
        self._answers: dict[int, float | None] = {}  # step -> valid voltage, or None if invalid
        self._last_valid = 0.0
        self._previous = 0.0
        # steps already stepped with their own answer: a repeat of such an answer (the state was
        # re-sent while the answer was on its way) is not a rejected command
        self._recently_answered: deque[int] = deque(maxlen=64)

    def offer(self, step: int, voltage: float, current_step: int) -> str:
        """Take one command message; returns "" if accepted, else the reason it was rejected."""
        if step != current_step:
            if step in self._recently_answered:
                return ""
            self.rejected += 1
            kind = "stale" if step < current_step else "future"
            return f"{kind} command for step {step} while waiting for step {current_step}"
        if step in self._answers:
            return ""  # a repeated answer (the state was re-sent); the first one counts
        if not math.isfinite(voltage):
            self.rejected += 1
            self._answers[step] = None
            return f"non-finite command {voltage!r} for step {step}"
        self._answers[step] = float(voltage)
        return ""

    def answered(self, step: int) -> bool:
        """A command (valid or not) answering ``step`` has arrived."""
        return step in self._answers

    def take(self, step: int, *, late: bool = False) -> CommandDecision:
        """The command to hold over ``step``; forgets older answers.

        ``late`` (realtime) means the deadline passed without an answer: hold the previous
        command. Without an answer and not late (lockstep timeout, lost controller) or with an
        invalid answer, the fallback policy applies.
        """
        answered = step in self._answers
        answer = self._answers.pop(step, None)
        answered_invalid = answered and answer is None
        for old in [s for s in self._answers if s <= step]:
            del self._answers[old]
        if answer is not None:
            own, fallback, reason = answer, False, ""
            self._last_valid = answer
            self._recently_answered.append(step)
        elif late:
            own, fallback, reason = self._previous, True, "late command: holding the previous one"
        else:
            own = 0.0 if self.fallback == "zero" else self._last_valid
            fallback = True
            reason = "invalid command" if answered_invalid else "no command"
            reason += f": fallback {self.fallback} ({own:g} V)"
        self._previous = own
        return CommandDecision(own, fallback, reason)


class RoadInput:
    """Road samples by step; a missing sample is extrapolated from the latest earlier one."""

    def __init__(self) -> None:
        self.rejected = 0
        self._samples: dict[int, tuple[float, float]] = {}
        self._latest: tuple[int, float, float] | None = None  # step, height, rate

    def offer(self, step: int, height: float, rate: float, current_step: int) -> str:
        if not (math.isfinite(height) and math.isfinite(rate)):
            self.rejected += 1
            return f"non-finite road sample for step {step}: r={height!r}, r'={rate!r}"
        if step < current_step:
            return ""  # an old sample (timer mode or a re-answer): nothing to do
        self._samples[step] = (float(height), float(rate))
        return ""

    def has(self, step: int) -> bool:
        return step in self._samples

    def latest_step(self) -> int | None:
        return None if self._latest is None else self._latest[0]

    def take(self, step: int, dt: float) -> tuple[float, float, bool]:
        """(height [m], rate [m/s], fresh) held over ``step``; fresh = the step's own sample.

        Without it the latest earlier sample is extrapolated with its rate (first-order hold),
        and with no sample at all the road is flat (0, 0).
        """
        sample = self._samples.pop(step, None)
        for old in [s for s in self._samples if s < step]:
            del self._samples[old]
        if sample is not None:
            self._latest = (step, *sample)
            return sample[0], sample[1], True
        if self._latest is None:
            return 0.0, 0.0, False
        j, height, rate = self._latest
        return height + rate * (step - j) * dt, rate, False
