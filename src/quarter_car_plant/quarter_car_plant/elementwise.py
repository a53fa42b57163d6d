"""Element-wise maths that works on Python floats and on numpy arrays alike.

The model and the control laws are written once, with operators and the functions of an
``ElementOps`` namespace, so the same source serves the fast scalar path (plain floats, about ten
times quicker than 0-d numpy for one plant) and the batch path (arrays with a leading axis of
variations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Generic, overload

import numpy as np

from quarter_car_plant.numeric_types import BoolArray, Flag, FloatArray, FloatOrArray


@dataclass(frozen=True)
class ElementOps(Generic[FloatOrArray]):
    """The element-wise functions for one kind of value: ``SCALAR`` (floats) or ``VECTOR`` (arrays).

    Code generic over ``FloatOrArray`` takes ``ElementOps[FloatOrArray]`` and so runs on either,
    with the type checker following which kind goes in and comes out.
    """

    sqrt: Callable[[FloatOrArray], FloatOrArray]
    fabs: Callable[[FloatOrArray], FloatOrArray]
    sign: Callable[[FloatOrArray], FloatOrArray]  # sgn(0) = 0, as numpy's
    exp: Callable[[FloatOrArray], FloatOrArray]
    # where(condition, a, b): a where the condition holds, else b (either may be a plain float)
    where: Callable[[Flag, FloatOrArray | float, FloatOrArray | float], FloatOrArray]
    minimum: Callable[[FloatOrArray | float, FloatOrArray | float], FloatOrArray]
    maximum: Callable[[FloatOrArray | float, FloatOrArray | float], FloatOrArray]
    copysign: Callable[[FloatOrArray, FloatOrArray], FloatOrArray]  # |a| with the sign of b
    any: Callable[[Flag], bool | np.bool_]  # True if any element is true (a plain bool for scalars)


# Either namespace, unchecked: for code not (yet) generic over the kind of value (the laws take
# ``Ops``; a law written over ``ElementOps[FloatOrArray]`` is checked for floats and arrays both).
Ops = ElementOps[Any]  # type: ignore[explicit-any]  # the one deliberate Any (see above)


def _sign(v: float) -> float:
    # math.copysign(1, 0.0) is 1; the model's sgn(0) must be 0 like numpy's.
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def _where(cond: Flag, a: float, b: float) -> float:
    return a if cond else b


def _any_element(flags: Flag) -> bool | np.bool_:
    # the method: np.any costs twice as much on small arrays
    return flags.any() if isinstance(flags, np.ndarray) else flags


SCALAR: ElementOps[float] = ElementOps(
    sqrt=math.sqrt,
    fabs=math.fabs,
    sign=_sign,
    exp=math.exp,
    where=_where,
    minimum=min,
    maximum=max,
    copysign=math.copysign,
    any=bool,
)

VECTOR: ElementOps[FloatArray] = ElementOps(
    sqrt=np.sqrt,
    fabs=np.abs,
    sign=np.sign,
    exp=np.exp,
    where=np.where,
    minimum=np.minimum,
    maximum=np.maximum,
    copysign=np.copysign,
    any=_any_element,
)


@overload
def ops_for(value: float) -> ElementOps[float]: ...
@overload
def ops_for(value: FloatArray) -> ElementOps[FloatArray]: ...
def ops_for(value: float | FloatArray) -> Ops:
    """The namespace that fits ``value``: numpy arrays get VECTOR, Python numbers SCALAR."""
    return VECTOR if isinstance(value, np.ndarray) else SCALAR


__all__ = ["SCALAR", "VECTOR", "BoolArray", "ElementOps", "Ops", "ops_for"]
