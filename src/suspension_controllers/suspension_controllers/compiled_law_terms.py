"""The generated law terms for a batch, compiled with numba where it is installed.

On a batch of N states the generated L(.) terms are ~200 numpy calls per control step, each
costing numpy's fixed ~0.35 us at N ~ 256: most of a batch law's time. ``law_terms`` gives the
laws the function to call: for floats the generated one; for arrays a compiled loop over the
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
from typing import Any, Callable

import numpy as np

from quarter_car_plant import compiled_integrator
from quarter_car_plant.compiled_integrator import member_column
from quarter_car_plant.elementwise import SCALAR, Ops
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import resolve_kernel
from suspension_controllers import generated_laws
from suspension_controllers.gains import ControllerGains

_ARRAY_ARGUMENTS = 12  # x1..x5, xb, w2, theta, phi0..phi3; then p, g


def _gains_fields(cls: type[Any] = ControllerGains) -> list[str]:
    """The fields of every gains dataclass, in a fixed order (first seen first)."""
    names = [f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls) else []
    for sub in cls.__subclasses__():
        names += [n for n in _gains_fields(sub) if n not in names]  # sub: a gains subclass
    return names


# Module-level named tuples, so numba's on-disk cache finds their type again in a new process
# (a class made per call would miss it and recompile, ~1.4 s). A law's gains lack some fields
# of the union: those are NaN, so a generated term reading one could not go unnoticed.
# Their field lists are computed, so to the type checker they are Any.
_dynamic_namedtuple: Any = namedtuple
LawPlant = _dynamic_namedtuple("LawPlant", [f.name for f in dataclasses.fields(PlantParameters)])
LawGains = _dynamic_namedtuple("LawGains", _gains_fields())


@functools.cache
def _plant_tuple(p: PlantParameters) -> Any:
    return LawPlant(*(float(getattr(p, name)) for name in LawPlant._fields))


@functools.cache
def _gains_tuple(g: ControllerGains) -> Any:
    return LawGains(*(float(getattr(g, name, math.nan)) for name in LawGains._fields))


def law_vector(p: PlantParameters, g: ControllerGains) -> np.ndarray:
    """``numba_law_step``'s parameter vector: the fields of ``LawPlant`` then of ``LawGains``."""
    return np.array((*_plant_tuple(p), *_gains_tuple(g)), dtype=np.float64)


@functools.cache
def _compiled_terms(name: str) -> Callable[..., tuple[Any, ...]]:
    if not compiled_integrator.available():
        raise RuntimeError("compiled law terms need numba (pip install numba); kernel='numpy' runs without")
    from suspension_controllers import numba_law_kernels

    loop = getattr(numba_law_kernels, name)

    def terms(*args: Any) -> tuple[Any, ...]:
        arrays, (p, g) = args[:_ARRAY_ARGUMENTS], args[_ARRAY_ARGUMENTS:]
        size = np.shape(args[0])[0]
        columns = [member_column(a, size) for a in arrays]
        return tuple(loop(*columns, _plant_tuple(p), _gains_tuple(g)))

    return terms


def law_terms(name: str, ops: Ops, kernel: str = "auto") -> Callable[..., tuple[Any, ...]]:
    """``generated_laws.<name>`` or its compiled batch loop: ``name`` is "backstepping_terms" or
    "immersion_invariance_terms"; ops is the path (SCALAR: floats); kernel "auto", "numpy" or
    "compiled" as the batch plant's (``quarter_car_plant.plant.BATCH_KERNELS``)."""
    if ops is SCALAR or resolve_kernel(kernel) == "numpy":
        generated: Callable[..., tuple[Any, ...]] = getattr(generated_laws, name)
        return generated
    return _compiled_terms(name)
