"""numba kernels for one controller's law step, for the delay compensator's period and for a whole
offline run, compiled from the laws' own Python source (``law_kernel``).

Imported only by the compiled law path (numba takes ~0.4 s to import). Nothing here restates a
law: ``compile_shared`` compiles the functions a law is made of (its ``LawFunctions``: evaluate,
advance, estimate, and what they call, down to filter_target and the servovalve's flow factor)
from their code objects, with each global name that is a Python function bound to its compiled
form, ``ops`` the float functions of ``elementwise.SCALAR`` (``numba_scalar_ops``) and ``terms``
the generated L(.) terms compiled (``numba_law_terms``: ``generated_laws_compiled``, the
generator's numba twin of generated_laws, emitted from the same sympy expressions). A changed
law, a new gain or a new law function is therefore compiled as it is written; only the names a
law reads its parameters by come from the dataclasses (``PlantParameters``, the law's
``gains_type``).

- ``law_step``: one law's ``evaluate`` + ``advance`` (``Controller.step_components``);
- ``period_step``: ``DelayCompensator.step`` for ``predictor`` and ``profile`` after the road
  estimate: the prediction over the d commands in flight (the plant's compiled
  ``single_profile_interval``, a held command being a constant profile, bit for bit the held
  interval) and the law once (``predictor``) or M times along the predicted substeps
  (``profile``, the plant's ``single_free_substep`` between them): one call per period;
- ``run_loop``: ``suspension_sim.simulate``'s sample loop for one plant on the compiled RK4
  kernel and a law without compensation, the whole run in one call (``offline_run``).

Bit for bit the Python path: no fast-math (no reassociation, no fused multiply-add), the
libm's exp, expm1 and pow (``libm_pow`` for the generated terms' powers, which numba would
multiply out), and min/max/where as Python evaluates them (``numba_scalar_ops``). What differs is
only how a diverging loop is reported: Python raises OverflowError from ``**`` and ``math.exp``
where these kernels produce inf, so a loop that overflows is reported as diverged by the
finiteness checks (possibly a step later, if an intermediate inf cancels).

The plant parameters and gains come as one float64 vector (``compiled_law_terms.law_vector``:
the fields of ``PlantParameters`` then of the law's gains type), which each law's step turns into
named tuples by field name (its ``unpack``, generated from the dataclass fields below): numba
types a vector argument in well under a microsecond, where typing two named tuples of 14 floats
costs ~10 us a call. numba's cache checks only the timestamp of the file defining a function, so
an edit of a file these kernels compile code from would go unnoticed by their cache;
``law_kernel`` drops this module's cache when any of ``source_files()`` changes.
"""

from __future__ import annotations

import dataclasses
import math
import types
from collections import namedtuple
from pathlib import Path
from typing import Callable

import numba
import numpy as np

from quarter_car_plant import numba_rk4_kernel, servovalve
from quarter_car_plant.elementwise import ElementOps, ops_for
from quarter_car_plant.numba_rk4_kernel import (
    single_free_substep,
    single_hold_interval,
    single_profile_interval,
)
from quarter_car_plant.parameters import PlantParameters
from suspension_controllers import (
    compiled_law_terms,
    filter_target,
    generated_laws_compiled,
    libm_pow,
    numba_law_terms,
    numba_scalar_ops,
)
from suspension_controllers.adaptive_backstepping import AdaptiveBackstepping
from suspension_controllers.adaptive_immersion_invariance import AdaptiveImmersionInvariance
from suspension_controllers.backstepping import Backstepping
from suspension_controllers.base import SourcedLaw
from suspension_controllers.immersion_invariance import ImmersionInvariance
from suspension_controllers.law_kernel import LAW_IDS

# cache=True: the entry points, compiled once per source version (~10 s here), then loaded from
# __pycache__; what they call is compiled into them (``_inner``: no cache of its own)
_jit = numba.njit(cache=True, fastmath=False, error_model="numpy")
_inner = numba.njit(fastmath=False, error_model="numpy")

