"""Classical fixed-step fourth-order Runge-Kutta.

Two forms of the same scheme, with the same floating-point operation order so that they give
bit-identical results on the same numbers (the batch plant's third, on a (6, N) block with
buffers, is ``batch_integrator``):

- ``rk4_step`` / ``rk4_integrate``: generic, over tuples of components (floats or arrays);
- ``rk4_hold_scalar6``: six float components, unrolled, for a field with a held input and a
  first-order-held road. Tuple comprehensions, ``zip`` and a closure per stage cost more than
  the 6-state vector field itself, so the scalar plant uses this form.

The field is ``f(t, y) -> sequence of components``.
"""

from __future__ import annotations

from typing import Callable, Sequence

from quarter_car_plant.elementwise import ElementOps
from quarter_car_plant.numeric_types import FloatOrArray
from quarter_car_plant.parameters import PlantParameters

Field = Callable[[float, Sequence[FloatOrArray]], Sequence[FloatOrArray]]
"""f(t, y) -> dy/dt, component by component (floats or arrays)."""

HoldField = Callable[[Sequence[float], float, float, PlantParameters, ElementOps[float]], Sequence[float]]
"""f(y, u, r, params, ops): one plant's vector field with a held input u and the road height r."""


def rk4_step(f: Field[FloatOrArray], t: float, y: Sequence[FloatOrArray],
             h: float) -> tuple[FloatOrArray, ...]:
    """One RK4 step of dy/dt = f(t, y) from t to t + h."""
    hh = 0.5 * h
    h6 = h / 6.0
    k1 = f(t, y)
    k2 = f(t + hh, tuple(a + hh * b for a, b in zip(y, k1)))
    k3 = f(t + hh, tuple(a + hh * b for a, b in zip(y, k2)))
    k4 = f(t + h, tuple(a + h * b for a, b in zip(y, k3)))
    return tuple(
        a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)
    )


def _check_step(dt: float, substeps: int) -> None:
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0, got {dt}")


def rk4_integrate(f: Field[FloatOrArray], t: float, y: Sequence[FloatOrArray], dt: float,
                  substeps: int) -> tuple[FloatOrArray, ...]:
    """Integrate from t to t + dt in ``substeps`` equal RK4 steps."""
    _check_step(dt, substeps)
    h = dt / substeps
    y = tuple(y)
    for i in range(substeps):
        y = rk4_step(f, t + i * h, y, h)
    return y


def rk4_hold_scalar6(
    f: HoldField, y: Sequence[float], u: float, r0: float, r_rate: float, p: PlantParameters,
    ops: ElementOps[float],
    dt: float, substeps: int,
) -> tuple[float, float, float, float, float, float]:
    """``rk4_integrate`` of f(y, u, r0 + r_rate s, p, ops) over [0, dt] for six float components.

    Unrolled, and the field is called directly (no closure per stage); the arithmetic, including
    the stage times s and the road values r0 + r_rate s, is that of ``rk4_integrate``.
    """
    _check_step(dt, substeps)
    h = dt / substeps
    hh = 0.5 * h
    h6 = h / 6.0
    y1, y2, y3, y4, y5, y6 = y
    for i in range(substeps):
        ti = 0.0 + i * h
        r_start = r0 + r_rate * ti
        r_mid = r0 + r_rate * (ti + hh)
        r_end = r0 + r_rate * (ti + h)
        a1, a2, a3, a4, a5, a6 = f((y1, y2, y3, y4, y5, y6), u, r_start, p, ops)
        b1, b2, b3, b4, b5, b6 = f(
            (y1 + hh * a1, y2 + hh * a2, y3 + hh * a3, y4 + hh * a4, y5 + hh * a5, y6 + hh * a6),
            u, r_mid, p, ops,
        )
        c1, c2, c3, c4, c5, c6 = f(
            (y1 + hh * b1, y2 + hh * b2, y3 + hh * b3, y4 + hh * b4, y5 + hh * b5, y6 + hh * b6),
            u, r_mid, p, ops,
        )
        d1, d2, d3, d4, d5, d6 = f(
            (y1 + h * c1, y2 + h * c2, y3 + h * c3, y4 + h * c4, y5 + h * c5, y6 + h * c6),
            u, r_end, p, ops,
        )
        y1 = y1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        y2 = y2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        y3 = y3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        y4 = y4 + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
        y5 = y5 + h6 * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
        y6 = y6 + h6 * (a6 + 2.0 * b6 + 2.0 * c6 + d6)
    return (y1, y2, y3, y4, y5, y6)
