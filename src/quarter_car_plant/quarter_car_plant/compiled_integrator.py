"""RK4 over one hold interval for a batch of quarter-cars, compiled with numba (optional).

``StackedHoldIntegrator`` is bound by numpy's fixed cost per call (~0.35 us at N ~ 256), about
30 calls per RK4 stage. Here one compiled call (``numba_rk4_kernel``) does the whole interval:
each RK4 stage is a loop over the members, running the float arithmetic of
``rk4_hold_scalar6`` with ``scaled_vector_field`` operation for operation, so member i still
equals ``QuarterCarPlant(params[i])`` bit for bit (tests/test_plant_compiled.py). Members are
the inner loop because one member's stage is a chain of divisions and a square root that waits
on itself; independent members let the CPU overlap them.

numba is an optional dependency: without it ``available()`` is False and the batch plant uses
the numpy kernel.
"""

from __future__ import annotations

import functools
import importlib.util
from typing import Any

import numpy as np

# Rows of the per-member parameter block, in the order the kernel unpacks them.
PARAMETER_ROWS = ("m_b", "m_us", "k_a", "c_a", "k_t", "area", "gamma", "beta", "theta", "tau")


@functools.cache
def available() -> bool:
    """True when numba is installed, so ``CompiledHoldIntegrator`` can be built."""
    return importlib.util.find_spec("numba") is not None


def member_column(value: Any, size: int) -> np.ndarray:
    """``value`` (a scalar or N values) as the C-contiguous float64 (size,) array compiled code
    takes; no copy when it already is one (np.broadcast_to costs ~2 us, a third of a law call)."""
    if isinstance(value, np.ndarray) and value.shape == (size,) and value.dtype == np.float64 \
            and value.flags.c_contiguous:
        return value
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (size,)))


class CompiledHoldIntegrator:
    """The interface of ``StackedHoldIntegrator`` on the compiled kernel."""

    def __init__(self, params: Any, substeps: int) -> None:
        self.size = params.size
        self.substeps = int(substeps)
        if not available():
            raise RuntimeError(
                "the compiled batch kernel needs numba (pip install numba); kernel='numpy' runs without"
            )
        self._params = np.ascontiguousarray(
            np.stack([np.asarray(getattr(params, name), dtype=np.float64) for name in PARAMETER_ROWS])
        )
        self._mu = float(params.mu)
        self._p_s = float(params.p_s)
        self._limit = float(params.spool_limit)
        self._buffers = np.empty((5, 6, self.size))  # k1..k4 and the stage input
        from quarter_car_plant.numba_rk4_kernel import hold_interval

        self._hold_interval = hold_interval

    def integrate(self, y: np.ndarray, u: Any, r0: Any, r_rate: Any, dt: float) -> np.ndarray:
        """The scaled state after dt, a new (6, N) array (y is not modified)."""
        n = self.size
        out = np.array(y, dtype=np.float64, order="C")
        self._hold_interval(
            out, member_column(u, n), member_column(r0, n), member_column(r_rate, n), self._params,
            self._mu, self._p_s, self._limit, float(dt), self.substeps, *self._buffers,
        )
        return out
