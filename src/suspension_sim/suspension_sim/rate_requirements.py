"""The control rate each law needs with the paper's gains, as the rate study measured it.

The paper's gains were designed for a continuous-time loop; sampled by a zero-order hold they keep
the paper's response only from a certain rate on (for I&I, p1 Ts < 1: 1200 1/s needs Ts < 0.83 ms).
``./rig rate-study --gain-set paper --compensation profile`` finds these rates
(docs/results/rate_study/rate_study.md, "Required rate"); a test checks that this table still
equals what the committed study found, so a changed study cannot leave it behind.
"""

from __future__ import annotations

# the gain set the table holds for; other sets (rig_1khz) are tuned for the rate they name
PAPER_GAIN_SET = "paper"

# (controller, extra samples of delay: 0 or 1, compensation) -> the lowest studied rate [Hz] from
# which every faster one keeps the 20 kHz reference's RMS within 5 % and peak within 10 %
PAPER_GAINS_REQUIRED_RATE_HZ: dict[tuple[str, int, str], float] = {
    ("adaptive_backstepping", 0, "none"): 4000.0,
    ("adaptive_backstepping", 1, "none"): 10000.0,
    ("adaptive_backstepping", 1, "profile"): 500.0,
    ("adaptive_ii", 0, "none"): 2000.0,
    ("adaptive_ii", 1, "none"): 5000.0,
    ("adaptive_ii", 1, "profile"): 500.0,
    ("backstepping", 0, "none"): 4000.0,
    ("backstepping", 1, "none"): 2000.0,
    ("backstepping", 1, "profile"): 500.0,
    ("ii", 0, "none"): 2000.0,
    ("ii", 1, "none"): 4000.0,
    ("ii", 1, "profile"): 500.0,
}


def required_rate_hz(controller: str, gain_set: str, delay_steps: int, compensation: str) -> float | None:
    """The rate the study found this law needs, or None where it has no figure (another gain set,
    a law or compensation it did not study, more than one sample of delay: the need only grows)."""
    if gain_set != PAPER_GAIN_SET or delay_steps > 1:
        return None
    return PAPER_GAINS_REQUIRED_RATE_HZ.get((controller, delay_steps, compensation))


def under_rated_warning(controller: str, gain_set: str, rate_hz: float, delay_steps: int,
                        compensation: str) -> str | None:
    """One line when ``rate_hz`` is below what the study found these gains need, else None."""
    needed = required_rate_hz(controller, gain_set, delay_steps, compensation)
    if needed is None or rate_hz >= needed:
        return None
    delay = f", {delay_steps} sample of delay, compensation {compensation}" if delay_steps else ""
    return (f"warning: the {gain_set!r} gains of {controller} need >= {needed / 1000:g} kHz{delay} "
            f"(docs/results/rate_study); at {rate_hz:g} Hz expect a response far from the paper's "
            "(use --gain-set rig_1khz, a faster --rate-hz, or --compensation profile with a delay)")
