"""numba-compiled RK4 of one hold interval, for a batch and for one plant (``compiled_integrator``).

Imported only when a compiled kernel is used: numba takes ~0.4 s to import, which a process on
the pure-Python plant need not pay. ``vector_field`` is ``model.scaled_vector_field`` with
``servovalve.flow_factor`` and ``spool_rate`` on floats.

- ``hold_interval`` (the batch plant): ``integrator.rk4_hold_scalar6`` for every member (column)
  of y, the same operations in the same order;
- ``single_hold_interval`` (``QuarterCarPlant(kernel="compiled")``, the plant node's and the
  offline simulator's): ``plant.integrate_hold`` on floats, every substep of one sample in one
  call, then the spool put back on its stop exactly as ``min(max(y6, -lim), lim)`` does. The
  arguments are floats, one int and one float64 vector, the result a plain tuple: no type is
  made at run time, so numba's on-disk cache is found again in a new process;
- ``single_profile_interval`` (``QuarterCarPlant.step_profile`` on the compiled kernel):
  ``plant.integrate_profile``, sub-command m of a float64 vector held over substep m.

Both equal the pure-Python plant bit for bit (tests/quarter_car_plant/test_compiled_integrator.py,
tests/quarter_car_plant/test_single_compiled_plant.py). numba keeps IEEE semantics here: no fast-math, so no
reassociation and no fused multiply-add, and ``error_model="numpy"`` makes a division by zero
inf/NaN (the batch plant flags the member, the single plant raises ``PlantDivergedError`` as
its Python path does) instead of raising ZeroDivisionError.

Both kernels live in this one file on purpose: numba's cache checks only the timestamp of the
file that defines a function, so a kernel in another module calling ``vector_field`` would keep
running the old field from its cache after an edit here (tried: a re-associated product in
``vector_field`` went unnoticed by a kernel in numba_plant_kernel.py).
"""

import math

import numba

# cache=True: compiled once per source version (1-2 s), then loaded from __pycache__ (~0.1 s)
_jit = numba.njit(cache=True, fastmath=False, error_model="numpy")


@_jit
def vector_field(y1, y2, y3, y4, y5, y6, u, r, m_b, m_us, k_a, c_a, k_t, area, gamma, beta, theta, tau,
                 mu, p_s, limit):
    """dy/dt of the scaled state, ``model.scaled_vector_field`` on floats (spool stop included)."""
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
    """One RK4 stage of every batch member: ``out`` = dy/dt at ``x`` + ``c`` * ``k`` (into buffers)."""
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
    """The batch plant's hold interval: ``y`` (6, N) advanced in place over dt, u held, road first-order."""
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


@_jit
def single_substep(y1, y2, y3, y4, y5, y6, u, r0, r_rate, ti, h, hh, h6,
                   m_b, m_us, k_a, c_a, k_t, area, gamma, beta, theta, tau, mu, p_s, lim):
    """One RK4 substep of one plant on floats, ``integrator.rk4_hold_scalar6``'s operations."""
    # one RK4 substep of integrator.rk4_hold_scalar6 from stage time ti, operation for operation
    r_start = r0 + r_rate * ti
    r_mid = r0 + r_rate * (ti + hh)
    r_end = r0 + r_rate * (ti + h)
    a1, a2, a3, a4, a5, a6 = vector_field(
        y1, y2, y3, y4, y5, y6, u, r_start,
        m_b, m_us, k_a, c_a, k_t, area, gamma, beta, theta, tau, mu, p_s, lim)
    b1, b2, b3, b4, b5, b6 = vector_field(
        y1 + hh * a1, y2 + hh * a2, y3 + hh * a3, y4 + hh * a4, y5 + hh * a5, y6 + hh * a6, u, r_mid,
        m_b, m_us, k_a, c_a, k_t, area, gamma, beta, theta, tau, mu, p_s, lim)
    c1, c2, c3, c4, c5, c6 = vector_field(
        y1 + hh * b1, y2 + hh * b2, y3 + hh * b3, y4 + hh * b4, y5 + hh * b5, y6 + hh * b6, u, r_mid,
        m_b, m_us, k_a, c_a, k_t, area, gamma, beta, theta, tau, mu, p_s, lim)
    d1, d2, d3, d4, d5, d6 = vector_field(
        y1 + h * c1, y2 + h * c2, y3 + h * c3, y4 + h * c4, y5 + h * c5, y6 + h * c6, u, r_end,
        m_b, m_us, k_a, c_a, k_t, area, gamma, beta, theta, tau, mu, p_s, lim)
    return (
        y1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
        y2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
        y3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
        y4 + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4),
        y5 + h6 * (a5 + 2.0 * b5 + 2.0 * c5 + d5),
        y6 + h6 * (a6 + 2.0 * b6 + 2.0 * c6 + d6),
    )


@_jit
def clamp_spool(y6, lim):
    """The spool put back on its stop, ``min(max(y6, -lim), lim)``."""
    # min(max(y6, -lim), lim) as Python evaluates it: max(a, b) is b only if b > a, min(a, b) is
    # b only if b < a, so a NaN spool stays NaN (and is reported as a divergence) as in plant.py
    low = -lim
    if low > y6:
        y6 = low
    if lim < y6:
        y6 = lim
    return y6


@_jit
def single_hold_interval(y1, y2, y3, y4, y5, y6, u, r0, r_rate, dt, substeps, p):
    """``plant.integrate_hold`` on floats: every substep of one sample, then the spool on its stop."""
    # plant.integrate_hold: u held over every substep; p: compiled_integrator.SINGLE_PARAMETER_ENTRIES
    h = dt / substeps
    hh = 0.5 * h
    h6 = h / 6.0
    for i in range(substeps):
        y1, y2, y3, y4, y5, y6 = single_substep(
            y1, y2, y3, y4, y5, y6, u, r0, r_rate, 0.0 + i * h, h, hh, h6,
            p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12])
    return (y1, y2, y3, y4, y5, clamp_spool(y6, p[12]))


@_jit
def single_profile_interval(y1, y2, y3, y4, y5, y6, commands, r0, r_rate, dt, p):
    """``plant.integrate_profile`` on floats: sub-command m of ``commands`` held over substep m."""
    # plant.integrate_profile: commands[i] held over substep i of M = len(commands), the road
    # first-order over the whole period, the spool clamped once at the end
    substeps = commands.shape[0]
    h = dt / substeps
    hh = 0.5 * h
    h6 = h / 6.0
    for i in range(substeps):
        y1, y2, y3, y4, y5, y6 = single_substep(
            y1, y2, y3, y4, y5, y6, commands[i], r0, r_rate, 0.0 + i * h, h, hh, h6,
            p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12])
    return (y1, y2, y3, y4, y5, clamp_spool(y6, p[12]))


@_jit
def single_free_substep(y1, y2, y3, y4, y5, y6, u, r0, r_rate, h, p):
    """One RK4 substep over h [s] without the spool stop (the delay compensator's profile)."""
    # integrator.rk4_hold_scalar6(..., dt=h, substeps=1): one RK4 substep from stage time 0, the
    # spool not clamped (a profile's prediction clamps once, at the period's end, as the plant does)
    return single_substep(
        y1, y2, y3, y4, y5, y6, u, r0, r_rate, 0.0, h / 1, 0.5 * (h / 1), (h / 1) / 6.0,
        p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12])
