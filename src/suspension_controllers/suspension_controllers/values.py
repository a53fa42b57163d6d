"""What the laws compute with: one plant's floats, or a batch's arrays (one entry per member).

Every law is written once, with operators and the functions of an ``Ops`` namespace
(``quarter_car_plant.elementwise``), so the same source runs on a float (one plant, the fast
path and the compiled step) and on an array of shape (N,) (a batch of N plants).
"""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

#: N values, one per batch member (shape (N,), float64)
Batch = np.ndarray
#: one plant's float or a batch's array: what a state component, a term or a command is
Value = float | Batch
#: a generated term set (``generated_laws``): state, filter, w2, theta, phi's -> the L(.) terms
GeneratedTerms = Callable[..., tuple[Value, ...]]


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
