"""The plant side of the per-step handshake: what the integrator holds over step k.

Pure logic, no ROS. ``CommandGate`` admits only a finite command that answers the current
step; everything else (non-finite, stale, wrong step, missing, late) is replaced before it can
reach the integrator, and an earlier command is never held for longer than ``hold_steps``
samples (then the safe 0 V): a dead controller's last voltage must not drive the valve for the
rest of the run. ``RoadInput`` does the same for road samples: a missing sample holds the last
height with zero rate (never extrapolated) and after ``timeout_steps`` the road counts as lost.
The plant node feeds them with messages and asks them for the values of step k. (Absurd but
finite commands are clipped by ``SampledPlant``, the servo amplifier's saturation.)
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from quarter_car_plant.servovalve import HeldCommand

FALLBACK_POLICIES = ("zero", "hold")
DEFAULT_HOLD_STEPS = 5  # samples an earlier command may be held before the safe 0 V


@dataclass(frozen=True)
class CommandDecision:
    """The command held over one step, and why."""

    voltage: HeldCommand  # [V] u_k, finite: a float, or a profile (a tuple of one sub-command per substep)
    fallback: bool  # the step's own command was replaced (missing, invalid or late)
    reason: str  # "" for a valid command, else why it was replaced
    held: bool = False  # replaced by an earlier command (late, or the hold policy)


class CommandGate:
    """Chooses the valve command u_k of each step; only finite answers to that step pass.

    fallback ``zero`` applies 0 V (spool to centre, the valve closes); ``hold`` repeats the last
    valid command. A late command in realtime mode is replaced by the previous command, as a
    real-time loop would do. Either hold lasts at most ``hold_steps`` consecutive samples; after
    that every replaced step gets 0 V until a valid command arrives (ros2_control's fallback
    controllers do the same: a bounded hold, then a safe controller). An extra transport delay is
    not this class's business: ``SampledPlant`` applies u_(k-d) to whatever this gate decided.
    """

    def __init__(self, fallback: str = "zero", hold_steps: int = DEFAULT_HOLD_STEPS) -> None:
        if fallback not in FALLBACK_POLICIES:
            raise ValueError(f"fallback must be one of {', '.join(FALLBACK_POLICIES)}, got {fallback!r}")
        if isinstance(hold_steps, bool) or int(hold_steps) != hold_steps or hold_steps < 0:
            raise ValueError(f"hold_steps must be an integer >= 0 [samples], got {hold_steps!r}")
        self.fallback = fallback
        self.hold_steps = int(hold_steps)
        self.rejected = 0
        self.fallback_steps = 0  # steps whose own command was replaced
        self.held_steps = 0  # ... of which held an earlier command
        self.continued_steps = 0  # ... of which continued a profile (its last sub-command)
        self._consecutive_held = 0
        # step -> valid voltage (a float, or a tuple of sub-commands: a profile), or None if invalid
        self._answers: dict[int, HeldCommand | None] = {}
        self._last_valid: HeldCommand = 0.0
        self._previous: HeldCommand = 0.0
        # steps already stepped with their own answer: a repeat of such an answer (the state was
        # re-sent while the answer was on its way) is not a rejected command
        self._recently_answered: deque[int] = deque(maxlen=64)

    def offer(self, step: int, voltage: HeldCommand, current_step: int,
              newest_step: int | None = None) -> str:
        """Take one command message; returns "" if accepted, else the reason it was rejected.

        ``current_step`` is the state whose answer the plant needs next; with pipelined timing
        the answers to later states up to ``newest_step`` (the newest state published) may come
        in early and are kept.
        """
        newest = current_step if newest_step is None else newest_step
        if not current_step <= step <= newest:
            if step in self._recently_answered:
                return ""
            self.rejected += 1
            kind = "stale" if step < current_step else "future"
            return f"{kind} command for step {step} while waiting for step {current_step}"
        if step in self._answers:
            return ""  # a repeated answer (the state was re-sent); the first one counts
        if isinstance(voltage, tuple):  # a profile: one sub-command per substep
            if not all(math.isfinite(v) for v in voltage):
                self.rejected += 1
                self._answers[step] = None
                return f"non-finite sub-command in the profile for step {step}"
            self._answers[step] = tuple(float(v) for v in voltage)
            return ""
        if not math.isfinite(voltage):
            self.rejected += 1
            self._answers[step] = None
            return f"non-finite command {voltage!r} for step {step}"
        self._answers[step] = float(voltage)
        return ""

    def forget(self, step: int) -> None:
        """Drop an answer to ``step`` that came too late to be used (the step already counts it late)."""
        self._answers.pop(step, None)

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
        held = False
        if answer is not None:
            own, fallback, reason = answer, False, ""
            self._last_valid = answer
            self._recently_answered.append(step)
            self._consecutive_held = 0
        else:
            fallback = True
            previous: HeldCommand = (self._previous if late
                                     else 0.0 if self.fallback == "zero" else self._last_valid)
            continued = isinstance(previous, tuple)
            # a profile is continued where the plant left off: its last sub-command, held
            candidate: float = previous[-1] if isinstance(previous, tuple) else previous
            if late:
                reason = ("late command: continuing the previous profile's last sub-command" if continued
                          else "late command: holding the previous one")
            else:
                reason = "invalid command" if answered_invalid else "no command"
                reason += f": fallback {self.fallback} ({candidate:g} V)"
            # the budget counts every replaced step since the last valid command, so it is not
            # renewed by the zero steps that follow it
            if candidate != 0.0 and self._consecutive_held >= self.hold_steps:
                candidate = 0.0
                reason += f"; held for {self.hold_steps} steps already: 0 V"
            held = candidate != 0.0
            own = candidate
            self._consecutive_held += 1
            self.fallback_steps += 1
            self.held_steps += held
            self.continued_steps += held and continued
        self._previous = own
        return CommandDecision(own, fallback, reason, held)


class RoadInput:
    """Road samples by step; without its own sample a step holds the last height with zero rate.

    Extrapolating with the last rate (as a first-order hold would) is what ran a killed road to
    -1.78 m in 2.5 s: a lost road is not a ramp. ``timeout_steps`` consecutive steps without a
    sample make the road ``lost`` for good (the run is then invalid, whatever comes after).
    """

    def __init__(self, timeout_steps: int = DEFAULT_HOLD_STEPS) -> None:
        if isinstance(timeout_steps, bool) or int(timeout_steps) != timeout_steps or timeout_steps < 0:
            raise ValueError(f"timeout_steps must be an integer >= 0 [samples], got {timeout_steps!r}")
        self.timeout_steps = int(timeout_steps)
        self.rejected = 0
        self.missing_steps = 0
        self.lost = False
        self.lost_at: int | None = None  # the step at which the road was declared lost
        self._consecutive_missing = 0
        self._samples: dict[int, tuple[float, float]] = {}
        self._latest: tuple[int, float, float] | None = None  # step, height, rate

    def offer(self, step: int, height: float, rate: float, current_step: int) -> str:
        """Take one road sample (height [m], rate [m/s]); "" if kept, else why it was rejected."""
        if not (math.isfinite(height) and math.isfinite(rate)):
            self.rejected += 1
            return f"non-finite road sample for step {step}: r={height!r}, r'={rate!r}"
        if step < current_step:
            return ""  # an old sample (timer mode or a re-answer): nothing to do
        self._samples[step] = (float(height), float(rate))
        return ""

    def has(self, step: int) -> bool:
        """A sample for ``step`` has arrived and not been taken yet."""
        return step in self._samples

    def latest_step(self) -> int | None:
        """The step of the newest sample taken, None before the first."""
        return None if self._latest is None else self._latest[0]

    def take(self, step: int, dt: float) -> tuple[float, float, bool]:
        """(height [m], rate [m/s], fresh) held over ``step``; fresh = the step's own sample.

        Without it the road holds where the plant already is, the end of the latest sampled
        segment r_j + r'_j dt, with rate 0; with no sample at all the road is flat (0, 0).
        """
        sample = self._samples.pop(step, None)
        for old in [s for s in self._samples if s < step]:
            del self._samples[old]
        if sample is not None:
            self._latest = (step, *sample)
            self._consecutive_missing = 0
            return sample[0], sample[1], True
        self.missing_steps += 1
        self._consecutive_missing += 1
        if self._consecutive_missing > self.timeout_steps and not self.lost:
            self.lost, self.lost_at = True, step
        if self._latest is None:
            return 0.0, 0.0, False
        _j, height, rate = self._latest
        return height + rate * dt, 0.0, False
