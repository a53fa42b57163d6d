"""numba kernels for one controller's law step and for the delay compensator's period (``law_kernel``).

Imported only by the compiled law path (numba takes ~0.4 s to import). Everything is floats:

- ``law_step``: one law's ``evaluate`` + ``advance`` (``Controller.step_components``) for the four
  model-based laws, ``LAW_IDS`` in ``law_kernel``: steps 1-2 (filter_target), the generated terms
  (generated_laws_compiled), the law's algebra and the exact filter / estimator update, each
  written with the operations of its Python source in the same order;
- ``period_step``: ``DelayCompensator.step`` for ``predictor`` and ``profile`` after the road
  estimate: the prediction over the d commands in flight (the plant's compiled
  ``single_profile_interval``, a held command being a constant profile, bit for bit the held
  interval) and the law once (``predictor``) or M times along the predicted substeps
  (``profile``, the plant's ``single_free_substep`` between them): one call per period.

Bit for bit the Python path: no fast-math (no reassociation, no fused multiply-add), the
libm's exp, expm1 and pow (``libm_pow`` for the generated terms' powers, which numba would
multiply out), and min/max/where written as Python evaluates them. What differs is only how a
diverging loop is reported: Python raises OverflowError from ``**`` and ``math.exp`` where these
kernels produce inf, so a loop that overflows is reported as diverged by the finiteness checks
(possibly a step later, if an intermediate inf cancels).

The plant parameters and gains come as one float64 vector (``law_vector``: the fields of
``compiled_law_terms.LawPlant`` then ``LawGains``), which the kernels turn into those named tuples
(the generated terms read ``p.m_b``, ``g.c1``): numba types a vector argument in well under a
microsecond, where typing two named tuples of 14 floats costs ~10 us a call. numba's cache checks only
the timestamp of the file defining a function, so an edit of a file these kernels call into would
go unnoticed by their cache; ``law_kernel`` drops this module's cache when any of those files
changes (``DEPENDENCIES``).
"""

import math

import numba

from quarter_car_plant.numba_rk4_kernel import single_free_substep, single_profile_interval
from suspension_controllers import generated_laws_compiled
from suspension_controllers.compiled_law_terms import LawGains, LawPlant

# cache=True: compiled once per source version (~10 s here), then loaded from __pycache__
_jit = numba.njit(cache=True, fastmath=False, error_model="numpy")

_backstepping_generated = _jit(generated_laws_compiled.backstepping_terms)
_immersion_invariance_generated = _jit(generated_laws_compiled.immersion_invariance_terms)

# the law ids (law_kernel.LAW_IDS)
BACKSTEPPING, IMMERSION_INVARIANCE, ADAPTIVE_BACKSTEPPING, ADAPTIVE_IMMERSION_INVARIANCE = 0, 1, 2, 3
# period_step's modes (DelayCompensator.compensation)
PREDICTOR, PROFILE = 0, 1
# period_step's status: what went wrong, for the Python wrapper to raise as the Python path does
OK, PREDICTION_NOT_FINITE, SUBSTEP_NOT_FINITE, LAW_NOT_FINITE = 0, 1, 2, 3
W3_CLAMP = 0.5  # servovalve.W3_CLAMP
# period_step's output vector: the predicted state, then the first and the last law evaluation of
# the period (u, four errors, theta, the xb it used), the internal state after it, the last state
OUT_PREDICTED, OUT_FIRST, OUT_LAST, OUT_NEXT, OUT_LAST_X, OUT_SIZE = 0, 6, 13, 20, 22, 28


# _tuples below spells the fields out by position: it must be rewritten if they change
assert len(LawPlant._fields) == 14 and len(LawGains._fields) == 14, "numba_law_step._tuples is stale"


@_jit
def _tuples(v):
    # law_vector -> (LawPlant, LawGains)
    p = LawPlant(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12], v[13])
    g = LawGains(v[14], v[15], v[16], v[17], v[18], v[19], v[20], v[21], v[22], v[23], v[24], v[25],
                 v[26], v[27])
    return p, g


@_jit
def _sign(v):
    # elementwise._sign
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@_jit
def _flow(x5, x6, p_s):
    # servovalve.flow_factor and clamped_flow_factor
    d = p_s - _sign(x6) * x5
    w3 = math.copysign(math.sqrt(math.fabs(d)), d)
    if math.fabs(w3) <= W3_CLAMP:
        w3c = W3_CLAMP if w3 >= 0.0 else -W3_CLAMP
    else:
        w3c = w3
    return w3, w3c


