"""Physical parameters of the quarter-car and its servovalve (docs/model.md section 1), validated."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from parameter_schema.spec import field_specs, spec_field

PSI_TO_PA = 6895.0  # 1500 psi taken as 10 342 500 Pa, i.e. 6895 Pa/psi (docs/model.md section 1)
# the lower bound of a field's spec: a physical quantity that must be > 0, or one that may be zero
POSITIVE = {"minimum": 0.0, "exclusive_minimum": True}
NON_NEGATIVE = {"minimum": 0.0}


@dataclass(frozen=True)
class PlantParameters:
    """Quarter-car, hydraulic actuator and servovalve, SI units throughout.

    Every field must be finite; masses, stiffnesses, tau, the supply pressure, the piston
    area, mu and the limits must be positive; damping and leakage may be zero.
    """

    m_b: float = spec_field(290.0, "kg", "quarter body mass", **POSITIVE)
    m_us: float = spec_field(59.0, "kg", "wheel and axle mass", **POSITIVE)
    k_a: float = spec_field(16812.0, "N/m", "suspension spring", **POSITIVE)
    c_a: float = spec_field(1000.0, "N s/m", "suspension damper", **NON_NEGATIVE)
    k_t: float = spec_field(190000.0, "N/m", "tyre stiffness", **POSITIVE)
    alpha: float = spec_field(4.515e13, "N/m^5", "4 beta_e / V_t", **POSITIVE)
    beta: float = spec_field(1.0, "1/s", "alpha C_tp (leakage)", **NON_NEGATIVE)
    gamma: float = spec_field(1.545e9, "N/(m^2.5 kg^0.5)", "alpha C_d w sqrt(1/rho)", **POSITIVE)
    tau: float = spec_field(1.0 / 30.0, "s", "servovalve time constant", **POSITIVE)
    p_s: float = spec_field(1500.0 * PSI_TO_PA, "Pa", "supply pressure", **POSITIVE)
    area: float = spec_field(3.35e-4, "m^2", "piston area A", **POSITIVE)
    mu: float = spec_field(1e-7, "1", "pressure scaling in the integrator", **POSITIVE)
    spool_limit: float = spec_field(0.01, "m", "spool hard stop |x6|", **POSITIVE)
    travel_limit: float = spec_field(0.08, "m", "suspension travel limit (reported, not a stop)", **POSITIVE)

    def __post_init__(self) -> None:
        for spec in field_specs(type(self)):
            value = getattr(self, spec.name)
            label = f"PlantParameters.{spec.name}"
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"{label} must be a number, got {value!r}")
            reason = spec.validate(value, label)  # finite, then > 0 (or >= 0 where zero is physical)
            if reason:
                raise ValueError(reason)
            # ints are accepted but stored as floats, so batch stacking and equality behave
            object.__setattr__(self, spec.name, float(value))

    @property
    def theta(self) -> float:
        """theta = alpha A, the parameter the adaptive laws estimate [Pa s/m... i.e. N/m^3]."""
        return self.alpha * self.area

    def with_alpha_scale(self, scale: float) -> "PlantParameters":
        """A copy with alpha multiplied by ``scale`` (the paper's +-5 % cases)."""
        return dataclasses.replace(self, alpha=self.alpha * float(scale))

    def replace(self, **changes: Any) -> "PlantParameters":
        """A validated copy with some fields changed; unknown names are an error."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = set(changes) - names
        if unknown:
            raise ValueError(
                f"unknown plant parameter(s): {', '.join(sorted(unknown))}; known: {', '.join(sorted(names))}"
            )
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "PlantParameters":
        return cls().replace(**dict(values))

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @staticmethod
    def field_docs() -> dict[str, tuple[str, str]]:
        """name -> (unit, description), for parameter descriptors and docs."""
        return {spec.name: (spec.unit, spec.description) for spec in field_specs(PlantParameters)}


class StackedParameters:
    """Plant parameters with one value per batch member (arrays of shape (N,)); ``mu``, ``p_s``
    and the limits are shared by the batch (floats)."""

    m_b: np.ndarray
    m_us: np.ndarray
    k_a: np.ndarray
    c_a: np.ndarray
    k_t: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    tau: np.ndarray
    area: np.ndarray
    p_s: float
    mu: float
    spool_limit: float
    travel_limit: float

    def __init__(self, members: Sequence[PlantParameters]):
        if not members:
            raise ValueError("a batch needs at least one parameter set")
        self.size = len(members)
        for f in dataclasses.fields(PlantParameters):
            setattr(self, f.name, np.array([getattr(m, f.name) for m in members], dtype=float))
        for name in ("mu", "p_s", "spool_limit", "travel_limit"):
            values = getattr(self, name)
            # these enter comparisons and scalings that must be shared by the whole batch
            if not np.all(values == values[0]):
                raise ValueError(f"{name} must be the same for every batch member")
            setattr(self, name, float(values[0]))

    @property
    def theta(self) -> np.ndarray:
        theta: np.ndarray = self.alpha * self.area
        return theta


# What the model's equations take: one plant (floats) or a batch (arrays, shared mu/p_s/limits).
ModelParameters = PlantParameters | StackedParameters
