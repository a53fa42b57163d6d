"""The 6-state vector field of the quarter-car (paper eq. 20-21, docs/model.md section 2).

States, SI: x1 body position, x2 body velocity, x3 wheel position, x4 wheel velocity [m, m/s],
x5 load pressure P_L [Pa], x6 spool position [m]. The integrator carries y5 = mu * x5 instead
of x5, because P_L is ~1e7 while the positions are ~1e-2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from quarter_car_plant.elementwise import Ops, ops_for
from quarter_car_plant.parameters import ModelParameters
from quarter_car_plant.servovalve import flow_factor, on_stop, spool_rate

STATE_NAMES = ("x1", "x2", "x3", "x4", "x5", "x6")
STATE_UNITS = ("m", "m/s", "m", "m/s", "Pa", "m")


def scaled_vector_field(
    y: Sequence[Any], u: Any, r: Any, p: ModelParameters, ops: Ops
) -> tuple[Any, Any, Any, Any, Any, Any]:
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


def to_scaled(x: Sequence[Any], p: ModelParameters) -> tuple[Any, ...]:
    return (x[0], x[1], x[2], x[3], x[4] * p.mu, x[5])


def from_scaled(y: Sequence[Any], p: ModelParameters) -> tuple[Any, ...]:
    return (y[0], y[1], y[2], y[3], y[4] / p.mu, y[5])


def state_derivative(x: np.ndarray, u: Any, r: Any, params: ModelParameters) -> np.ndarray:
    """dx/dt in physical units for x of shape (..., 6): the f(t, x, u) of python-control."""
    x = np.asarray(x, dtype=float)
    cols = tuple(x[..., i] for i in range(6))
    dy = scaled_vector_field(to_scaled(cols, params), np.asarray(u, float), np.asarray(r, float),
                             params, ops_for(np.zeros(0)))
    return np.stack(from_scaled(dy, params), axis=-1)


@dataclass(frozen=True)
class PlantOutputs:
    """What a sensor package would report, SI."""

    body_acceleration: Any  # x2' [m/s^2]
    suspension_travel: Any  # x1 - x3 [m]
    spool_on_stop: Any  # |x6| at the hard stop [bool]
    travel_exceeded: Any  # |x1 - x3| > travel limit [bool]


def outputs(x: Sequence[Any], params: ModelParameters) -> PlantOutputs:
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
