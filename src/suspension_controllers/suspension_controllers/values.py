"""What the laws compute with: one plant's floats, or a batch's arrays (one entry per member).

Every law is written once, with operators and the functions of an ``Ops`` namespace
(``quarter_car_plant.elementwise``), so the same source runs on a float (one plant, the fast
path and the compiled step) and on an array of shape (N,) (a batch of N plants).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from quarter_car_plant.numeric_types import FloatArray, Real

if TYPE_CHECKING:
    from quarter_car_plant.parameters import PlantParameters
    from suspension_controllers.gains import ControllerGains

#: N values, one per batch member (shape (N,), float64)
Batch = FloatArray
#: one plant's float or a batch's array: what a state component, a term or a command is
#: (``numeric_types.Real``, the model's)
Value = Real


class GeneratedTerms(Protocol):
    """A generated term set (``generated_laws``): the L(.) terms at a state."""

    def __call__(self, x1: Value, x2: Value, x3: Value, x4: Value, x5: Value, xb: Value, w2: Value,
                 theta: Value, phi0: Value, phi1: Value, phi2: Value, phi3: Value, p: PlantParameters,
                 g: ControllerGains, /) -> tuple[Value, ...]:
        """State x1..x5, filter state xb, x5' the law assumes, theta, phi and its derivatives,
        the plant parameters the law believes and its gains -> the terms."""


class TermSets(Protocol):
    """The generated term sets a law reads by name: the module ``generated_laws`` on floats, its
    compiled batch loops (``compiled_law_terms.law_terms``), or the compiled step's module of
    their numba forms (``numba_law_terms``)."""

    @property
    def backstepping_terms(self) -> GeneratedTerms:
        """L(F_d), dF_d/dx4, dF_d/dxb, L(alpha3), dalpha3/dx4, dalpha3/dx5, dalpha3/dxb."""

    @property
    def immersion_invariance_terms(self) -> GeneratedTerms:
        """L(u_a), L(u_b)."""