@_jit
def _target(x1, x2, x3, x4, xb, p, g):
    # filter_target.target_terms with phi_derivatives; max(a, b) is b only if b > a and min(a, b)
    # b only if b < a, as Python's min and max
    zeta = x1 - x3
    s = x2 - x4
    low = -g.m1
    clipped = low if low > zeta else zeta
    clipped = g.m1 if g.m1 < clipped else clipped
    d = zeta - clipped
    d_over_m2 = d / g.m2
    d2 = d_over_m2 * d_over_m2
    inv_m2 = 1.0 / g.m2
    phi0 = d2 * d2
    phi1 = 4.0 * d2 * d_over_m2 * inv_m2
    phi2 = 12.0 * d2 * inv_m2 * inv_m2
    phi3 = 24.0 * d_over_m2 * inv_m2 * inv_m2 * inv_m2
    e = g.eps0 + g.kappa1 * phi0
    e_prime = g.kappa1 * phi1
    c1 = g.c1
    z1 = x1 - xb
    alpha1 = -c1 * z1 - e * zeta
    z2 = x2 - alpha1
    f_d = p.k_a * zeta + p.c_a * s + p.m_b * (
        -(c1 + g.c2) * z2 + (c1 * c1 - 1.0 + c1 * e) * z1 - e * s - e_prime * s * zeta
    )
    return zeta, s, phi0, phi1, phi2, phi3, e, z1, z2, f_d


@_jit
def _relaxation_factor(a, dt):
    # filter_target.relaxation_factor on floats
    x = a * dt
    if abs(x) < 1e-6:
        return dt * (1.0 - 0.5 * x)
    return dt * (-math.expm1(-x) / x)


@_jit
def _advance_filter(xb, x3, e, dt):
    return x3 + (xb - x3) * math.exp(-e * dt)


@_jit
def _backstepping(x1, x2, x3, x4, x5, x6, xb, theta, p, g):
    # backstepping.backstepping_terms: (e, s, z1, z2, w3c, w2, z3, z4, alpha4, dz3_dxb,
    # dalpha3_dx5, dalpha3_dxb)
    zeta, s, phi0, phi1, phi2, phi3, e, z1, z2, f_d = _target(x1, x2, x3, x4, xb, p, g)
    w3, w3c = _flow(x5, x6, p.p_s)
    q = x6 * w3
    mu, gamma, area = p.mu, p.gamma, p.area
    w2 = -p.beta * x5 - theta * s + gamma * q
    lie_fd, dfd_dx4, dfd_dxb, lie_alpha3, dalpha3_dx4, dalpha3_dx5, dalpha3_dxb = _backstepping_generated(
        x1, x2, x3, x4, x5, xb, w2, theta, phi0, phi1, phi2, phi3, p, g
    )
    mu_gamma = mu * gamma
    kt_mus = p.k_t / p.m_us
    z3 = mu * (x5 - f_d / area)
    h3 = -(mu / area) * kt_mus * dfd_dx4
    alpha3 = (
        (-g.c3 * z3 - (area / (mu * p.m_b)) * z2 - g.b3 * h3 * h3 * z3) / mu_gamma
        + (p.beta * x5 + theta * s) / gamma
        + lie_fd / (area * gamma)
    )
    z4 = q - alpha3
    h4 = -kt_mus * dalpha3_dx4
    alpha4 = (
        -g.c4 * z4
        - mu_gamma * z3
        - g.b4 * h4 * h4 * z4
        + q / p.tau
        + math.fabs(x6) * w2 / (2.0 * math.fabs(w3c))
        + lie_alpha3
    )
    return e, s, z1, z2, w3c, w2, z3, z4, alpha4, -(mu / area) * dfd_dxb, dalpha3_dx5, dalpha3_dxb


