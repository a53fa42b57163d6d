"""A steppable quarter-car: zero-order hold on the command, first-order hold on the road."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import numpy as np

from quarter_car_plant.elementwise import SCALAR, VECTOR, Ops
from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.integrator import rk4_integrate
from quarter_car_plant.model import (
    STATE_NAMES,
    PlantOutputs,
    from_scaled,
    outputs,
    scaled_vector_field,
    to_scaled,
)
from quarter_car_plant.parameters import PlantParameters


class StackedParameters:
    """Plant parameters with one value per batch member (arrays of shape (N,))."""

    def __init__(self, members: Sequence[PlantParameters]):
        if not members:
            raise ValueError("a batch needs at least one parameter set")
        self.size = len(members)
        for f in dataclasses.fields(PlantParameters):
            setattr(self, f.name, np.array([getattr(m, f.name) for m in members], dtype=float))
        for name in ("mu", "p_s", "spool_limit", "travel_limit"):
            values = getattr(self, name)
            # these enter comparisons and scalings that must be shared by the whole batch
            if not np.all(values == values[0]):
                raise ValueError(f"{name} must be the same for every batch member")
            setattr(self, name, float(values[0]))

    @property
    def theta(self) -> np.ndarray:
        return self.alpha * self.area


def integrate_hold(
    y: Sequence[Any],
    u: Any,
    r0: Any,
    r_rate: Any,
    dt: float,
    substeps: int,
    params: Any,
    ops: Ops,
) -> tuple[Any, ...]:
    """Advance the scaled state over one hold interval: u constant, r(t0+s) = r0 + r_rate s."""

    def field(s: float, yy: Sequence[Any]) -> Sequence[Any]:
        return scaled_vector_field(yy, u, r0 + r_rate * s, params, ops)

    y1 = rk4_integrate(field, 0.0, y, dt, substeps)
    # RK4 stages may step a hair past the stop; the stop is rigid, so put the spool back on it.
    lim = params.spool_limit
    x6 = ops.minimum(ops.maximum(y1[5], -lim), lim)
    return (*y1[:5], x6)


def check_finite_command(u: Any) -> None:
    if not np.all(np.isfinite(u)):
        raise ValueError(f"valve command must be finite, got {u!r}")


class QuarterCarPlant:
    """One quarter-car, stepped at the control rate with RK4 substeps.

    ``step`` raises ``ValueError`` for a non-finite command (it never reaches the integrator)
    and ``PlantDivergedError`` if the state becomes non-finite.
    """

    def __init__(
        self,
        params: PlantParameters | None = None,
        x0: Sequence[float] | None = None,
        substeps: int = 10,
    ) -> None:
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self.params = params or PlantParameters()
        self.substeps = int(substeps)
        self.t = 0.0
        self._y: tuple[float, ...] = (0.0,) * 6
        self.reset(x0)

    def reset(self, x0: Sequence[float] | None = None, t: float = 0.0) -> None:
        x = [0.0] * 6 if x0 is None else [float(v) for v in x0]
        if len(x) != 6 or not all(math.isfinite(v) for v in x):
            raise ValueError(f"initial state must be 6 finite numbers, got {x0!r}")
        self._y = to_scaled(x, self.params)
        self.t = float(t)

    @property
    def state(self) -> np.ndarray:
        """Physical state x1..x6 (SI)."""
        return np.array(from_scaled(self._y, self.params))

    def outputs(self) -> PlantOutputs:
        return outputs(from_scaled(self._y, self.params), self.params)

    def step(self, u: float, dt: float, r0: float = 0.0, r_rate: float = 0.0) -> np.ndarray:
        u = float(u)
        check_finite_command(u)
        if not math.isfinite(r0) or not math.isfinite(r_rate):
            raise ValueError(f"road sample must be finite, got r={r0!r}, r'={r_rate!r}")
        y = integrate_hold(self._y, u, r0, r_rate, dt, self.substeps, self.params, SCALAR)
        for name, v in zip(STATE_NAMES, y):
            if not math.isfinite(v):
                raise PlantDivergedError(
                    f"plant state {name} became {v} at t={self.t + dt:.6f} s (command u={u:g} m)"
                )
        self._y = y
        self.t += dt
        return self.state


class BatchQuarterCarPlant:
    """N quarter-cars with their own parameters, stepped together (leading axis N)."""

    def __init__(self, params: Sequence[PlantParameters], substeps: int = 10) -> None:
        self.params = StackedParameters(params)
        self.size = self.params.size
        self.substeps = int(substeps)
        self.t = 0.0
        self._y: tuple[np.ndarray, ...] = tuple(np.zeros(self.size) for _ in range(6))

    def reset(self, x0: np.ndarray | None = None, t: float = 0.0) -> None:
        x = np.zeros((self.size, 6)) if x0 is None else np.broadcast_to(np.asarray(x0, float), (self.size, 6))
        if not np.all(np.isfinite(x)):
            raise ValueError("initial states must be finite")
        self._y = to_scaled(tuple(x[:, i].copy() for i in range(6)), self.params)
        self.t = float(t)

    @property
    def state(self) -> np.ndarray:
        return np.stack(from_scaled(self._y, self.params), axis=-1)

    def step(self, u: np.ndarray, dt: float, r0: float = 0.0, r_rate: float = 0.0) -> np.ndarray:
        u = np.broadcast_to(np.asarray(u, float), (self.size,))
        check_finite_command(u)
        y = integrate_hold(self._y, u, r0, r_rate, dt, self.substeps, self.params, VECTOR)
        bad = ~np.all(np.isfinite(np.stack(y)), axis=0)
        if np.any(bad):
            raise PlantDivergedError(
                f"batch members {np.flatnonzero(bad)[:10].tolist()} diverged at t={self.t + dt:.6f} s"
            )
        self._y = y
        self.t += dt
        return self.state
