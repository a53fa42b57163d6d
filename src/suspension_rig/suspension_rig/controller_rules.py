"""The controller contract's rules, judged on what a check observed (docs/controller_contract.md).

Pure Python and numpy, no ROS: ``rig check-controller`` (``controller_check``) records every
state it sent or saw and every command that came back, with its arrival time, and hands them
here as ``Phase`` records; each rule gives a ``RuleResult`` (PASS, or FAIL with one line saying
what was expected and what came).

Answers are paired with states **by arrival** where one state is in flight at a time (the
lockstep phase: the next state goes out only after an answer or a timeout), so a controller that
breaks one rule (a wrong echo, say) is not also blamed for the states the plant could not match
to it. The deadline is judged by arrival too: the time from a state to the controller's next
command, whatever it says.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

RULES = ("echo_run_id", "echo_state_step", "declared_delay", "finite_within_limit",
         "answers_every_state", "skipped_state", "parameter_free_start", "deadline")


# latency pairs answers by their echo when at least this share of the answered steps echo a
# state (stamp and step); else by arrival
ECHOED_SHARE = 0.9


@dataclass(frozen=True)
class StateSeen:
    step: int
    stamp_ns: int
    at: float  # [s] arrival (or send) time on the checker's monotonic clock


@dataclass(frozen=True)
class CommandSeen:
    state_step: int
    stamp_ns: int
    run_id: str
    voltage: float
    profile: tuple[float, ...]
    pipeline_steps: int
    controller: str
    at: float  # [s] arrival time on the checker's monotonic clock


@dataclass(frozen=True)
class Phase:
    """One run of the check: its states in order and the commands that came, as observed."""

    name: str  # lockstep | realtime
    run_id: str
    rate_hz: float
    pipeline_steps: int  # the plant's d
    substeps: int
    command_limit: float  # [V]
    states: tuple[StateSeen, ...]
    commands: tuple[CommandSeen, ...]
    one_in_flight: bool = False  # the next state went out only after an answer or a timeout
    skipped_step: int | None = None  # a state the check never sent
    deadline: float = math.nan  # [s] realtime: a command later than this after its state is late

    @property
    def period(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class RuleResult:
    rule: str
    passed: bool
    detail: str = ""  # FAIL: "<phase>: expected ..., got ..."; SKIP: why it could not be judged
    judged: bool = True  # False: the observations could not show it either way (SKIP, not a pass)

    @property
    def verdict(self) -> str:
        return "SKIP" if not self.judged else ("PASS" if self.passed else "FAIL")

    def line(self) -> str:
        return f"{self.verdict} {self.rule}" + (f": {self.detail}" if self.detail else "")


@dataclass(frozen=True)
class Latency:
    """Arrival latencies of one phase [s] and the late share against its deadline."""

    p50: float
    p99: float
    max: float
    late_share: float
    samples: int
    late: int = 0
    values: tuple[float, ...] = field(default=(), repr=False)


def _windows(phase: Phase) -> list[tuple[StateSeen, list[CommandSeen]]]:
    """Each state with the commands that arrived after it and before the next state."""
    times = [c.at for c in phase.commands]
    out = []
    for i, state in enumerate(phase.states):
        end = phase.states[i + 1].at if i + 1 < len(phase.states) else math.inf
        lo, hi = bisect_right(times, state.at), bisect_right(times, end)
        out.append((state, list(phase.commands[lo:hi])))
    return out


def _fail(rule: str, failures: list[str]) -> RuleResult:
    return RuleResult(rule, not failures, "; ".join(failures))


def echo_run_id(phases: Sequence[Phase]) -> RuleResult:
    failures = []
    for p in phases:
        wrong = [c for c in p.commands if c.run_id != p.run_id]
        if wrong:
            failures.append(f"{p.name}: expected run_id {p.run_id!r} (the state's), got {wrong[0].run_id!r} "
                            f"({len(wrong)} of {len(p.commands)} commands, first answering state_step "
                            f"{wrong[0].state_step})")
    return _fail("echo_run_id", failures)


def echo_state_step(phases: Sequence[Phase]) -> RuleResult:
    failures = []
    for p in phases:
        if p.one_in_flight:
            wrong = [(s, c) for s, cs in _windows(p) for c in cs
                     if c.state_step != s.step or c.stamp_ns != s.stamp_ns]
            count = sum(len(cs) for _s, cs in _windows(p))
            if wrong:
                s, c = wrong[0]
                failures.append(f"{p.name}: expected state_step {s.step} and stamp {s.stamp_ns} ns "
                                f"(the state "
                                f"answered), got state_step {c.state_step} and stamp {c.stamp_ns} ns "
                                f"({len(wrong)} of {count} commands)")
            continue
        stamps = {s.step: s.stamp_ns for s in p.states}
        wrong_c = [c for c in p.commands if stamps.get(c.state_step) != c.stamp_ns]
        if wrong_c:
            c = wrong_c[0]
            expected = (f"stamp {stamps[c.state_step]} ns" if c.state_step in stamps
                        else "the step of a state the plant published")
            failures.append(f"{p.name}: expected {expected} for state_step {c.state_step}, got "
                            f"stamp {c.stamp_ns} ns ({len(wrong_c)} of {len(p.commands)} commands)")
    return _fail("echo_state_step", failures)


def declared_delay(phases: Sequence[Phase]) -> RuleResult:
    failures = []
    for p in phases:
        wrong = [c for c in p.commands if c.pipeline_steps not in (0, p.pipeline_steps)]
        if wrong:
            failures.append(f"{p.name}: expected pipeline_steps 0 or the plant's {p.pipeline_steps}, got "
                            f"{wrong[0].pipeline_steps} ({len(wrong)} of {len(p.commands)} commands)")
    return _fail("declared_delay", failures)


def _command_problem(c: CommandSeen, p: Phase) -> str:
    values = (c.voltage, *c.profile)
    if not all(math.isfinite(v) for v in values):
        where = " (profile with a non-finite entry)" if c.profile else ""
        return f"a finite command, got {c.voltage!r} V{where}"
    if c.profile and len(c.profile) != p.substeps:
        return f"a profile of {p.substeps} sub-commands (the plant's substeps) or none, got {len(c.profile)}"
    worst = max(abs(v) for v in values)
    if worst > p.command_limit:
        return f"|u| <= {p.command_limit:g} V (the amplifier's limit), got {worst:g} V"
    return ""


def finite_within_limit(phases: Sequence[Phase]) -> RuleResult:
    failures = []
    for p in phases:
        problems = [(c, _command_problem(c, p)) for c in p.commands]
        bad = [(c, why) for c, why in problems if why]
        if bad:
            c, why = bad[0]
            failures.append(f"{p.name}: expected {why} ({len(bad)} of {len(p.commands)} commands, first "
                            f"answering state_step {c.state_step})")
    return _fail("finite_within_limit", failures)


def answers_every_state(phases: Sequence[Phase]) -> RuleResult:
    failures = []
    for p in phases:
        if not p.one_in_flight:
            continue  # in flight by the dozen (realtime): the deadline rule judges those
        # the first state is parameter_free_start's
        unanswered = [s.step for s, cs in _windows(p)[1:] if not cs]
        if unanswered:
            failures.append(f"{p.name}: expected an answer to each of {len(p.states)} states, got none to "
                            f"{len(unanswered)} (first: state {unanswered[0]})")
    return _fail("answers_every_state", failures)


def skipped_state(phases: Sequence[Phase]) -> RuleResult:
    failures = []
    for p in phases:
        if p.skipped_step is None:
            continue
        gap = p.skipped_step
        windows = {s.step: cs for s, cs in _windows(p)}
        after = [k for k in sorted(windows) if k > gap][:5]
        silent = [k for k in after if not windows[k]]
        if not after or silent:
            failures.append(f"{p.name}: expected answers to the states after skipped state {gap}, "
                            f"got none to "
                            f"state {silent[0] if silent else gap + 1}")
        # once the next state went out, nothing may answer the one it never got (a controller
        # counting states instead of echoing them would); before, an off-by-one echo is echo_state_step's
        resumed = next((s.at for s in p.states if s.step > gap), math.inf)
        answered_gap = [c for c in p.commands if c.state_step == gap and c.at > resumed]
        if answered_gap:
            failures.append(f"{p.name}: expected no answer to state {gap} (never sent), got "
                            f"{len(answered_gap)} command(s) with state_step {gap} after state {gap + 1}")
    return _fail("skipped_state", failures)


def parameter_free_start(phases: Sequence[Phase]) -> RuleResult:
    failures = []
    for p in phases:
        # an answer before the second state: the plant holds that state until the first is
        # answered (the start-up handshake). Not "after the first state" where the check only
        # watches (realtime): the controller's answer can reach the observer before the state does
        start = p.states[0].at if p.states and p.one_in_flight else -math.inf
        end = p.states[1].at if len(p.states) > 1 else math.inf
        if not any(start < c.at < end for c in p.commands):
            first = p.states[0].step if p.states else 0
            failures.append(f"{p.name} (run {p.run_id}, {p.rate_hz:g} Hz, nothing set on the controller): "
                            f"expected an answer to its first state {first}, got none")
    return _fail("parameter_free_start", failures)


def latency(phase: Phase) -> Latency:
    """From each state to its answer [s], the start-up handshake and the last d + 1 states (the
    plant stops there) left out.

    The answer is the first command echoing the state (a state never answered counts as late:
    the plant had nothing for it); for a controller whose echoes do not name the states it
    answers (echo_state_step's failure), the controller's next command by arrival instead.
    """
    stamps = {s.step: s.stamp_ns for s in phase.states}
    answered: dict[int, float] = {}
    for c in phase.commands:
        if stamps.get(c.state_step) == c.stamp_ns:
            answered.setdefault(c.state_step, c.at)
    steps_named = len({c.state_step for c in phase.commands})
    by_echo = bool(phase.commands) and len(answered) >= ECHOED_SHARE * steps_named
    times = [c.at for c in phase.commands]
    values = []
    states = phase.states[1:len(phase.states) - (phase.pipeline_steps + 1)]
    for s in states:
        if by_echo:
            values.append(answered[s.step] - s.at if s.step in answered else math.inf)
            continue
        i = bisect_right(times, s.at)
        values.append(times[i] - s.at if i < len(times) else math.inf)
    arr = np.asarray(values, dtype=float)
    if not arr.size:
        return Latency(math.nan, math.nan, math.nan, math.nan, 0)
    late = int(np.sum(arr > phase.deadline)) if math.isfinite(phase.deadline) else 0
    finite = arr[np.isfinite(arr)]  # percentiles of the answers that came; the never answered are late
    if not finite.size:
        return Latency(math.inf, math.inf, math.inf, late / arr.size, int(arr.size), late)
    return Latency(float(np.percentile(finite, 50)), float(np.percentile(finite, 99)), float(finite.max()),
                   late / arr.size, int(arr.size), late, tuple(float(v) for v in arr))


def deadline(phases: Sequence[Phase], max_late_share: float) -> RuleResult:
    failures = []
    for p in phases:
        if not math.isfinite(p.deadline):
            continue
        lat = latency(p)
        if not lat.samples:
            return RuleResult("deadline", False, f"{p.name}: the run ended after {len(p.states)} states, "
                              "too few "
                              "to judge", judged=False)
        if lat.late_share > max_late_share:
            failures.append(f"{p.name}: expected at most {100 * max_late_share:g} % of the commands "
                            f"later than "
                            f"{1e3 * p.deadline:.3g} ms after their state, got {100 * lat.late_share:.1f} % "
                            f"({lat.late} of {lat.samples}; p50 {1e3 * lat.p50:.3g} ms, max "
                            f"{1e3 * lat.max:.3g} ms)")
    return _fail("deadline", failures)


def check_all(phases: Sequence[Phase], max_late_share: float) -> list[RuleResult]:
    """Every rule of the contract, in the order of ``RULES``."""
    return [echo_run_id(phases), echo_state_step(phases), declared_delay(phases), finite_within_limit(phases),
            answers_every_state(phases), skipped_state(phases), parameter_free_start(phases),
            deadline(phases, max_late_share)]


def fidelity(run: Sequence[float], reference: Sequence[float]) -> float:
    """RMS of the difference over the RMS of the reference (0 = the same), on their common length."""
    n = min(len(run), len(reference))
    a = np.asarray(run[:n], dtype=float)
    b = np.asarray(reference[:n], dtype=float)
    scale = float(np.sqrt(np.mean(b * b))) if n else 0.0
    if not n or scale == 0.0:
        return math.nan
    return float(np.sqrt(np.mean((a - b) ** 2)) / scale)