@_jit
def _immersion_invariance(x1, x2, x3, x4, x5, x6, xb, theta, dt, p, g):
    # immersion_invariance.ImmersionInvariance.evaluate, then FilteredLaw.advance
    zeta, s, phi0, phi1, phi2, phi3, e, z1, z2, f_d = _target(x1, x2, x3, x4, xb, p, g)
    w3, w3c = _flow(x5, x6, p.p_s)
    q = x6 * w3
    gamma, area = p.gamma, p.area
    w2 = -p.beta * x5 - theta * s + gamma * q
    lie_ua, lie_ub = _immersion_invariance_generated(
        x1, x2, x3, x4, x5, xb, w2, theta, phi0, phi1, phi2, phi3, p, g
    )
    u_a = f_d
    eta1 = area * x5 - u_a
    u_b = (theta / gamma) * s + (p.beta * u_a + lie_ua) / (gamma * area)
    eta2 = q - u_b
    eta1_dot = area * w2 - lie_ua
    k1 = g.p1 + g.p2 - p.beta
    k2 = g.p1 * g.p2
    bracket = (
        q / p.tau
        + math.fabs(x6) * w2 / (2.0 * math.fabs(w3c))
        - (k1 * eta1_dot + k2 * eta1) / (gamma * area)
        + lie_ub
    )
    u = (p.tau / w3c) * bracket
    return u, eta1, eta2, math.nan, math.nan, theta, _advance_filter(xb, x3, e, dt), theta


@_jit
def law_step(law, x1, x2, x3, x4, x5, x6, xb, estimator, dt, pg):
    """(u, four error coordinates (I&I: eta1, eta2, NaN, NaN), the theta used, xb and estimator
    after dt): ``evaluate`` then ``advance`` of the law with id ``law``; pg: ``law_vector``."""
    p, g = _tuples(pg)
    return _law_step(law, x1, x2, x3, x4, x5, x6, xb, estimator, dt, p, g)


@_jit
def _law_step(law, x1, x2, x3, x4, x5, x6, xb, estimator, dt, p, g):
    if law == IMMERSION_INVARIANCE:
        return _immersion_invariance(x1, x2, x3, x4, x5, x6, xb, estimator, dt, p, g)
    if law == ADAPTIVE_IMMERSION_INVARIANCE:
        # AdaptiveImmersionInvariance: theta_est = thetahat + k sgn(-s) x5
        theta = estimator + g.k * _sign(x4 - x2) * x5
    else:
        theta = estimator
    e, s, z1, z2, w3c, w2, z3, z4, alpha4, dz3_dxb, dalpha3_dx5, dalpha3_dxb = _backstepping(
        x1, x2, x3, x4, x5, x6, xb, theta, p, g
    )
    xb_next = _advance_filter(xb, x3, e, dt)
    if law == BACKSTEPPING:
        return p.tau * alpha4 / w3c, z1, z2, z3, z4, theta, xb_next, estimator
    if law == ADAPTIVE_IMMERSION_INVARIANCE:
        thetahat_dot = -g.k * _sign(x4 - x2) * w2
        decay = g.k * math.fabs(s)
        return (p.tau * alpha4 / w3c, z1, z2, z3, z4, theta, xb_next,
                estimator + thetahat_dot * _relaxation_factor(decay, dt))
    # ADAPTIVE_BACKSTEPPING (adaptive_backstepping.AdaptiveBackstepping evaluate and advance)
    omega4 = s * (math.fabs(x6) / (2.0 * math.fabs(w3c)) + dalpha3_dx5)
    tau4 = -p.mu * s * z3 + omega4 * z4
    thetahat_dot = (g.adaptation_gain / p.mu) * tau4
    alpha4_tf = alpha4 + (s / p.gamma) * thetahat_dot
    gain = g.adaptation_gain / p.mu
    a = -gain * omega4 * s / p.gamma
    b = gain * (-p.mu * s * dz3_dxb - omega4 * dalpha3_dxb)
    held = _relaxation_factor(-a, dt)
    filtered = math.exp(a * dt) * _relaxation_factor(a + e, dt) - held
    return (p.tau * alpha4_tf / w3c, z1, z2, z3, z4, theta, xb_next,
            estimator + thetahat_dot * held + b * (xb - x3) * filtered)


@_jit
def _finite6(a, b, c, d, e, f):
    return (math.isfinite(a) and math.isfinite(b) and math.isfinite(c) and math.isfinite(d)
            and math.isfinite(e) and math.isfinite(f))


