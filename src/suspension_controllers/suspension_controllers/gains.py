"""Typed, validated gains of the control laws and the named gain sets.

Each law has a frozen dataclass of gains. Every field is declared with ``gain(...)``, which puts
its ``parameter_schema.spec.ParamSpec`` (unit, one-line doc, lower bound from the constraint
``positive`` or ``non_negative``, upper bound and its reason) beside the field, so the ROS node
can declare one parameter per field (``<controller>.<field>``, e.g. ``ii.p1``) with range and
description by renaming the spec, and invalid values are rejected with a message that names the
gain.

Named gain sets (``GAIN_SETS``), the same names for every law:

- ``paper``: the paper's section 6 gains, with b3 = b4 = 0 (no nonlinear damping). The paper
  prints b3 = b4 = 0.01, but with h3, h4 the exact coefficients of r that makes b h^2 of order
  1e3 to 1e15 1/s and the loop cannot be simulated (docs/model.md section 4; measured in
  docs/controllers.md). Adaptive I&I k = 20 1/m and tuning-function Gamma = 1e10 1/m^2 are the
  rig's choices (the paper gives none; docs/model.md section 1).
- ``paper_literal``: ``paper`` with b3 = b4 = 0.01, as printed.
- ``rig_1khz``: gains that stay stable in a 1 kHz loop with zero-order hold and one extra
  sample of command delay (study: tools/rig_gain_study.py, docs/controllers.md).

Every gain also has an upper bound (``maximum``, with its reason in ``bound_reason``): beyond it a
value means nothing the rig can run (a rate faster than any sampling, a length beyond any state),
so a typo such as 1e308 is refused where it is set. The bounds come from the laws' structure and
the rig's scales (the ``*_MAX`` constants below); docs/parameters.md lists each with its reason.
Within them a law can still overflow on a given state (all four step gains at 1e6 1/s do on a
state with centimetres of error): the controller node therefore also runs a changed law once on
its current state before it accepts the change (controller_node, ``_trial``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

from parameter_schema.spec import ParamSpec, field_specs, spec_field

POSITIVE = "positive"
NON_NEGATIVE = "non_negative"
CONSTRAINTS = (POSITIVE, NON_NEGATIVE)

# Upper bounds of the gains, from the laws' structure and the rig's scales.
# [1/s] every rate of a law (filter rates, step gains c_i, I&I poles p_i): the rig samples at
# rate_hz <= 1e6 Hz, and a pole faster than the fastest sampling cannot be held by a sampled
# loop (p Ts > 1); a faster one is no gain the rig can run
RATE_MAX = 1.0e6
RATE_BOUND = "a rate above the rig's fastest sample rate (rate_hz <= 1e6 Hz) cannot be sampled"
# [m] lengths of the filter's phi: |x1|, |x3| beyond 1 m stop the run (validity monitor), so a
# dead band or scale beyond 1 m only makes the filter linear; nothing larger means anything
LENGTH_MAX = 1.0
LENGTH_BOUND = "the states stay within 1 m (the validity monitor's bound): a longer length changes nothing"
# nonlinear damping b3 h3^2, b4 h4^2: the paper's printed 0.01 already makes b h^2 1e3..1e15 1/s
# (too stiff to simulate, docs/controllers.md); a larger b only makes it stiffer
DAMPING_MAX = 0.01
DAMPING_BOUND = "the paper's 0.01 already makes b h^2 up to 1e15 1/s (too stiff); more is only stiffer"
# [1/m] the I&I estimator's z' = -k |s| z: k |s| is a rate, with |s| up to about 1
ESTIMATOR_GAIN_MAX = RATE_MAX
ESTIMATOR_BOUND = "k |s| is a rate (|s| up to about 1): bounded as the rates are"
# [1/m^2] the tuning function's Gamma: the estimate's rate is proportional to it; four decades
# above the spec's 1e10 is a bound of scale (a typo such as 1e308 is refused), and the trial
# evaluation at set time (controller_node) checks that the law still gives a finite command
ADAPTATION_GAIN_MAX = 1.0e14
ADAPTATION_BOUND = "four decades above the spec's Gamma = 1e10 (thetahat's rate is proportional to it)"


def gain(default: float, unit: str, doc: str, constraint: str = POSITIVE, maximum: float = RATE_MAX,
         bound_reason: str = RATE_BOUND) -> Any:
    """A gains dataclass field: its ``ParamSpec`` has the lower bound 0 (strict for ``POSITIVE``)
    and the inclusive upper bound ``maximum`` with its reason. Typed ``Any`` like ``dataclasses.field``.
    """
    if constraint not in CONSTRAINTS:
        raise ValueError(f"gain constraint must be one of {', '.join(CONSTRAINTS)}, got {constraint!r}")
    return spec_field(float(default), unit, doc, minimum=0.0, exclusive_minimum=constraint == POSITIVE,
                      maximum=maximum, maximum_reason=bound_reason)


def constraint_of(spec: ParamSpec) -> str:
    """``POSITIVE`` (> 0) or ``NON_NEGATIVE`` (>= 0): the lower bound of a gain's spec in words."""
    return POSITIVE if spec.exclusive_minimum else NON_NEGATIVE


