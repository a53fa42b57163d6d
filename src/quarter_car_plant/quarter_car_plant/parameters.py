"""Physical parameters of the quarter-car and its servovalve (docs/model.md section 1), validated."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

PSI_TO_PA = 6895.0  # 1500 psi taken as 10 342 500 Pa, i.e. 6895 Pa/psi (docs/model.md section 1)


@dataclass(frozen=True)
class PlantParameters:
    """Quarter-car, hydraulic actuator and servovalve, SI units throughout.

    Every field must be finite; masses, stiffnesses, tau, the supply pressure, the piston
    area, mu and the limits must be positive; damping and leakage may be zero.
    """

    m_b: float = field(default=290.0, metadata={"unit": "kg", "doc": "quarter body mass"})
    m_us: float = field(default=59.0, metadata={"unit": "kg", "doc": "wheel and axle mass"})
    k_a: float = field(default=16812.0, metadata={"unit": "N/m", "doc": "suspension spring"})
    c_a: float = field(default=1000.0, metadata={"unit": "N s/m", "doc": "suspension damper"})
    k_t: float = field(default=190000.0, metadata={"unit": "N/m", "doc": "tyre stiffness"})
    alpha: float = field(default=4.515e13, metadata={"unit": "N/m^5", "doc": "4 beta_e / V_t"})
    beta: float = field(default=1.0, metadata={"unit": "1/s", "doc": "alpha C_tp (leakage)"})
    gamma: float = field(
        default=1.545e9, metadata={"unit": "N/(m^2.5 kg^0.5)", "doc": "alpha C_d w sqrt(1/rho)"}
    )
    tau: float = field(default=1.0 / 30.0, metadata={"unit": "s", "doc": "servovalve time constant"})
    p_s: float = field(default=1500.0 * PSI_TO_PA, metadata={"unit": "Pa", "doc": "supply pressure"})
    area: float = field(default=3.35e-4, metadata={"unit": "m^2", "doc": "piston area A"})
    mu: float = field(default=1e-7, metadata={"unit": "1", "doc": "pressure scaling in the integrator"})
    spool_limit: float = field(default=0.01, metadata={"unit": "m", "doc": "spool hard stop |x6|"})
    travel_limit: float = field(
        default=0.08, metadata={"unit": "m", "doc": "suspension travel limit (reported, not a stop)"}
    )

    _NON_NEGATIVE = ("c_a", "beta")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"PlantParameters.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"PlantParameters.{f.name} must be finite, got {value!r}")
            if f.name in self._NON_NEGATIVE:
                if value < 0.0:
                    raise ValueError(f"PlantParameters.{f.name} must be >= 0, got {value!r}")
            elif value <= 0.0:
                raise ValueError(f"PlantParameters.{f.name} must be > 0, got {value!r}")
            # ints are accepted but stored as floats, so batch stacking and equality behave
            object.__setattr__(self, f.name, float(value))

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
        return {
            f.name: (f.metadata["unit"], f.metadata["doc"]) for f in dataclasses.fields(PlantParameters)
        }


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