# period_step's modes (DelayCompensator.compensation)
PREDICTOR, PROFILE = 0, 1
# period_step's status: what went wrong, for the Python wrapper to raise as the Python path does
OK, PREDICTION_NOT_FINITE, SUBSTEP_NOT_FINITE, LAW_NOT_FINITE = 0, 1, 2, 3
# period_step's output vector: the predicted state, then the first and the last law evaluation of
# the period (u, four errors, theta, the xb it used), the internal state after it, the last state
OUT_PREDICTED, OUT_FIRST, OUT_LAST, OUT_NEXT, OUT_LAST_X, OUT_SIZE = 0, 6, 13, 20, 22, 28


# --- elementwise.SCALAR as numba functions (numba_scalar_ops) -----------------------------------

_missing = [f.name for f in dataclasses.fields(ElementOps) if not hasattr(numba_scalar_ops, f.name)]
if _missing:
    raise ImportError(f"numba_scalar_ops lacks elementwise.Ops's {', '.join(_missing)}")


def _generated(source: str, namespace: dict[str, object], name: str) -> Callable[..., tuple[float, ...]]:
    # a function from source text built here from field lists (no input reaches it)
    exec(compile(source, f"<numba_law_step {name}>", "exec"), namespace)  # noqa: S102
    function = namespace[name]
    assert callable(function)
    return function


@_inner
def _ops_for(value):
    # elementwise.ops_for on a float
    return numba_scalar_ops


# --- the laws' Python functions, compiled -----------------------------------------------------

#: Python function -> what numba compiles in its place (floats only; everything else is compiled
#: as written)
SUBSTITUTES: dict[object, object] = {ops_for: _ops_for, **{
    function: float_form for function, float_form in filter_target.FLOAT_FORMS.items()}}
_compiled: dict[object, object] = {}
_source_files: set[Path] = set()


def compile_shared(function: types.FunctionType) -> object:
    """numba's form of a Python function of the laws: the same code object, with each global name
    that is a Python function bound to its compiled form (recursively) and the ``SUBSTITUTES``
    in place of what numba cannot compile. Its file joins ``source_files()``."""
    done = _compiled.get(function)
    if done is not None:
        return done
    substitute = SUBSTITUTES.get(function)
    if isinstance(substitute, numba.core.registry.CPUDispatcher):
        _compiled[function] = substitute
        return substitute
    target = substitute if isinstance(substitute, types.FunctionType) else function
    namespace = dict(target.__globals__)
    clone = types.FunctionType(target.__code__, namespace, target.__name__, target.__defaults__,
                               target.__closure__)
    clone.__qualname__ = target.__qualname__
    compiled = _inner(clone)  # compiled on first call: the names are bound below, before that
    _compiled[function] = compiled
    _source_files.add(Path(target.__code__.co_filename))
    for name in target.__code__.co_names:
        value = namespace.get(name)
        if isinstance(value, types.FunctionType):
            namespace[name] = compile_shared(value)
    return compiled


def source_files() -> list[Path]:
    """The files whose code the kernels of this module run (``law_kernel``'s cache digest)."""
    modules = (numba_rk4_kernel, generated_laws_compiled, libm_pow, compiled_law_terms, servovalve,
               numba_scalar_ops, numba_law_terms)
    return sorted(_source_files | {Path(str(m.__file__)) for m in modules})


@_inner
def _errors2(errors):
    return errors[0], errors[1], math.nan, math.nan


@_inner
def _errors4(errors):
    return errors[0], errors[1], errors[2], errors[3]


_ERRORS = {2: _errors2, 4: _errors4}  # the error coordinates, NaN-padded to four

_STEP = """
def step(x, xb, estimator, dt, pg):
    p = LawPlant({plant})
    g = LawGains({gains})
    ops = scalar_ops
    ev = evaluate(x, xb, estimator, p, g, ops, terms)
    xb_next, estimator_next = advance(x, xb, estimator, ev, dt, p, g, ops)
    e1, e2, e3, e4 = errors(ev.errors)
    return ev.u, e1, e2, e3, e4, ev.theta, xb_next, estimator_next, estimate(x, estimator_next, g, ops)
"""