@dataclass(frozen=True)
class ControllerGains:
    """Base of the gain dataclasses: validation, replace, named sets, field descriptions."""

    # set name -> changes from the class defaults (the defaults are the ``paper`` set)
    SETS: ClassVar[Mapping[str, Mapping[str, float]]] = {}

    def __post_init__(self) -> None:
        for spec in self.fields():
            value = getattr(self, spec.name)
            label = f"gain {type(self).__name__}.{spec.name}"
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{label} must be a number, got {value!r}")
            reason = spec.validate(value, label)  # finite, then the bounds of gain(...)
            if reason:
                raise ValueError(reason)
            object.__setattr__(self, spec.name, float(value))

    @classmethod
    def fields(cls) -> tuple[ParamSpec, ...]:
        """One spec per gain, named after its field (unit, description, bounds, default)."""
        return field_specs(cls)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_set(cls, gain_set: str = "paper", **overrides: float) -> "ControllerGains":
        """The named set, with some gains overridden; unknown set or gain -> ValueError."""
        if gain_set not in GAIN_SETS:
            raise ValueError(f"unknown gain set {gain_set!r}; valid gain sets: {', '.join(GAIN_SETS)}")
        values = dict(cls.SETS.get(gain_set, {}))
        values.update(overrides)
        return cls().replace(**values)

    def replace(self, **changes: float) -> "ControllerGains":
        """A validated copy with some gains changed; unknown names -> ValueError listing valid ones."""
        unknown = sorted(set(changes) - set(self.field_names()))
        if unknown:
            raise ValueError(
                f"unknown gain(s) {', '.join(unknown)} for {type(self).__name__}; "
                f"valid gains: {', '.join(self.field_names())}"
            )
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


# --- gain dataclasses (paper section 6 values as defaults) -----------------------------------


@dataclass(frozen=True)
class TargetGains(ControllerGains):
    """The nonlinear filter and steps 1-2 shared by backstepping and the I&I target."""

    eps0: float = gain(1.5, "1/s", "filter base rate eps_0 in e = eps_0 + kappa_1 phi(zeta)")
    kappa1: float = gain(0.0125, "1/s", "filter gain kappa_1 on phi(zeta) (0: linear filter)", NON_NEGATIVE)
    m1: float = gain(0.055, "m", "dead band of phi: phi = 0 for |zeta| <= m_1", NON_NEGATIVE,
                     LENGTH_MAX, LENGTH_BOUND)
    m2: float = gain(0.005, "m", "scale of phi outside the dead band: ((|zeta| - m_1)/m_2)^4", POSITIVE,
                     LENGTH_MAX, LENGTH_BOUND)
    c1: float = gain(200.0, "1/s", "step 1 gain c_1 (z1 = x1 - xb)")
    c2: float = gain(200.0, "1/s", "step 2 gain c_2 (z2 = x2 - alpha1)")


@dataclass(frozen=True)
class PassiveGains(ControllerGains):
    """The passive law u = 0 has no gains."""


@dataclass(frozen=True)
class ZeroForceGains(ControllerGains):
    """Zero-force law: the actuator holds P_L near 0 so mainly K_a, C_a act (not in the paper).

    The road disturbs the flow loop (h4 r); higher c3, c4 hold the force closer to zero, but
    the loop must stay stable at the sample rate (1 kHz with delay: 500).
    """

    c3: float = gain(1000.0, "1/s", "pressure loop gain: z3 = mu x5 decays at c3")
    c4: float = gain(1000.0, "1/s", "flow loop gain: z4 = q - alpha3 decays at c4")


