"""The servovalve: orifice flow factor w3, its clamped form for denominators, spool hard stop."""

from __future__ import annotations

from quarter_car_plant.elementwise import ElementOps, ops_for
from quarter_car_plant.numeric_types import Flag, FloatOrArray

W3_CLAMP = 0.5  # paper section 6: |w3| <= 0.5 is replaced by +-0.5 in every denominator

# The servo amplifier's output range [V] (unit valve gain: 1 V asks for 1 m of spool). The spool
# stops at +-1 cm; from the centre, u = 1 V drives it there in tau ln(1 / (1 - 0.01)) = 0.34 ms,
# a third of a 1 kHz period, so a larger voltage cannot change a sampled run by more than a
# fraction of one period: 1 V is where the amplifier saturates. The laws' largest commands in the
# paper cases stay below 0.4 V, so the limit is never reached on a valid run; it keeps an absurd
# (finite) command, e.g. from a law that diverged, out of the integrator.
COMMAND_LIMIT = 1.0

CommandProfile = tuple[float, ...]
"""One valve sub-command [V] per RK4 substep of a period (``QuarterCarPlant.step_profile``)."""

HeldCommand = float | CommandProfile
"""What one plant holds over a period: one voltage [V], or a profile of sub-commands."""


def flow_factor(x5: FloatOrArray, x6: FloatOrArray, p_s: float,
                ops: ElementOps[FloatOrArray] | None = None) -> FloatOrArray:
    """w3 = sgn(P_s - sgn(x6) x5) sqrt(|P_s - sgn(x6) x5|)  [Pa^0.5] (paper eq. 21).

    When |x5| > P_s the sign flips and flow reverses; sgn(0) = 0 so at x6 = 0 the
    pressure term drops out and w3 = sqrt(P_s).
    """
    ops = ops or ops_for(x5)
    d = p_s - ops.sign(x6) * x5
    # sgn(d) sqrt(|d|) with one operation fewer; copysign(0, +-0) = +-0 = sgn(0) sqrt(0)
    return ops.copysign(ops.sqrt(ops.fabs(d)), d)


def clamped_flow_factor(w3: FloatOrArray, ops: ElementOps[FloatOrArray] | None = None) -> FloatOrArray:
    """The paper's w3 for denominators: [0, 0.5] -> 0.5, [-0.5, 0) -> -0.5, else w3."""
    ops = ops or ops_for(w3)
    small = ops.fabs(w3) <= W3_CLAMP
    return ops.where(small, ops.where(w3 >= 0.0, W3_CLAMP, -W3_CLAMP), w3)


def spool_rate(x6: FloatOrArray, u: FloatOrArray, tau: FloatOrArray | float, limit: float,
               ops: ElementOps[FloatOrArray] | None = None) -> FloatOrArray:
    """x6' = (u - x6)/tau [m/s], zero while on the hard stop and pushed outward."""
    ops = ops or ops_for(x6)
    rate = (u - x6) / tau
    at_stop = ops.fabs(x6) >= limit
    if not ops.any(at_stop):
        return rate  # the common case, skipped cheaply (this is the plant's inner loop)
    # pushing outward: rate has the sign of x6 (x6 * rate > 0 since |x6| >= limit > 0)
    return ops.where(at_stop & (x6 * rate > 0.0), 0.0, rate)


def on_stop(x6: FloatOrArray, limit: float) -> Flag:
    """True where the spool sits on its hard stop (within 1e-12 m)."""
    return abs(x6) >= limit - 1e-12