def _law_step_function(cls: type[SourcedLaw]) -> object:
    """One law's compiled step: (x, xb, estimator, dt, pg) -> (u, e1..e4, theta, xb and estimator
    after dt, the theta the next step starts from): ``SourcedLaw.evaluate``, ``advance`` and
    ``estimate`` on floats, the parameters read by name from the vector ``pg``."""
    plant_fields = [f.name for f in dataclasses.fields(PlantParameters)]
    gains_fields = [f.name for f in dataclasses.fields(cls.gains_type)]
    gains_tuple = namedtuple(f"{cls.__name__}GainsTuple", gains_fields)  # type: ignore[misc]
    gains_tuple.__module__ = __name__
    globals()[gains_tuple.__name__] = gains_tuple  # where pickle looks for it (numba's cache)
    plant = ", ".join(f"{name}=pg[{i}]" for i, name in enumerate(plant_fields))
    gains = ", ".join(f"{name}=pg[{i + len(plant_fields)}]" for i, name in enumerate(gains_fields))
    law = cls.law
    namespace: dict[str, object] = {
        "LawPlant": compiled_law_terms.LawPlant, "LawGains": gains_tuple, "scalar_ops": numba_scalar_ops,
        "evaluate": compile_shared(law.evaluate), "advance": compile_shared(law.advance),  # type: ignore[arg-type]
        "estimate": compile_shared(law.estimate),  # type: ignore[arg-type]
        "terms": numba_law_terms,
        "errors": _ERRORS[len(cls.error_names)]}
    return _inner(_generated(_STEP.format(plant=plant, gains=gains), namespace, "step"))


#: the laws with a compiled step, by ``law_kernel.LAW_IDS``
LAWS: dict[int, type[SourcedLaw]] = {
    LAW_IDS[cls.name]: cls
    for cls in (Backstepping, ImmersionInvariance, AdaptiveBackstepping, AdaptiveImmersionInvariance)}
if sorted(LAWS) != list(range(len(LAW_IDS))):
    raise ImportError(f"numba_law_step.LAWS has ids {sorted(LAWS)}, law_kernel.LAW_IDS {LAW_IDS}")

_DISPATCH = "def dispatch(law, x, xb, estimator, dt, pg):\n" + "".join(
    f"    if law == {law_id}:\n        return step{law_id}(x, xb, estimator, dt, pg)\n"
    for law_id in sorted(LAWS)[:-1]
) + f"    return step{max(LAWS)}(x, xb, estimator, dt, pg)\n"
_law_step = _inner(_generated(
    _DISPATCH, {f"step{law_id}": _law_step_function(cls) for law_id, cls in LAWS.items()}, "dispatch"))


@_jit
def law_step(law, x1, x2, x3, x4, x5, x6, xb, estimator, dt, pg):
    """(u, four error coordinates (I&I: eta1, eta2, NaN, NaN), the theta used, xb and estimator
    after dt): ``evaluate`` then ``advance`` of the law with id ``law``; pg: ``law_vector``."""
    u, e1, e2, e3, e4, theta, xb_next, est_next, _ = _law_step(
        law, (x1, x2, x3, x4, x5, x6), xb, estimator, dt, pg)
    return u, e1, e2, e3, e4, theta, xb_next, est_next


# --- the delay compensator's period -------------------------------------------------------------

@_inner
def _finite6(a, b, c, d, e, f):
    return (math.isfinite(a) and math.isfinite(b) and math.isfinite(c) and math.isfinite(d)
            and math.isfinite(e) and math.isfinite(f))


@_inner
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
        u, e1, e2, e3, e4, theta, xb_next, est_next, _ = _law_step(
            law, (z1, z2, z3, z4, z5, z6), xb, estimator, h, pg)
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


# --- a whole offline run ----------------------------------------------------------------------

# run_loop's status
PLANT_NOT_FINITE = 4
# run_loop's record columns: the command, the command applied over the sample, the filter state
# the law used, its theta, four error coordinates, then the internal state after the sample
# (xb, the theta the next sample starts from)
REC_U, REC_APPLIED, REC_XB, REC_THETA, REC_ERRORS, REC_XB_NEXT, REC_THETA_NEXT, REC_SIZE = (
    0, 1, 2, 3, 4, 8, 9, 10)


