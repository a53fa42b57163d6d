"""RK4 over one hold interval, compiled with numba (optional): for a batch and for one plant.

``StackedHoldIntegrator`` is bound by numpy's fixed cost per call (~0.35 us at N ~ 256), about
30 calls per RK4 stage. Here one compiled call (``numba_rk4_kernel``) does the whole interval:
each RK4 stage is a loop over the members, running the float arithmetic of
``rk4_hold_scalar6`` with ``scaled_vector_field`` operation for operation, so member i still
equals ``QuarterCarPlant(params[i])`` bit for bit
(tests/quarter_car_plant/test_compiled_integrator.py). Members are the inner loop because one
member's stage is a chain of divisions and a square root that waits on itself; independent
members let the CPU overlap them.

The single plant (``QuarterCarPlant(kernel="compiled")``, the plant node's and the offline
simulator's) has its own kernel, ``numba_rk4_kernel.single_hold_interval``: one call per sample
does all its substeps on floats, operation for operation ``plant.integrate_hold`` (spool stop
included), so it too equals the pure-Python plant bit for bit
(tests/quarter_car_plant/test_single_compiled_plant.py).
``single_plant_hold()`` gives that function, ``single_plant_profile()`` its twin for a command
profile (one sub-command per substep, ``plant.integrate_profile``), ``single_plant_parameters(params)``
their parameter vector.

numba is an optional dependency: without it ``available()`` is False; the batch plant then uses
the numpy kernel and the single plant the pure-Python one.
"""

from __future__ import annotations

import functools
import importlib.util
from typing import Protocol

import numpy as np

from quarter_car_plant.numeric_types import FloatArray, Real
from quarter_car_plant.parameters import PlantParameters, StackedParameters


class HoldKernel(Protocol):
    """``numba_rk4_kernel.single_hold_interval``: the scaled state after one held interval."""

    def __call__(self, y1: float, y2: float, y3: float, y4: float, y5: float, y6: float, u: float,
                 r0: float, r_rate: float, dt: float, substeps: int, p: FloatArray, /) -> tuple[float, ...]:
        """y1..y6 scaled state, u [V], road r0 [m] and r_rate [m/s], dt [s], p the parameter vector."""
        ...


class ProfileKernel(Protocol):
    """``numba_rk4_kernel.single_profile_interval``: the scaled state after a command profile."""

    def __call__(self, y1: float, y2: float, y3: float, y4: float, y5: float, y6: float,
                 commands: FloatArray, r0: float, r_rate: float, dt: float, p: FloatArray,
                 /) -> tuple[float, ...]:
        """As ``HoldKernel`` with one sub-command [V] per substep in ``commands``."""
        ...


class SubstepKernel(Protocol):
    """``numba_rk4_kernel.single_free_substep``: one RK4 substep without the spool stop."""

    def __call__(self, y1: float, y2: float, y3: float, y4: float, y5: float, y6: float, u: float,
                 r0: float, r_rate: float, h: float, p: FloatArray, /) -> tuple[float, ...]:
        """As ``HoldKernel`` over one substep of h [s]."""
        ...

# Rows of the per-member parameter block, in the order the kernel unpacks them.
PARAMETER_ROWS = ("m_b", "m_us", "k_a", "c_a", "k_t", "area", "gamma", "beta", "theta", "tau")
# Entries of the single plant's parameter vector, in the order single_hold_interval unpacks them.
SINGLE_PARAMETER_ENTRIES = PARAMETER_ROWS + ("mu", "p_s", "spool_limit")


@functools.cache
def available() -> bool:
    """True when numba is installed, so ``CompiledHoldIntegrator`` can be built."""
    return importlib.util.find_spec("numba") is not None


def member_column(value: Real, size: int) -> FloatArray:
    """``value`` (a scalar or N values) as the C-contiguous float64 (size,) array compiled code
    takes; no copy when it already is one (np.broadcast_to costs ~2 us, a third of a law call)."""
    if isinstance(value, np.ndarray) and value.shape == (size,) and value.dtype == np.float64 \
            and value.flags.c_contiguous:
        return value
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (size,)))


class CompiledHoldIntegrator:
    """The interface of ``StackedHoldIntegrator`` on the compiled kernel."""

    def __init__(self, params: StackedParameters, substeps: int) -> None:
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

    def integrate(self, y: FloatArray, u: Real, r0: Real, r_rate: Real, dt: float) -> FloatArray:
        """The scaled state after dt, a new (6, N) array (y is not modified)."""
        n = self.size
        out = np.array(y, dtype=np.float64, order="C")
        self._hold_interval(
            out, member_column(u, n), member_column(r0, n), member_column(r_rate, n), self._params,
            self._mu, self._p_s, self._limit, float(dt), self.substeps, *self._buffers,
        )
        return out


def single_plant_parameters(params: PlantParameters) -> FloatArray:
    """The float64 vector ``numba_rk4_kernel.single_hold_interval`` takes (``SINGLE_PARAMETER_ENTRIES``).

    theta is computed as ``model.scaled_vector_field`` does, p.alpha * p.area, in Python floats.
    """
    values = [params.alpha * params.area if name == "theta" else float(getattr(params, name))
              for name in SINGLE_PARAMETER_ENTRIES]
    return np.array(values, dtype=np.float64)


def single_plant_hold() -> HoldKernel:
    """``numba_rk4_kernel.single_hold_interval`` (importing numba); ``ValueError`` if numba is missing.

    A ValueError, not the batch kernel's RuntimeError: asking for the compiled single plant
    without numba is a configuration error the plant node reports in one line.
    """
    if not available():
        raise ValueError("the compiled plant kernel needs numba (pip install numba); plant_kernel "
                         "'python' or 'auto' runs without")
    from quarter_car_plant.numba_rk4_kernel import single_hold_interval

    return single_hold_interval


def single_plant_profile() -> ProfileKernel:
    """``numba_rk4_kernel.single_profile_interval``, the compiled ``plant.integrate_profile``
    (a command profile as a float64 vector); ``ValueError`` if numba is missing."""
    single_plant_hold()  # the same check and message
    from quarter_car_plant.numba_rk4_kernel import single_profile_interval

    return single_profile_interval


def single_plant_substep() -> SubstepKernel:
    """``numba_rk4_kernel.single_free_substep``: one RK4 substep of the single plant without the
    spool stop, ``integrator.rk4_hold_scalar6(..., h, 1)`` operation for operation (the delay
    compensator's profile runs the law between such substeps); ``ValueError`` without numba."""
    single_plant_hold()
    from quarter_car_plant.numba_rk4_kernel import single_free_substep
    return single_free_substep
