"""A run's verdict: valid only if nothing went wrong by the scenario's criteria.

Pure logic, no ROS. The plant node judges its run with ``judge`` at the end (its summary line,
its exit code and the /rig/verdict message carry the result); the launcher adds what only it
sees (a node that died or had to be killed) before it writes the verdict into the bag.
A run that went wrong never reports success: every criterion that failed gives one reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class VerdictCriteria:
    """What a valid run may contain (plant_node parameters ``verdict.*``)."""

    max_late_share: float = 0.0  # late commands / steps
    max_fallback_steps: int = 0  # steps on a replaced command (a fault-injection scenario allows some)
    allow_limit_exceeded: bool = False  # suspension travel beyond travel_limit

    def __post_init__(self) -> None:
        if not 0.0 <= self.max_late_share <= 1.0:
            raise ValueError(f"max_late_share must be in [0, 1], got {self.max_late_share!r}")
        if self.max_fallback_steps < 0:
            raise ValueError(f"max_fallback_steps must be >= 0, got {self.max_fallback_steps!r}")


@dataclass(frozen=True)
class RunCounters:
    """What the plant counted over a run."""

    steps: int
    expected_steps: int
    late_commands: int = 0
    fallback_steps: int = 0
    held_steps: int = 0
    clipped_commands: int = 0
    road_missing_steps: int = 0
    rejected_commands: int = 0
    road_lost: bool = False
    tripped: bool = False  # the deadline trip cut the controller off (DeadlineTrip)
    limit_exceeded: bool = False
    diverged: bool = False
    foreign_traffic: bool = False  # another run's messages: the run stopped
    # one reason per input cut off because a second publisher appeared on it (SinglePublisher)
    foreign_publishers: tuple[str, ...] = ()
    max_abs_travel: float = 0.0
    # topics whose readers (a recorder) had not acknowledged every message when the run ended:
    # the bag of the run would lack them
    unacknowledged: tuple[str, ...] = ()
    detail: dict[str, str] = field(default_factory=dict)  # reason texts from the monitors

    @property
    def late_share(self) -> float:
        """Late commands per step [1] (0 for a run without steps)."""
        return self.late_commands / self.steps if self.steps else 0.0


@dataclass(frozen=True)
class Verdict:
    """A run's verdict: valid or not, how it ended (``status``) and every reason it is not valid."""

    valid: bool
    status: str  # done | diverged | interrupted | foreign_traffic
    reasons: tuple[str, ...]

    def as_dict(self) -> dict[str, object]:
        """The verdict as plain values (JSON, the bag's metadata)."""
        return {"valid": self.valid, "status": self.status, "reasons": list(self.reasons)}


def judge(counters: RunCounters, criteria: VerdictCriteria) -> Verdict:
    """Every violated criterion, in a fixed order; valid when there is none."""
    c = counters
    reasons: list[str] = []
    if c.foreign_traffic:
        reasons.append(c.detail.get("foreign", "foreign traffic: another rig on this ROS_DOMAIN_ID"))
    reasons.extend(c.foreign_publishers)
    if c.diverged:
        reasons.append(c.detail.get("diverged", "the plant diverged"))
    if c.steps < c.expected_steps:
        reasons.append(f"stopped after {c.steps} of {c.expected_steps} steps")
    if c.road_lost:
        reasons.append(c.detail.get("road", "road samples stopped (road_timeout)"))
    if c.tripped:
        reasons.append(c.detail.get("tripped", "the controller was cut off by the deadline trip"))
    if c.limit_exceeded and not criteria.allow_limit_exceeded:
        reasons.append(c.detail.get("limit", "suspension travel beyond its limit"))
    if c.late_share > criteria.max_late_share:
        reasons.append(
            f"late commands {c.late_commands} of {c.steps} steps ({100 * c.late_share:.2f} %) > "
            f"max_late_share {100 * criteria.max_late_share:g} %"
        )
    if c.unacknowledged:
        reasons.append(c.detail.get("unacknowledged", "a reader (the recorder) had not received every "
                                    "message on " + ", ".join(c.unacknowledged) + " when the run ended"))
    # late steps are judged by max_late_share; the rest were missing or invalid commands
    unexcused = c.fallback_steps - c.late_commands
    if unexcused > criteria.max_fallback_steps:
        reasons.append(
            f"{unexcused} steps on the fallback command (missing or invalid commands) > "
            f"max_fallback_steps {criteria.max_fallback_steps}"
        )
    if c.foreign_traffic or c.foreign_publishers:
        status = "foreign_traffic"
    elif c.diverged:
        status = "diverged"
    elif c.steps < c.expected_steps:
        status = "interrupted"
    else:
        status = "done"
    return Verdict(not reasons, status, tuple(reasons))
