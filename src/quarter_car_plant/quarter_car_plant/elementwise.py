"""Element-wise maths that works on Python floats and on numpy arrays alike.

The model and the control laws are written once, with operators and the functions of an
``Ops`` namespace, so the same source serves the fast scalar path (plain floats, about ten
times quicker than 0-d numpy for one plant) and the batch path (arrays with a leading axis of
variations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np


@dataclass(frozen=True)
class Ops:
    sqrt: Callable[[Any], Any]
    fabs: Callable[[Any], Any]
    sign: Callable[[Any], Any]
    exp: Callable[[Any], Any]
    where: Callable[[Any, Any, Any], Any]
    minimum: Callable[[Any, Any], Any]
    maximum: Callable[[Any, Any], Any]
    copysign: Callable[[Any, Any], Any]  # |a| with the sign of b
    any: Callable[[Any], bool]  # True if any element is true (a plain bool for scalars)


def _sign(v: float) -> float:
    # math.copysign(1, 0.0) is 1; the model's sgn(0) must be 0 like numpy's.
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def _where(cond: bool, a: float, b: float) -> float:
    return a if cond else b


SCALAR = Ops(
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

VECTOR = Ops(
    sqrt=np.sqrt,
    fabs=np.abs,
    sign=np.sign,
    exp=np.exp,
    where=np.where,
    minimum=np.minimum,
    maximum=np.maximum,
    copysign=np.copysign,
    any=lambda a: a.any(),  # the method: np.any costs twice as much on small arrays
)


def ops_for(value: Any) -> Ops:
    """The namespace that fits ``value``: numpy arrays get VECTOR, Python numbers SCALAR."""
    return VECTOR if isinstance(value, np.ndarray) else SCALAR
