"""The 6-state vector field of the quarter-car (paper eq. 20-21, docs/model.md section 2).

States, SI: x1 body position, x2 body velocity, x3 wheel position, x4 wheel velocity [m, m/s],
x5 load pressure P_L [Pa], x6 spool position [m]. The integrator carries y5 = mu * x5 instead
of x5, because P_L is ~1e7 while the positions are ~1e-2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, Sequence

import numpy as np

from quarter_car_plant.elementwise import VECTOR, ElementOps
from quarter_car_plant.numeric_types import Flag, FloatArray, FloatOrArray, Real
from quarter_car_plant.parameters import ModelParameters
from quarter_car_plant.servovalve import flow_factor, on_stop, spool_rate

STATE_NAMES = ("x1", "x2", "x3", "x4", "x5", "x6")
STATE_UNITS = ("m", "m/s", "m", "m/s", "Pa", "m")

State6 = tuple[FloatOrArray, FloatOrArray, FloatOrArray, FloatOrArray, FloatOrArray, FloatOrArray]
"""Six state components, floats for one plant or arrays for a batch."""


def scaled_vector_field(
    y: Sequence[FloatOrArray], u: FloatOrArray, r: FloatOrArray | float,
    p: ModelParameters[FloatOrArray], ops: ElementOps[FloatOrArray],
) -> State6[FloatOrArray]:
    """dy/dt with y = (x1, x2, x3, x4, mu*x5, x6); u is the valve command [m], r the road [m].

    Written with operators and ``ops`` only, so it runs on floats or on arrays whose leading
    axis is a batch of variations (``p`` may then hold arrays too).
    """
    x1, x2, x3, x4, y5, x6 = y
    x5 = y5 / p.mu
    zeta = x1 - x3
    s = x2 - x4
    spring_damper = p.k_a * zeta + p.c_a * s
    force = p.area * x5
    w3 = flow_factor(x5, x6, p.p_s, ops)
    x5_dot = p.gamma * x6 * w3 - p.beta * x5 - p.alpha * p.area * s
    return (
        x2,
        (force - spring_damper) / p.m_b,
        x4,
        (spring_damper - p.k_t * (x3 - r) - force) / p.m_us,
        p.mu * x5_dot,
        spool_rate(x6, u, p.tau, p.spool_limit, ops),
    )


def to_scaled(x: Sequence[FloatOrArray], p: ModelParameters[FloatOrArray]) -> tuple[FloatOrArray, ...]:
    """The integrator's state (x1, x2, x3, x4, mu*x5, x6) of a physical state x1..x6."""
    return (x[0], x[1], x[2], x[3], x[4] * p.mu, x[5])


def from_scaled(y: Sequence[FloatOrArray], p: ModelParameters[FloatOrArray]) -> tuple[FloatOrArray, ...]:
    """The physical state x1..x6 (SI) of an integrator state (x1, x2, x3, x4, mu*x5, x6)."""
    return (y[0], y[1], y[2], y[3], y[4] / p.mu, y[5])


def state_derivative(x: FloatArray, u: Real, r: Real,
                     params: ModelParameters[FloatArray]) -> FloatArray:
    """dx/dt in physical units for x of shape (..., 6): the f(t, x, u) of python-control."""
    x = np.asarray(x, dtype=float)
    cols = tuple(x[..., i] for i in range(6))
    dy = scaled_vector_field(to_scaled(cols, params), np.asarray(u, float), np.asarray(r, float),
                             params, VECTOR)
    out: FloatArray = np.stack(from_scaled(dy, params), axis=-1)
    return out


@dataclass(frozen=True)
class PlantOutputs(Generic[FloatOrArray]):
    """What a sensor package would report, SI: floats for one plant, arrays for a batch."""

    body_acceleration: FloatOrArray  # x2' [m/s^2]
    suspension_travel: FloatOrArray  # x1 - x3 [m]
    spool_on_stop: Flag  # |x6| at the hard stop [bool]
    travel_exceeded: Flag  # |x1 - x3| > travel limit [bool]


def outputs(x: Sequence[FloatOrArray], params: ModelParameters[FloatOrArray]) -> PlantOutputs[FloatOrArray]:
    """Body acceleration, suspension travel and limit flags for a physical state x1..x6."""
    x1, x2, x3, x4, x5, x6 = (x[i] for i in range(6))
    zeta = x1 - x3
    accel = (params.area * x5 - params.k_a * zeta - params.c_a * (x2 - x4)) / params.m_b
    return PlantOutputs(
        body_acceleration=accel,
        suspension_travel=zeta,
        spool_on_stop=on_stop(x6, params.spool_limit),
        travel_exceeded=abs(zeta) > params.travel_limit,
    )
