"""Physical parameters of the quarter-car and its servovalve (docs/model.md section 1), validated."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping, Protocol, Sequence, TypeVar

import numpy as np

from quarter_car_plant.numeric_types import FloatArray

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

    def replace(self, **changes: float) -> "PlantParameters":
        """A validated copy with some fields changed; unknown names are an error."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = set(changes) - names
        if unknown:
            raise ValueError(
                f"unknown plant parameter(s): {', '.join(sorted(unknown))}; known: {', '.join(sorted(names))}"
            )
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, values: Mapping[str, float]) -> "PlantParameters":
        """The nominal parameters with the fields named in ``values`` changed (validated)."""
        return cls().replace(**dict(values))

    def as_dict(self) -> dict[str, float]:
        """Every field by name [SI]."""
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

    m_b: FloatArray
    m_us: FloatArray
    k_a: FloatArray
    c_a: FloatArray
    k_t: FloatArray
    alpha: FloatArray
    beta: FloatArray
    gamma: FloatArray
    tau: FloatArray
    area: FloatArray
    p_s: float
    mu: float
    spool_limit: float
    travel_limit: float

    def __init__(self, members: Sequence[PlantParameters]) -> None:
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
    def theta(self) -> FloatArray:
        """theta = alpha A of every member [N/m^3]."""
        theta: FloatArray = self.alpha * self.area
        return theta


_Value_co = TypeVar("_Value_co", float, FloatArray, covariant=True)


class ModelParameters(Protocol[_Value_co]):
    """What the model's equations read: one plant's floats (``PlantParameters``, a
    ``ModelParameters[float]``, usable with arrays too) or a batch's arrays
    (``StackedParameters``, a ``ModelParameters[FloatArray]``); ``mu``, ``p_s`` and the limits are
    floats shared by a batch."""

    @property
    def m_b(self) -> _Value_co | float:
        """Quarter body mass [kg]."""

    @property
    def m_us(self) -> _Value_co | float:
        """Wheel and axle mass [kg]."""

    @property
    def k_a(self) -> _Value_co | float:
        """Suspension spring [N/m]."""

    @property
    def c_a(self) -> _Value_co | float:
        """Suspension damper [N s/m]."""

    @property
    def k_t(self) -> _Value_co | float:
        """Tyre stiffness [N/m]."""

    @property
    def alpha(self) -> _Value_co | float:
        """4 beta_e / V_t [N/m^5]."""

    @property
    def beta(self) -> _Value_co | float:
        """alpha C_tp, the leakage [1/s]."""

    @property
    def gamma(self) -> _Value_co | float:
        """alpha C_d w sqrt(1/rho) [N/(m^2.5 kg^0.5)]."""

    @property
    def tau(self) -> _Value_co | float:
        """Servovalve time constant [s]."""

    @property
    def area(self) -> _Value_co | float:
        """Piston area A [m^2]."""

    @property
    def p_s(self) -> float:
        """Supply pressure [Pa], shared by a batch."""

    @property
    def mu(self) -> float:
        """Pressure scaling of the integrator [1], shared by a batch."""

    @property
    def spool_limit(self) -> float:
        """Spool hard stop |x6| [m], shared by a batch."""

    @property
    def travel_limit(self) -> float:
        """Suspension travel limit [m] (reported, not a stop), shared by a batch."""
