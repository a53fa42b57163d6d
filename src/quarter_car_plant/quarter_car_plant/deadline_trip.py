"""The plant's supervisor for a controller that keeps missing its deadline: trip to the safe command.

Pure logic, no ROS. A late command is held (bounded by the hold timeout) and the next on-time
command is used again, which is right for an occasional miss. A controller that misses most of
its deadlines, though, drives the valve with a few stale commands held for several periods: an
effective delay that jumps between 1 and several periods. That loop is not the one the law was
designed for and can push the suspension through its travel limit without ever diverging (seen:
10.6 cm with 92 % late under CI load). A hardware rig's supervisor does not wait for that: it
cuts the controller off and latches the safe command (0 V: the spool centres and the actuator
holds hydraulically) until the run ends. ``DeadlineTrip`` does the same on the late share over a
sliding window; the run is then invalid, with the step and the share in its reasons.
"""

from __future__ import annotations

from collections import deque

DEFAULT_TRIP_WINDOW = 0.1  # [s]: long enough that a burst of a few late periods does not trip
DEFAULT_TRIP_LATE_SHARE = 0.5  # late periods / periods in the window; 1 disables the trip


class DeadlineTrip:
    """Latches once more than ``max_late_share`` of the last ``window_steps`` steps were late."""

    def __init__(self, window_steps: int, max_late_share: float = DEFAULT_TRIP_LATE_SHARE) -> None:
        if isinstance(window_steps, bool) or int(window_steps) != window_steps or window_steps < 1:
            raise ValueError(f"trip window must be at least one sample, got {window_steps!r} samples")
        if not 0.0 < max_late_share <= 1.0:
            raise ValueError(
                f"trip late share must be in (0, 1] (1 disables the trip), got {max_late_share!r}"
            )
        self.window_steps = int(window_steps)
        self.max_late_share = float(max_late_share)
        self.tripped = False
        self.tripped_at: int | None = None  # the first step on the safe command
        self.reason = ""
        self._window: deque[bool] = deque(maxlen=self.window_steps)
        self._late_in_window = 0
        # what the controller did while it still drove the valve: after the trip it sends nothing,
        # so every later step counts late and the run's late share says more about the trip than
        # about the loop (a run 2 % late for 9670 steps, then cut off, reads 84 % over 60 s)
        self.steps_before = 0  # steps observed before the one the trip latched on
        self.late_before = 0  # late ones among them

    def observe(self, step: int, late: bool) -> bool:
        """Count step ``step`` (late or not); True from the step the trip latched on."""
        if self.tripped:
            return True
        if len(self._window) == self.window_steps:
            self._late_in_window -= self._window[0]
        self._window.append(late)
        self._late_in_window += late
        # a full window only: the first late steps of a run are not a share of anything yet
        full = len(self._window) == self.window_steps
        if full and self._late_in_window > self.max_late_share * self.window_steps:
            self.tripped, self.tripped_at = True, step
            self.reason = (
                f"controller cut off at step {step}: {self._late_in_window} of the last {self.window_steps} "
                f"commands late (> trip.late_share {self.max_late_share:g}); safe 0 V latched to the end"
            )
        else:
            self.steps_before += 1
            self.late_before += late
        return self.tripped

    def late_share_before(self) -> float:
        """Late steps / steps observed before the trip latched (the whole run when it never did);
        NaN before the first step."""
        return self.late_before / self.steps_before if self.steps_before else float("nan")
