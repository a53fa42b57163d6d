"""The numba-compiled RK4 of one hold interval for a batch (``compiled_integrator`` wraps it).

Imported only when the compiled kernel is used: numba takes ~0.4 s to import, which the plant
node and the offline single runs need not pay. ``vector_field`` is ``model.scaled_vector_field``
with ``servovalve.flow_factor`` and ``spool_rate`` on floats; ``hold_interval`` is
``integrator.rk4_hold_scalar6`` for every member (column) of y, the same operations in the same
order. numba keeps IEEE semantics here: no fast-math, so no reassociation and no fused
multiply-add, and ``error_model="numpy"`` makes a division by zero inf/NaN (the batch plant
flags the member) instead of raising.
"""

import math

import numba

# cache=True: compiled once per source version (1-2 s), then loaded from __pycache__ (~0.1 s)
_jit = numba.njit(cache=True, fastmath=False, error_model="numpy")


@_jit
def vector_field(y1, y2, y3, y4, y5, y6, u, r, m_b, m_us, k_a, c_a, k_t, area, gamma, beta, theta, tau,
                 mu, p_s, limit):
    # model.scaled_vector_field with servovalve.flow_factor and spool_rate, on floats
    x5 = y5 / mu
    zeta = y1 - y3
    s = y2 - y4
    spring_damper = k_a * zeta + c_a * s
    force = area * x5
    sgn = 1.0 if y6 > 0.0 else (-1.0 if y6 < 0.0 else 0.0)  # elementwise._sign
    d = p_s - sgn * x5
    w3 = math.copysign(math.sqrt(math.fabs(d)), d)
    x5_dot = gamma * y6 * w3 - beta * x5 - theta * s  # theta = alpha * area, as p.alpha * p.area
    rate = (u - y6) / tau
    if math.fabs(y6) >= limit and y6 * rate > 0.0:
        rate = 0.0
    return (
        y2,
        (force - spring_damper) / m_b,
        y4,
        (spring_damper - k_t * (y3 - r) - force) / m_us,
        mu * x5_dot,
        rate,
    )


@_jit
def rk4_stage(x, c, k, p, u, r0, r_rate, s, mu, p_s, limit, y, out):
    # k = f(x) at stage time s for every member, then out = y + c k (the next stage's input).
    # Members are the inner loop: their stages are independent, so the CPU overlaps them (and
    # may use SIMD), where one member's chain of divisions and a square root runs alone.
    for j in range(x.shape[1]):
        k1, k2, k3, k4, k5, k6 = vector_field(
            x[0, j], x[1, j], x[2, j], x[3, j], x[4, j], x[5, j], u[j], r0[j] + r_rate[j] * s,
            p[0, j], p[1, j], p[2, j], p[3, j], p[4, j], p[5, j], p[6, j], p[7, j], p[8, j], p[9, j],
            mu, p_s, limit,
        )
        k[0, j], k[1, j], k[2, j], k[3, j], k[4, j], k[5, j] = k1, k2, k3, k4, k5, k6
        out[0, j] = y[0, j] + c * k1
        out[1, j] = y[1, j] + c * k2
        out[2, j] = y[2, j] + c * k3
        out[3, j] = y[3, j] + c * k4
        out[4, j] = y[4, j] + c * k5
        out[5, j] = y[5, j] + c * k6


@_jit
def hold_interval(y, u, r0, r_rate, p, mu, p_s, limit, dt, substeps, ka, kb, kc, kd, stage):
    # integrator.rk4_hold_scalar6 for each member (column) of y, in place; ka..kd, stage: buffers
    h = dt / substeps
    hh = 0.5 * h
    h6 = h / 6.0
    for i in range(substeps):
        ti = 0.0 + i * h
        rk4_stage(y, hh, ka, p, u, r0, r_rate, ti, mu, p_s, limit, y, stage)
        rk4_stage(stage, hh, kb, p, u, r0, r_rate, ti + hh, mu, p_s, limit, y, stage)
        rk4_stage(stage, h, kc, p, u, r0, r_rate, ti + hh, mu, p_s, limit, y, stage)
        rk4_stage(stage, 0.0, kd, p, u, r0, r_rate, ti + h, mu, p_s, limit, y, stage)  # (stage unused)
        for c in range(6):
            for j in range(y.shape[1]):
                y[c, j] = y[c, j] + h6 * (ka[c, j] + 2.0 * kb[c, j] + 2.0 * kc[c, j] + kd[c, j])
