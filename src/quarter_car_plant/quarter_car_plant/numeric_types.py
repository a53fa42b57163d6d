"""Types for maths written once for one plant (Python floats) and for a batch (float64 arrays).

The model, the servovalve and the control laws run the same source on floats (one plant, the
fast scalar path) and on float64 arrays whose leading axis is a batch of variations. A function
of such values is generic over ``FloatOrArray``: given floats it returns floats, given arrays
arrays, which is what it means; ``Real`` is for a value that may be either where nothing ties it
to another argument (a record's field, a road sample).
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
"""float64 values, any shape (a batch of members, a time series, a (6, N) state block)."""

BoolArray = NDArray[np.bool_]
"""Flags, one per element of a ``FloatArray`` (a comparison of one)."""

IntArray = NDArray[np.int64]
"""Counts or indices, one per element (per batch member)."""

FloatOrArray = TypeVar("FloatOrArray", float, FloatArray)
"""One plant's float or a batch's array, the same kind in and out of one call."""

Real = float | FloatArray
"""A float or an array, not tied to another argument's kind."""

Flag = bool | BoolArray
"""A flag of one plant or one per batch member."""

__all__ = ["BoolArray", "Flag", "FloatArray", "FloatOrArray", "IntArray", "Real"]
