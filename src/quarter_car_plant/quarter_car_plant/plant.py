"""A steppable quarter-car: zero-order hold on the command, first-order hold on the road."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from quarter_car_plant import compiled_integrator
from quarter_car_plant.batch_integrator import StackedHoldIntegrator
from quarter_car_plant.compiled_integrator import CompiledHoldIntegrator, HoldKernel, ProfileKernel
from quarter_car_plant.elementwise import SCALAR, ElementOps
from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.integrator import rk4_hold_scalar6
from quarter_car_plant.model import (
    STATE_NAMES,
    PlantOutputs,
    from_scaled,
    outputs,
    scaled_vector_field,
    to_scaled,
)
from quarter_car_plant.numeric_types import FloatArray, Real
from quarter_car_plant.parameters import PlantParameters, StackedParameters


def integrate_hold(
    y: Sequence[float],
    u: float,
    r0: float,
    r_rate: float,
    dt: float,
    substeps: int,
    params: PlantParameters,
) -> tuple[float, ...]:
    """Advance one scaled state over one hold interval: u constant, r(t0+s) = r0 + r_rate s.

    Floats and the unrolled RK4; the batch plant runs the same operations on a (6, N) block
    (``batch_integrator``), so a batch member reproduces this bit for bit.
    """
    lim = params.spool_limit
    y1 = rk4_hold_scalar6(scaled_vector_field, y, u, r0, r_rate, params, SCALAR, dt, substeps)
    # RK4 stages may step a hair past the stop; the stop is rigid, so put the spool back on it.
    return (y1[0], y1[1], y1[2], y1[3], y1[4], min(max(y1[5], -lim), lim))


def integrate_profile(
    y: Sequence[float],
    commands: Sequence[float],
    r0: float,
    r_rate: float,
    dt: float,
    params: PlantParameters,
) -> tuple[float, ...]:
    """One control period driven by a command profile: ``commands[m]`` held over substep m.

    The period is split into M = len(commands) equal RK4 substeps (zero-order hold per
    substep); the road stays first-order over the whole period, r(t0+s) = r0 + r_rate s, and
    the spool is put back on its stop once, at the end, as in ``integrate_hold``. It is the
    very ``rk4_hold_scalar6`` call of ``integrate_hold(y, u, r0, r_rate, dt, M, params)`` with
    the field fed the substep's command (RK4 calls the field four times per substep, in order),
    so a constant profile gives the held command's state bit for bit, road stages included.
    """
    m = len(commands)
    if m < 1:
        raise ValueError("a command profile needs at least one sub-command")
    per_stage = iter([c for c in commands for _ in range(4)])

    def field(yy: Sequence[float], _u: float, r: float, p: PlantParameters,
              ops: ElementOps[float]) -> tuple[float, ...]:
        return scaled_vector_field(yy, next(per_stage), r, p, ops)

    lim = params.spool_limit
    y1 = rk4_hold_scalar6(field, y, commands[0], r0, r_rate, params, SCALAR, dt, m)
    return (y1[0], y1[1], y1[2], y1[3], y1[4], min(max(y1[5], -lim), lim))


def check_finite_command(u: Real) -> None:
    """``ValueError`` naming the batch members whose command is not finite (NaN or inf)."""
    if isinstance(u, float):
        if not math.isfinite(u):
            raise ValueError(f"valve command must be finite, got {u!r}")
    elif not np.all(np.isfinite(u)):
        bad = np.flatnonzero(~np.isfinite(np.atleast_1d(u)))
        raise ValueError(
            f"valve command must be finite, got non-finite values for batch members {bad[:10].tolist()}"
        )


def _check_substeps(substeps: float) -> int:
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    return int(substeps)


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite positive time step [s], got {dt!r}")
    return dt


PLANT_KERNELS = ("auto", "python", "compiled")


def resolve_plant_kernel(kernel: str) -> str:
    """The single-plant kernel ``kernel`` stands for: "auto" is "compiled" where numba is
    installed, else "python" (as ``resolve_kernel`` for the batch)."""
    if kernel not in PLANT_KERNELS:
        raise ValueError(f"plant kernel must be one of {', '.join(PLANT_KERNELS)}, got {kernel!r}")
    if kernel == "auto":
        return "compiled" if compiled_integrator.available() else "python"
    return kernel


class QuarterCarPlant:
    """One quarter-car, stepped at the control rate with RK4 substeps.

    ``step`` raises ``ValueError`` for a non-finite command (it never reaches the integrator)
    and ``PlantDivergedError`` if the state becomes non-finite.

    ``kernel`` (``PLANT_KERNELS``) picks who integrates a hold interval: "python"
    (``integrate_hold``, the reference), "compiled" (``numba_rk4_kernel.single_hold_interval``, one
    numba call per interval, the same floating-point operations in the same order: the same
    states bit for bit) or "auto", the compiled one where numba is installed. The compiled
    kernel is warmed up here (compiled, or loaded from numba's on-disk cache), so the first
    ``step`` costs what every other does: the plant node builds its plant before step 0.
    """

    def __init__(
        self,
        params: PlantParameters | None = None,
        x0: Sequence[float] | None = None,
        substeps: int = 10,
        kernel: str = "auto",
    ) -> None:
        self.substeps = _check_substeps(substeps)
        self.params = params or PlantParameters()
        self.kernel = resolve_plant_kernel(kernel)
        self.t = 0.0
        self._y: tuple[float, ...] = (0.0,) * 6
        self._hold: HoldKernel | None = None
        self._profile: ProfileKernel | None = None
        self._hold_params: PlantParameters | None = None
        self._hold_vector = np.zeros(0)
        if self.kernel == "compiled":
            self._hold = compiled_integrator.single_plant_hold()
            self._profile = compiled_integrator.single_plant_profile()
        self.reset(x0)
        if self._hold is not None and self._profile is not None:
            # the first call compiles or loads the cache (0.5-3 s): pay it now, with the argument
            # types of every later call (floats, an int, float64 vectors), and discard the results
            self._compiled_hold(self._y, 0.0, 0.0, 0.0, 1e-3)
            self._profile(*self._y, np.zeros(self.substeps), 0.0, 0.0, 1e-3, self._parameter_vector())

    def _parameter_vector(self) -> FloatArray:
        """The compiled kernels' parameter vector, rebuilt if ``params`` was replaced."""
        if self.params is not self._hold_params:
            self._hold_vector = compiled_integrator.single_plant_parameters(self.params)
            self._hold_params = self.params
        return self._hold_vector

    def _compiled_hold(self, y: tuple[float, ...], u: float, r0: float, r_rate: float,
                       dt: float) -> tuple[float, ...]:
        y1, y2, y3, y4, y5, y6 = y
        assert self._hold is not None  # only called with the compiled kernel
        out: tuple[float, ...] = self._hold(y1, y2, y3, y4, y5, y6, u, r0, r_rate, dt, self.substeps,
                                            self._parameter_vector())
        return out

    def reset(self, x0: Sequence[float] | None = None, t: float = 0.0) -> None:
        """Put the plant at physical state ``x0`` (default: rest, all zero) and time ``t`` [s]."""
        x = [0.0] * 6 if x0 is None else [float(v) for v in x0]
        if len(x) != 6 or not all(math.isfinite(v) for v in x):
            raise ValueError(f"initial state must be 6 finite numbers, got {x0!r}")
        self._y = to_scaled(x, self.params)
        self.t = float(t)

    @property
    def state(self) -> FloatArray:
        """Physical state x1..x6 (SI)."""
        return np.array(from_scaled(self._y, self.params))

    def state_tuple(self) -> tuple[float, ...]:
        """Physical state x1..x6 as floats (cheaper than ``state`` in a loop)."""
        return from_scaled(self._y, self.params)

    def outputs(self) -> PlantOutputs[float]:
        """The sensor outputs at the current state."""
        return outputs(from_scaled(self._y, self.params), self.params)

    def step(self, u: float, dt: float, r0: float = 0.0, r_rate: float = 0.0) -> FloatArray:
        """Hold ``u`` for ``dt`` with the road r0 + r_rate s; return the new physical state."""
        u = float(u)
        check_finite_command(u)
        r0 = float(r0)
        r_rate = float(r_rate)
        if not math.isfinite(r0) or not math.isfinite(r_rate):
            raise ValueError(f"road sample must be finite, got r={r0!r}, r'={r_rate!r}")
        if not dt > 0.0:
            _check_dt(dt)
        if self._hold is not None:
            # float(dt): one argument type for the compiled function (an int dt would compile anew)
            y = self._compiled_hold(self._y, u, r0, r_rate, float(dt))
        else:
            y = integrate_hold(self._y, u, r0, r_rate, dt, self.substeps, self.params)
        for name, v in zip(STATE_NAMES, y):
            if not math.isfinite(v):
                raise PlantDivergedError(
                    f"plant state {name} became {v} at t={self.t + dt:.6f} s (command u={u:g} m)"
                )
        self._y = y
        self.t += dt
        return self.state

    def step_profile(
        self, commands: Sequence[float], dt: float, r0: float = 0.0, r_rate: float = 0.0
    ) -> FloatArray:
        """Apply a command profile over dt: one sub-command per RK4 substep (``integrate_profile``).

        ``len(commands)`` must equal ``substeps``. The plant's kernel integrates it
        (``integrate_profile``, or its compiled twin ``numba_rk4_kernel.single_profile_interval``,
        the same states bit for bit); a constant profile gives ``step``'s state bit for bit.
        """
        u = tuple(float(c) for c in commands)
        if len(u) != self.substeps:
            raise ValueError(
                f"a command profile needs one sub-command per substep ({self.substeps}), got {len(u)}"
            )
        if not all(math.isfinite(c) for c in u):
            raise ValueError(f"valve command must be finite, got the profile {u!r}")
        r0 = float(r0)
        r_rate = float(r_rate)
        if not math.isfinite(r0) or not math.isfinite(r_rate):
            raise ValueError(f"road sample must be finite, got r={r0!r}, r'={r_rate!r}")
        dt = _check_dt(dt)
        if self._profile is not None:
            y1, y2, y3, y4, y5, y6 = self._y
            y = self._profile(y1, y2, y3, y4, y5, y6, np.array(u), r0, r_rate, dt, self._parameter_vector())
        else:
            y = integrate_profile(self._y, u, r0, r_rate, dt, self.params)
        for name, v in zip(STATE_NAMES, y):
            if not math.isfinite(v):
                raise PlantDivergedError(
                    f"plant state {name} became {v} at t={self.t + dt:.6f} s (command profile "
                    f"{min(u):g}..{max(u):g} m)"
                )
        self._y = y
        self.t += dt
        return self.state


BATCH_KERNELS = ("auto", "numpy", "compiled")


def resolve_kernel(kernel: str) -> str:
    """The batch kernel ``kernel`` stands for: "auto" is "compiled" where numba imports, else "numpy"."""
    if kernel not in BATCH_KERNELS:
        raise ValueError(f"batch kernel must be one of {', '.join(BATCH_KERNELS)}, got {kernel!r}")
    if kernel == "auto":
        return "compiled" if compiled_integrator.available() else "numpy"
    return kernel


class BatchQuarterCarPlant:
    """N quarter-cars with their own parameters, stepped together (leading axis N).

    Member i follows exactly the arithmetic of ``QuarterCarPlant(params[i])``. With
    ``allow_divergence`` a member whose state turns non-finite, or whose command is non-finite,
    is frozen at its last finite state and flagged in ``diverged`` instead of raising, so one
    bad variation does not stop a sweep. ``diverged_at`` is the time of the first sample
    without a valid state and command: the start of the step for a non-finite command, its
    end for a non-finite state.

    ``kernel`` picks the RK4 of a hold interval (``BATCH_KERNELS``): "numpy" (batch_integrator,
    numpy calls on the (6, N) block), "compiled" (compiled_integrator, numba) or "auto", the
    compiled one where numba is installed. Both give the scalar plant's result bit for bit.
    """

    def __init__(
        self, params: Sequence[PlantParameters], substeps: int = 10, allow_divergence: bool = False,
        kernel: str = "auto",
    ) -> None:
        self.params = StackedParameters(params)
        self.size = self.params.size
        self.substeps = _check_substeps(substeps)
        self.allow_divergence = bool(allow_divergence)
        self.kernel = resolve_kernel(kernel)
        integrator = CompiledHoldIntegrator if self.kernel == "compiled" else StackedHoldIntegrator
        self._integrator = integrator(self.params, self.substeps)
        self.t = 0.0
        self._y = np.zeros((6, self.size))  # scaled states, one column per member; never mutated
        self.diverged = np.zeros(self.size, dtype=bool)
        self.diverged_at = np.full(self.size, np.nan)
        self._any_diverged = False

    def reset(self, x0: FloatArray | None = None, t: float = 0.0) -> None:
        """x0: one state (6,) for all members or one per member (N, 6)."""
        try:
            x = np.broadcast_to(np.asarray(0.0 if x0 is None else x0, float), (self.size, 6))
        except ValueError:
            raise ValueError(f"initial states must have shape (6,) or ({self.size}, 6)") from None
        if not np.all(np.isfinite(x)):
            raise ValueError("initial states must be finite")
        self._y = np.array(to_scaled(tuple(x[:, i].copy() for i in range(6)), self.params))
        self.t = float(t)
        self.diverged = np.zeros(self.size, dtype=bool)
        self.diverged_at = np.full(self.size, np.nan)
        self._any_diverged = False

    @property
    def state(self) -> FloatArray:
        """Physical states, shape (N, 6)."""
        return self.physical_block().T

    def physical_block(self) -> FloatArray:
        """Physical states as a new (6, N) array: row i is x_{i+1} of every member."""
        x = self._y.copy()
        np.divide(x[4], self.params.mu, x[4])  # as from_scaled
        return x

    def state_tuple(self) -> tuple[FloatArray, ...]:
        """Physical state components x1..x6, each of shape (N,)."""
        return tuple(self.physical_block())

    def outputs(self) -> PlantOutputs[FloatArray]:
        """The sensor outputs of every member, arrays of shape (N,)."""
        return outputs(self.state_tuple(), self.params)

    def step(self, u: Real, dt: float, r0: Real = 0.0, r_rate: Real = 0.0) -> FloatArray:
        """Advance every member over dt; u, r0, r_rate are scalars or arrays of shape (N,)."""
        dt = _check_dt(dt)
        u = np.asarray(u, dtype=float)
        if u.shape != (self.size,):
            u = np.broadcast_to(u, (self.size,))
        if self.allow_divergence:
            finite_u = np.isfinite(u)
            if not finite_u.all():
                # a non-finite command diverges that member only (a controller blew up on it)
                bad_u = ~finite_u & ~self.diverged
                self.diverged = self.diverged | bad_u
                self.diverged_at = np.where(bad_u, self.t, self.diverged_at)
                self._any_diverged = True
            if self._any_diverged:
                u = np.where(self.diverged, 0.0, u)
        else:
            check_finite_command(u)
        if not (np.isfinite(r0).all() and np.isfinite(r_rate).all()):
            raise ValueError("road samples must be finite")
        lim = self.params.spool_limit
        with np.errstate(all="ignore"):  # non-finite members are detected and reported below
            y = self._integrator.integrate(self._y, u, r0, r_rate, dt)
            # RK4 stages may step a hair past the stop; the stop is rigid (as integrate_hold)
            np.clip(y[5], -lim, lim, out=y[5])
        if not np.isfinite(y.sum()):  # one reduction in the common case; then find who
            finite = np.isfinite(y).all(axis=0)
            bad = ~finite & ~self.diverged
            if np.any(bad):
                if not self.allow_divergence:
                    first = int(np.flatnonzero(bad)[0])
                    row = int(np.flatnonzero(~np.isfinite(y[:, first]))[0])
                    raise PlantDivergedError(
                        f"batch members {np.flatnonzero(bad)[:10].tolist()} diverged at t={self.t + dt:.6f} s"
                        f" (member {first}: plant state {STATE_NAMES[row]} became {y[row, first]})"
                    )
                self.diverged = self.diverged | bad
                self.diverged_at = np.where(bad, self.t + dt, self.diverged_at)
                self._any_diverged = True
        if self._any_diverged:
            y = np.where(self.diverged, self._y, y)
        self._y = y
        self.t += dt
        return self.state
