"""The generated law terms for a batch, compiled with numba where it is installed.

On a batch of N states the generated L(.) terms are ~200 numpy calls per control step, each
costing numpy's fixed ~0.35 us at N ~ 256: most of a batch law's time. ``law_terms`` gives the
laws the term sets to call: for floats the generated ones; for arrays a compiled loop over the
members (``numba_law_kernels``) when numba is installed and the controller's ``batch_kernel``
allows it, else the generated one on arrays. The same signature either way, and the same
results up to rounding in the last bits: the generated code has integer powers (``t19**3``,
``area**(-2)``), which numba multiplies out and Python and numpy take from pow().
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections import namedtuple
from typing import NamedTuple, Protocol, cast

import numpy as np

from quarter_car_plant import compiled_integrator
from quarter_car_plant.compiled_integrator import member_column
from quarter_car_plant.elementwise import SCALAR, Ops
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import resolve_kernel
from suspension_controllers import generated_laws
from suspension_controllers.gains import (
    AdaptiveBacksteppingGains,
    AdaptiveImmersionInvarianceGains,
    BacksteppingGains,
    ControllerGains,
    ImmersionInvarianceGains,
)
from suspension_controllers.values import Batch, GeneratedTerms, TermSets, Value

_ARRAY_ARGUMENTS = 12  # x1..x5, xb, w2, theta, phi0..phi3; then p, g


#: the gains of the laws whose generated terms run compiled on a batch (``law_kernel.LAW_IDS``)
COMPILED_GAINS: tuple[type[ControllerGains], ...] = (
    BacksteppingGains, ImmersionInvarianceGains, AdaptiveBacksteppingGains, AdaptiveImmersionInvarianceGains)


def _gains_fields(classes: tuple[type[ControllerGains], ...] = COMPILED_GAINS) -> list[str]:
    """The fields of those gains dataclasses, in a fixed order (first seen first)."""
    names: list[str] = []
    for cls in classes:
        names += [f.name for f in dataclasses.fields(cls) if f.name not in names]
    return names


# Module-level named tuples, so numba's on-disk cache finds their type again in a new process
# (a class made per call would miss it and recompile, ~1.4 s). A law's gains lack some fields
# of the union: those are NaN, so a generated term reading one could not go unnoticed.
# (made through a name the type checker does not special-case: their field lists are computed)
class _FloatTuple(Protocol):
    def __call__(self, *values: float) -> tuple[float, ...]: ...


def _named_tuple(name: str, fields: list[str]) -> _FloatTuple:
    # computed fields: to the type checker, a callable of floats
    return cast(_FloatTuple, namedtuple(name, fields))
PLANT_FIELDS = [f.name for f in dataclasses.fields(PlantParameters)]
GAINS_FIELDS = _gains_fields()
LawPlant = _named_tuple("LawPlant", PLANT_FIELDS)
LawGains = _named_tuple("LawGains", GAINS_FIELDS)


@functools.cache
def _plant_tuple(p: PlantParameters) -> tuple[float, ...]:
    return LawPlant(*(float(getattr(p, name)) for name in PLANT_FIELDS))


@functools.cache
def _gains_tuple(g: ControllerGains) -> tuple[float, ...]:
    return LawGains(*(float(getattr(g, name, math.nan)) for name in GAINS_FIELDS))


def law_vector(p: PlantParameters, g: ControllerGains, gains_type: type[ControllerGains]) -> Batch:
    """``numba_law_step``'s parameter vector: the fields of ``PlantParameters`` then those of
    ``gains_type`` (the law's; ``g`` may be of a subclass), in their dataclass order."""
    gains = (float(getattr(g, f.name)) for f in dataclasses.fields(gains_type))
    return np.array((*_plant_tuple(p), *gains), dtype=np.float64)


@functools.cache
def _compiled_terms(name: str) -> GeneratedTerms:
    if not compiled_integrator.available():
        raise RuntimeError("compiled law terms need numba (pip install numba); kernel='numpy' runs without")
    from suspension_controllers import numba_law_kernels

    loop = getattr(numba_law_kernels, name)

    def terms(x1: Value, *args: object) -> tuple[Value, ...]:
        arrays, (p, g) = (x1, *args[:_ARRAY_ARGUMENTS - 1]), args[_ARRAY_ARGUMENTS - 1:]
        assert isinstance(p, PlantParameters) and isinstance(g, ControllerGains)
        size = np.shape(x1)[0]
        columns = [member_column(cast(Value, a), size) for a in arrays]  # the state and terms
        return tuple(loop(*columns, _plant_tuple(p), _gains_tuple(g)))

    return terms


class CompiledTermSets(NamedTuple):
    """The generated term sets as compiled batch loops (``TermSets`` on arrays)."""

    backstepping_terms: GeneratedTerms
    immersion_invariance_terms: GeneratedTerms


@functools.cache
def _compiled_term_sets() -> CompiledTermSets:
    return CompiledTermSets(*(_compiled_terms(name) for name in CompiledTermSets._fields))


def law_terms(ops: Ops, kernel: str = "auto") -> TermSets:
    """The term sets a law reads (``values.TermSets``): ``generated_laws`` itself, or its compiled
    batch loops; ops is the path (SCALAR: floats, always ``generated_laws``); kernel "auto", "numpy"
    or "compiled" as the batch plant's (``quarter_car_plant.plant.BATCH_KERNELS``)."""
    if ops is SCALAR or resolve_kernel(kernel) == "numpy":
        return generated_laws
    return _compiled_term_sets()