@dataclass(frozen=True)
class BacksteppingGains(TargetGains):
    """Backstepping, paper eq. 25-26 (docs/model.md section 4)."""

    c3: float = gain(200.0, "1/s", "step 3 gain c_3 (z3 = mu (x5 - F_d/A))")
    c4: float = gain(200.0, "1/s", "step 4 gain c_4 (z4 = x6 w3 - alpha3)")
    b3: float = gain(0.0, "s m^2/Pa^2", "nonlinear damping b_3 h_3^2 on z3 (paper: 0.01)", NON_NEGATIVE,
                     DAMPING_MAX, DAMPING_BOUND)
    b4: float = gain(0.0, "s/Pa", "nonlinear damping b_4 h_4^2 on z4 (paper: 0.01)", NON_NEGATIVE,
                     DAMPING_MAX, DAMPING_BOUND)


@dataclass(frozen=True)
class ImmersionInvarianceGains(TargetGains):
    """I&I, paper eq. 28-37 (docs/model.md section 5)."""

    p1: float = gain(1200.0, "1/s", "off-manifold pole -p_1 (eta1'' + (p1+p2) eta1' + p1 p2 eta1 = 0)")
    p2: float = gain(1200.0, "1/s", "off-manifold pole -p_2")


@dataclass(frozen=True)
class AdaptiveImmersionInvarianceGains(BacksteppingGains):
    """Adaptive I&I, paper eq. 38-39 (docs/model.md section 6): backstepping gains plus k."""

    k: float = gain(20.0, "1/m", "I&I estimator gain k in beta1 = k sgn(-s) x5; z' = -k|s| z", POSITIVE,
                    ESTIMATOR_GAIN_MAX, ESTIMATOR_BOUND)


@dataclass(frozen=True)
class AdaptiveBacksteppingGains(BacksteppingGains):
    """Tuning-function adaptive backstepping, paper eq. 27 (docs/model.md section 7)."""

    adaptation_gain: float = gain(1e10, "1/m^2", "tuning-function gain Gamma in mu thetahat' = Gamma tau4",
                                  POSITIVE, ADAPTATION_GAIN_MAX, ADAPTATION_BOUND)


GAIN_SETS: dict[str, str] = {
    "paper": "paper section 6 gains with b3 = b4 = 0 (the practical variant, docs/model.md section 4)",
    "paper_literal": "paper section 6 gains as printed, b3 = b4 = 0.01 (too stiff to simulate)",
    "rig_1khz": "stable at 1 kHz with zero-order hold and one extra sample of delay",
}

_PAPER_LITERAL = {"b3": 0.01, "b4": 0.01}
# rig_1khz: chosen by tools/rig_gain_study.py (docs/controllers.md, "The rig_1khz gain set").
# A faster filter (eps0 = 10) and softer steps 1-2 (c1 = c2 = 50) keep the spool off its stop
# on the bump and keep the wheel-hop mode damped when alpha is off by 5 %; the I&I poles sit
# at 300 rad/s (p Ts = 0.3 at 1 kHz).
_RIG_1KHZ_TARGET = {"eps0": 10.0, "c1": 50.0, "c2": 50.0}
_RIG_1KHZ_BACKSTEPPING = {**_RIG_1KHZ_TARGET, "c3": 200.0, "c4": 200.0}

ZeroForceGains.SETS = {"rig_1khz": {"c3": 500.0, "c4": 500.0}}
BacksteppingGains.SETS = {"paper_literal": _PAPER_LITERAL, "rig_1khz": _RIG_1KHZ_BACKSTEPPING}
ImmersionInvarianceGains.SETS = {"rig_1khz": {**_RIG_1KHZ_TARGET, "p1": 300.0, "p2": 300.0}}
AdaptiveImmersionInvarianceGains.SETS = BacksteppingGains.SETS
AdaptiveBacksteppingGains.SETS = BacksteppingGains.SETS


def gain_set_names() -> tuple[str, ...]:
    return tuple(GAIN_SETS)