@_jit
def _record(out, at, u, e1, e2, e3, e4, theta, xb):
    out[at] = u
    out[at + 1] = e1
    out[at + 2] = e2
    out[at + 3] = e3
    out[at + 4] = e4
    out[at + 5] = theta
    out[at + 6] = xb


@_jit
def period_step(mode, law, x1, x2, x3, x4, x5, x6, in_flight, roads, xb, estimator, period, pv,
                limit, pg, subs, applied, out):
    """One period of ``DelayCompensator.step`` (``predictor`` or ``profile``) after the road
    estimate, from the measured physical state x. ``in_flight``: (d, M) the commands the plant
    applies over the next d periods (a held command as M equal entries); ``roads``: (d + 1, 2) the
    (r0, r') assumed over each of them and over the period the command takes effect in; ``pv``:
    the nominal model's single-plant parameter vector; ``pg``: the law's ``law_vector``. Writes
    ``subs`` / ``applied`` (M entries, or 1 for ``predictor``: the command as computed and clipped)
    and ``out`` (OUT_*); returns
    (status, the sub-step it concerns). On OK the rows of ``in_flight`` move on by one period, as
    the compensator's queue does: the oldest leaves, the command just computed joins at the end."""
    p, g = _tuples(pg)
    mu = pv[10]  # compiled_integrator.SINGLE_PARAMETER_ENTRIES: the nominal mu
    # _predict: model.to_scaled, the held intervals, model.from_scaled
    y1, y2, y3, y4, y5, y6 = x1, x2, x3, x4, x5 * mu, x6
    z1, z2, z3, z4, z5, z6 = x1, x2, x3, x4, x5, x6
    d = in_flight.shape[0]
    if d:
        for j in range(d):
            y1, y2, y3, y4, y5, y6 = single_profile_interval(
                y1, y2, y3, y4, y5, y6, in_flight[j], roads[j, 0], roads[j, 1], period, pv)
        z1, z2, z3, z4, z5, z6 = y1, y2, y3, y4, y5 / mu, y6
    out[0], out[1], out[2], out[3], out[4], out[5] = z1, z2, z3, z4, z5, z6
    if d and not _finite6(z1, z2, z3, z4, z5, z6):
        return PREDICTION_NOT_FINITE, 0
    if mode == PREDICTOR:
        m_sub = 1
        h = period
    else:
        m_sub = subs.shape[0]
        h = period / m_sub
    r0, r_rate = roads[d, 0], roads[d, 1]
    for m in range(m_sub):
        xb_used = xb
        u, e1, e2, e3, e4, theta, xb_next, est_next = _law_step(
            law, z1, z2, z3, z4, z5, z6, xb, estimator, h, p, g)
        if not (math.isfinite(u) and math.isfinite(xb_next) and math.isfinite(est_next)):
            return LAW_NOT_FINITE, m
        if m == 0:
            _record(out, OUT_FIRST, u, e1, e2, e3, e4, theta, xb_used)
        _record(out, OUT_LAST, u, e1, e2, e3, e4, theta, xb_used)
        out[OUT_LAST_X], out[OUT_LAST_X + 1], out[OUT_LAST_X + 2] = z1, z2, z3
        out[OUT_LAST_X + 3], out[OUT_LAST_X + 4], out[OUT_LAST_X + 5] = z4, z5, z6
        xb, estimator = xb_next, est_next
        subs[m] = u
        # SampledPlant.clip_command's rule (delay_compensation._clip)
        applied[m] = limit if u > limit else -limit if u < -limit else u
        out[OUT_NEXT] = xb
        out[OUT_NEXT + 1] = estimator
        if m < m_sub - 1:
            r_m = r0 + r_rate * (m * h)
            y1, y2, y3, y4, y5, y6 = single_free_substep(y1, y2, y3, y4, y5, y6, applied[m], r_m,
                                                         r_rate, h, pv)
            z1, z2, z3, z4, z5, z6 = y1, y2, y3, y4, y5 / mu, y6
            if not _finite6(z1, z2, z3, z4, z5, z6):
                return SUBSTEP_NOT_FINITE, m
    if d:
        for j in range(d - 1):
            in_flight[j, :] = in_flight[j + 1, :]
        for i in range(in_flight.shape[1]):
            in_flight[d - 1, i] = applied[i] if mode == PROFILE else applied[0]
    return OK, m_sub