@_jit
def run_loop(law, y0, xb, estimator, law_dt, plant_dt, substeps, roads, pv, pg, limit, pending,
             states, records, info):
    """``suspension_sim.simulate``'s sample loop for one plant (``QuarterCarPlant`` on the compiled
    kernel, ``SampledPlant`` with d = ``pending.shape[0]`` samples of delay) and a law without
    compensation: per sample k, x_k from the plant's scaled state, the law step (``law_step``),
    the command clipped to +-``limit`` and, but after the last sample, the plant's hold interval
    (``single_hold_interval``) with the command d samples old and the road ``roads[k]``.

    ``y0``: the plant's scaled state; ``pending``: the commands in the delay line, oldest first
    (moved on in place); ``states`` (n, 6) and ``records`` (n, REC_SIZE): what the simulator
    records, written for the samples done. Returns (status, k): OK and n, LAW_NOT_FINITE at
    sample k (nothing recorded for it; ``info``: u, xb and estimator after it) or
    PLANT_NOT_FINITE after recording sample k (``info``: the command applied, then the scaled
    state the interval gave); ``info`` ends with the plant's scaled state, xb and the estimator
    state after the last sample done (``info[7:15]``)."""
    n = states.shape[0]
    mu = pv[10]  # compiled_integrator.SINGLE_PARAMETER_ENTRIES: the plant's mu
    y1, y2, y3, y4, y5, y6 = y0[0], y0[1], y0[2], y0[3], y0[4], y0[5]
    d = pending.shape[0]
    head = 0
    status, done = OK, n
    for k in range(n):
        x = (y1, y2, y3, y4, y5 / mu, y6)  # model.from_scaled
        u, e1, e2, e3, e4, theta, xb_next, est_next, theta_next = _law_step(
            law, x, xb, estimator, law_dt, pg)
        if not (math.isfinite(u) and math.isfinite(xb_next) and math.isfinite(est_next)):
            info[0], info[1], info[2] = u, xb_next, est_next
            status, done = LAW_NOT_FINITE, k
            break
        # sampled_plant.clip_command on a float
        clipped = limit if u > limit else -limit if u < -limit else u
        states[k, 0], states[k, 1], states[k, 2] = x[0], x[1], x[2]
        states[k, 3], states[k, 4], states[k, 5] = x[3], x[4], x[5]
        records[k, REC_U] = u
        records[k, REC_APPLIED] = pending[head] if d else clipped
        records[k, REC_XB] = xb
        records[k, REC_THETA] = theta
        records[k, REC_ERRORS], records[k, REC_ERRORS + 1] = e1, e2
        records[k, REC_ERRORS + 2], records[k, REC_ERRORS + 3] = e3, e4
        records[k, REC_XB_NEXT] = xb_next
        records[k, REC_THETA_NEXT] = theta_next
        xb, estimator = xb_next, est_next
        if k < n - 1:
            applied = clipped
            if d:
                applied = pending[head]
                pending[head] = clipped
                head = (head + 1) % d
            v1, v2, v3, v4, v5, v6 = single_hold_interval(
                y1, y2, y3, y4, y5, y6, applied, roads[k, 0], roads[k, 1], plant_dt, substeps, pv)
            if not _finite6(v1, v2, v3, v4, v5, v6):
                info[0], info[1], info[2], info[3], info[4], info[5], info[6] = (
                    applied, v1, v2, v3, v4, v5, v6)
                status, done = PLANT_NOT_FINITE, k
                break
            y1, y2, y3, y4, y5, y6 = v1, v2, v3, v4, v5, v6
    info[7], info[8], info[9], info[10], info[11], info[12] = y1, y2, y3, y4, y5, y6
    info[13], info[14] = xb, estimator
    # the delay line oldest first again, as the Python deque holds it
    if d and head:
        rotated = np.empty(d)
        for j in range(d):
            rotated[j] = pending[(head + j) % d]
        pending[:] = rotated
    return status, done
