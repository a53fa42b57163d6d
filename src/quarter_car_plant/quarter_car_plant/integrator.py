"""Classical fixed-step fourth-order Runge-Kutta over tuples of state components.

Components may be floats or arrays; tuples avoid building small numpy arrays at every stage,
which dominates the cost of a 6-state scalar simulation.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

Field = Callable[[float, Sequence[Any]], Sequence[Any]]


def rk4_step(f: Field, t: float, y: Sequence[Any], h: float) -> tuple[Any, ...]:
    """One RK4 step of dy/dt = f(t, y) from t to t + h."""
    k1 = f(t, y)
    k2 = f(t + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(y, k1)))
    k3 = f(t + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(y, k2)))
    k4 = f(t + h, tuple(a + h * b for a, b in zip(y, k3)))
    return tuple(
        a + (h / 6.0) * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)
    )


def rk4_integrate(f: Field, t: float, y: Sequence[Any], dt: float, substeps: int) -> tuple[Any, ...]:
    """Integrate from t to t + dt in ``substeps`` equal RK4 steps."""
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0, got {dt}")
    h = dt / substeps
    y = tuple(y)
    for i in range(substeps):
        y = rk4_step(f, t + i * h, y, h)
    return y
