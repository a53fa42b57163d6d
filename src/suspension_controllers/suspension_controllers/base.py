"""The abstract control law: measured state + internal state -> valve command, then advance.

A controller is built with the *nominal* plant parameters it believes and its gains. Its
internal state is the nonlinear filter state xb (the paper's x3-bar) and an estimator state
(the parameter estimate thetahat for adaptive laws; the fixed theta the law uses otherwise).

State formats accepted by ``reset`` and ``step`` (SI, x5 = P_L in Pa):
- a sequence of 6 floats, or a numpy array of shape (6,): one plant, fast float path, u is a float;
- a sequence of 6 numpy arrays of shape (N,): a batch of N plants, u has shape (N,);
- a numpy array of shape (N, 6) (``BatchQuarterCarPlant.state``): the same batch.

Sample timing (docs/architecture.md, rig timeline): ``step(t_k, x_k, dt)`` computes u_k from x_k
and the internal state at t_k, then advances the internal state to t_k + dt with x held at x_k.

On floats a law runs its Python code or, with ``law_kernel="compiled"`` (``law_kernel``), the
same step compiled with numba, bit for bit.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, Callable, ClassVar, Generic, NamedTuple, Protocol, Sequence, TypeGuard, TypeVar, cast

import numpy as np

from quarter_car_plant.elementwise import SCALAR, VECTOR, Ops
from quarter_car_plant.model import STATE_NAMES
from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.compiled_law_terms import law_terms
from suspension_controllers.gains import ControllerGains
from suspension_controllers.law_kernel import (
    DEFAULT_LAW_KERNEL,
    LAW_IDS,
    compiled_step_module,
    resolve_law_kernel,
)
from suspension_controllers.values import TermSets, Value


class ControllerDivergedError(FloatingPointError):
    """The command or the internal state became non-finite (the loop has diverged)."""


class LawEvaluation(NamedTuple):
    """What a law computes at one sample (floats or arrays)."""

    u: Value  # valve command [m] (unit valve gain: 1 m per V)
    errors: tuple[Value, ...]  # error coordinates, in the order of ``error_names``
    theta: Value  # the theta the law used [Pa/m]
    # law-specific terms the internal-state update needs (each law's own named tuple)
    aux: Any = None


#: what ``reset`` and ``step`` take as a state (module doc): 6 components, or an (N, 6) array
StateInput = Sequence[Value] | np.ndarray
#: the state split into its 6 components (``state_components``)
Components = tuple[Value, ...]


def state_components(x: StateInput) -> tuple[Components, Ops]:
    """Split a state into its 6 components (see module doc) and pick the matching ops.

    Non-finite or malformed states raise ValueError naming the bad component.
    """
    if isinstance(x, np.ndarray):
        if x.shape == (6,):
            comps: Components = tuple(x.tolist())
        elif x.ndim == 2 and x.shape[1] == 6:
            comps = tuple(np.asarray(x[:, i], dtype=float) for i in range(6))
        else:
            raise ValueError(f"state array must have shape (6,) or (N, 6), got {x.shape}")
    else:
        try:
            comps = tuple(x)
        except TypeError:
            raise ValueError(f"state must be a sequence of 6 components, got {x!r}") from None
        if len(comps) != 6:
            raise ValueError(f"state must have 6 components x1..x6, got {len(comps)}")
    if any(isinstance(c, np.ndarray) and c.ndim > 0 for c in comps):
        first = comps[0]
        arrays: tuple[np.ndarray, ...]
        if isinstance(first, np.ndarray) and all(isinstance(c, np.ndarray) and c.dtype == np.float64
                                                 and c.shape == first.shape for c in comps):
            arrays = cast("tuple[np.ndarray, ...]", comps)  # the batch loop's rows: nothing to convert
        else:
            arrays = tuple(np.broadcast_arrays(*(np.asarray(c, dtype=float) for c in comps)))
        if arrays[0].ndim != 1:
            raise ValueError(f"batch state components must have shape (N,), got {arrays[0].shape}")
        stacked = np.stack(arrays)
        if not np.isfinite(stacked.sum()):  # one reduction when all is well; then find which
            bad = ~np.isfinite(stacked)
            if bad.any():
                i, n = np.argwhere(bad)[0]
                raise ValueError(
                    f"state {STATE_NAMES[i]} of batch member {n} is not finite: {arrays[i][n]!r}"
                )
        return tuple(arrays), VECTOR
    try:
        comps = tuple(float(c) for c in comps)
    except (TypeError, ValueError):
        raise ValueError(f"state components must be numbers, got {comps!r}") from None
    for name, value in zip(STATE_NAMES, comps):
        if not math.isfinite(value):
            raise ValueError(f"state {name} is not finite: {value!r}")
    return comps, SCALAR


def _finite_float_tuple(x: object) -> TypeGuard[tuple[float, ...]]:
    """x is a tuple of 6 finite Python floats (what ``state_components`` returns unchanged)."""
    return (type(x) is tuple and len(x) == 6 and all(type(c) is float for c in x)
            and math.isfinite(x[0] + x[1] + x[2] + x[3] + x[4] + x[5]))


def _like(value: Value, template: Value, what: str) -> Value:
    """value as a float (scalar path) or as an array shaped like template (batch path)."""
    if isinstance(template, np.ndarray):
        out = np.array(np.broadcast_to(np.asarray(value, dtype=float), template.shape))
        if not np.all(np.isfinite(out)):
            raise ValueError(f"{what} must be finite, got {value!r}")
        return out
    scalar = value.item() if isinstance(value, np.ndarray) and value.size == 1 else value
    try:
        number = float(scalar)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number for a single plant, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return number


class Controller(ABC):
    """A control law with its internal state (filter xb, estimator)."""

    name: ClassVar[str]
    error_names: ClassVar[tuple[str, ...]]
    gains_type: ClassVar[type[ControllerGains]]
    adaptive: ClassVar[bool] = False
    #: batch runs (suspension_sim.batch): instead of raising ControllerDivergedError, return NaN
    #: commands for the non-finite members and keep their internal state; the others go on.
    mask_divergence: bool = False
    #: batch runs: how the generated law terms run on arrays (compiled_law_terms.law_terms;
    #: "auto" compiles them where numba is installed). Floats always take the Python path.
    batch_kernel: str = "auto"

    def __init__(self, plant_params: PlantParameters | None = None, gains: ControllerGains | None = None,
                 *, law_kernel: str = DEFAULT_LAW_KERNEL):
        self.params = plant_params if plant_params is not None else PlantParameters()
        if not isinstance(self.params, PlantParameters):
            raise TypeError(f"plant_params must be PlantParameters, got {type(self.params).__name__}")
        if gains is None:
            gains = self.gains_type()
        if not isinstance(gains, self.gains_type):
            raise TypeError(
                f"{self.name} needs {self.gains_type.__name__}, got {type(gains).__name__}"
            )
        self.gains = gains
        self.t = 0.0
        self._xb: Value | None = None
        self._estimator: Value | None = None
        self._last: LawEvaluation | None = None
        self._last_x: Components | None = None
        self._last_xb: Value | None = None
        self.law_kernel = law_kernel

    # --- how the law runs on floats (law_kernel) ----------------------------------------------

    @property
    def law_kernel(self) -> str:
        """"python", "compiled" or "auto" (``suspension_controllers.law_kernel``): how the law runs
        on one plant's floats. Setting "compiled" without numba raises ValueError."""
        return self._law_kernel_setting

    @law_kernel.setter
    def law_kernel(self, value: str) -> None:
        kernel = resolve_law_kernel(value)
        self._law_kernel_setting = str(value)
        # the compiled step's law id, or None: the Python code runs
        self._law_id: int | None = LAW_IDS.get(self.name) if kernel == "compiled" else None
        self._law_step: Callable[..., tuple[float, ...]] | None = (
            compiled_step_module().law_step if self._law_id is not None else None)
        self._law_vector: tuple[PlantParameters, ControllerGains, np.ndarray] | None = None

    def kernel_note(self) -> str:
        """How the law runs on floats, in words: "python", "compiled", or "python (no compiled
        step)" when a compiled kernel was asked for and this law has none (plugins, passive)."""
        if self._law_id is not None:
            return "compiled"
        if resolve_law_kernel(self._law_kernel_setting) == "compiled":
            return f"python ({self.name} has no compiled step)"
        return "python"

    def compiled_law(self) -> tuple[int, np.ndarray] | None:
        """(law id, parameter vector) for ``numba_law_step`` when the compiled step runs, else
        None. The vector follows ``params`` and ``gains`` if they are replaced."""
        if self._law_id is None:
            return None
        cached = self._law_vector
        if cached is None or cached[0] is not self.params or cached[1] is not self.gains:
            from suspension_controllers.compiled_law_terms import law_vector

            cached = (self.params, self.gains, law_vector(self.params, self.gains, self.gains_type))
            self._law_vector = cached
        return self._law_id, cached[2]

    # --- the law (pure functions of the measured and internal state) ------------------------

    @abstractmethod
    def evaluate(self, x: Sequence[Value], xb: Value, estimator: Value, ops: Ops) -> LawEvaluation:
        """u and the error coordinates at measured state x (6 components) and internal state."""

    def internal_rates(
        self, x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, ops: Ops
    ) -> tuple[Value, Value]:
        """(xb', estimator') of the continuous-time internal-state ODE (non-adaptive: 0)."""
        return xb * 0.0, estimator * 0.0

    def advance(
        self, x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, dt: float, ops: Ops
    ) -> tuple[Value, Value]:
        """Internal state after dt with x held (exact where the ODE is linear in it)."""
        return xb, estimator

    def estimator_from_estimate(self, x: Sequence[Value], theta_hat: Value, ops: Ops) -> Value:
        """Estimator state that makes the law use theta_hat at x (adaptive I&I: minus beta1)."""
        return theta_hat

    # --- the running controller ---------------------------------------------------------------

    def reset(self, x: StateInput, t: float = 0.0, xb: Value | None = None,
              theta_hat: Value | None = None) -> None:
        """Start from measured state x: xb defaults to x3, theta_hat to the nominal theta.

        ``theta_hat`` is the estimate the law uses (what ``internal_state()['theta_hat']``
        reports), so another controller's values can be handed over for bumpless switching.
        Non-adaptive laws keep using the theta they were seeded with.
        """
        comps, ops = state_components(x)
        template = comps[2]
        self._xb = _like(comps[2] if xb is None else xb, template, "xb")
        estimate = _like(self.params.theta if theta_hat is None else theta_hat, template, "theta_hat")
        self._estimator = self.estimator_from_estimate(comps, estimate, ops)
        self.t = float(t)
        self._last = self.evaluate(comps, self._xb, self._estimator, ops)
        self._last_x, self._last_xb = comps, self._xb

    def step(self, t: float, x: StateInput, dt: float) -> Value:
        """u at (t, x); then the internal state advances over dt. Resets from x on first use.

        Raises ValueError for a malformed or non-finite x or dt, ControllerDivergedError when u or
        the internal state would become non-finite (the internal state is then left unchanged).
        """
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        if self._law_id is not None and _finite_float_tuple(x):
            # the compiled step's common case: state_components would return x itself (~7 us saved)
            return self.step_components(t, x, SCALAR, dt)
        comps, ops = state_components(x)
        return self.step_components(t, comps, ops, dt)

    def step_components(self, t: float, comps: Components, ops: Ops, dt: float) -> Value:
        """``step`` for a state already split and checked by ``state_components`` (six finite
        floats with SCALAR, or arrays with VECTOR) and a valid dt: the delay compensator's
        profile runs the law ten times a period on states it has checked itself."""
        if self._xb is None:
            self.reset(comps, t)
        if self._law_id is not None and ops is SCALAR:
            return self._compiled_step(t, comps, dt)
        xb, estimator = self._internal()
        try:
            ev = self.evaluate(comps, xb, estimator, ops)
            xb_next, estimator_next = self.advance(comps, xb, estimator, ev, dt, ops)
        except OverflowError as exc:
            raise ControllerDivergedError(f"{self.name}: overflow at t={t:.6f} s ({exc})") from None
        if ops is SCALAR:
            finite = math.isfinite(ev.u) and math.isfinite(xb_next) and math.isfinite(estimator_next)
        else:
            finite = bool(np.all(np.isfinite(ev.u)) and np.all(np.isfinite(xb_next))
                          and np.all(np.isfinite(estimator_next)))
        if not finite and self.mask_divergence and ops is not SCALAR:
            ok = np.isfinite(ev.u) & np.isfinite(xb_next) & np.isfinite(estimator_next)
            xb_next = np.where(ok, xb_next, xb)
            estimator_next = np.where(ok, estimator_next, estimator)
            ev = ev._replace(u=np.where(ok, ev.u, np.nan))
            finite = True
        if not finite:
            raise ControllerDivergedError(
                f"{self.name}: command or internal state not finite at t={t:.6f} s "
                f"(u={ev.u!r}, xb={xb_next!r}, theta estimator={estimator_next!r})"
            )
        self._xb, self._estimator = xb_next, estimator_next
        self._last, self._last_x, self._last_xb = ev, comps, xb
        self.t = float(t) + dt
        return ev.u

    def _internal(self) -> tuple[Value, Value]:
        """(xb, estimator state) the next step starts from (set by ``reset``)."""
        xb, estimator = self._xb, self._estimator
        if xb is None or estimator is None:
            raise RuntimeError(f"{self.name}: stepped before reset()")
        return xb, estimator

    def _compiled_step(self, t: float, comps: Components, dt: float) -> float:
        # step_components on numba_law_step.law_step: the same floats, the same state updates
        compiled, law_step = self.compiled_law(), self._law_step
        if compiled is None or law_step is None:
            raise RuntimeError(f"{self.name}: no compiled step")
        law_id, pg = compiled
        xb, estimator = self._internal()
        u, e1, e2, e3, e4, theta, xb_next, estimator_next = law_step(
            law_id, *comps, xb, estimator, dt, pg)
        if not (math.isfinite(u) and math.isfinite(xb_next) and math.isfinite(estimator_next)):
            raise ControllerDivergedError(
                f"{self.name}: command or internal state not finite at t={t:.6f} s "
                f"(u={u!r}, xb={xb_next!r}, theta estimator={estimator_next!r}; compiled law step)"
            )
        self.record_compiled_step(comps, xb, xb_next, estimator_next,
                                  LawEvaluation(u, (e1, e2, e3, e4)[:len(self.error_names)], theta))
        self.t = float(t) + dt
        return float(u)

    def float_internal_state(self) -> tuple[float, float]:
        """(xb, estimator state) the next step starts from, on one plant, after ``reset``."""
        xb, estimator = self._internal()
        if not (isinstance(xb, float) and isinstance(estimator, float)):
            raise TypeError(f"{self.name}: the internal state is a batch's, not one plant's")
        return xb, estimator

    def record_compiled_step(self, x: Components, xb: Value, xb_next: Value,
                             estimator_next: Value, ev: LawEvaluation) -> None:
        """Take the state a compiled step left (the delay compensator's period kernel too): ev at x
        with filter state xb, then (xb_next, estimator_next). ``t`` is the caller's to set."""
        self._xb, self._estimator = xb_next, estimator_next
        self._last, self._last_x, self._last_xb = ev, x, xb

    def internal_state(self) -> dict[str, Value]:
        """The internal state at the last command, and what the next step starts from.

        Keys: ``u`` (last command), ``xb`` and ``theta_hat`` used for it, the error coordinates
        by name, and ``xb_next`` / ``theta_hat_next``: the advanced state, to seed another
        controller with ``reset(x, xb=..., theta_hat=...)`` for bumpless switching.
        """
        if self._last is None or self._last_x is None or self._last_xb is None:
            raise RuntimeError(f"{self.name}: internal_state() before reset() or step()")
        ops = VECTOR if isinstance(self._last_x[0], np.ndarray) else SCALAR
        ev = self._last
        xb_next, estimator = self._internal()
        state: dict[str, Value] = {"u": ev.u, "xb": self._last_xb, "theta_hat": ev.theta}
        state.update(zip(self.error_names, ev.errors))
        state["xb_next"] = xb_next
        state["theta_hat_next"] = self.estimate(self._last_x, estimator, ops)
        return state

    def estimate(self, x: Sequence[Value], estimator: Value, ops: Ops) -> Value:
        """The theta the law would use at x with this estimator state."""
        return estimator

    def __repr__(self) -> str:
        return f"{type(self).__name__}(gains={self.gains!r})"


class FilterlessController(Controller):
    """A law without the nonlinear filter: it reports xb = x3 and keeps its estimator state."""

    def advance(self, x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, dt: float,
                ops: Ops) -> tuple[Value, Value]:
        return x[2], estimator

    def reset(self, x: StateInput, t: float = 0.0, xb: Value | None = None,
              theta_hat: Value | None = None) -> None:
        super().reset(x, t, xb=None, theta_hat=theta_hat)

    def internal_state(self) -> dict[str, Value]:
        state = super().internal_state()
        state["xb"] = self._last_x[2] if self._last_x is not None else state["xb"]
        return state


def same_estimate(x: Sequence[Value], estimator: Value, g: ControllerGains, ops: Ops) -> Value:
    """The theta a law uses is its estimator state (every law but adaptive I&I)."""
    return estimator


GainsT = TypeVar("GainsT", bound=ControllerGains, contravariant=True)


class Evaluate(Protocol[GainsT]):
    """u and the error coordinates at measured state x and internal state (xb, estimator)."""

    def __call__(self, x: Sequence[Value], xb: Value, estimator: Value, p: PlantParameters, g: GainsT,
                 ops: Ops, terms: TermSets, /) -> LawEvaluation: ...


class Advance(Protocol[GainsT]):
    """(xb, estimator) after dt with x held."""

    def __call__(self, x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, dt: float,
                 p: PlantParameters, g: GainsT, ops: Ops, /) -> tuple[Value, Value]: ...


class Rates(Protocol[GainsT]):
    """(xb', estimator') of the continuous-time internal-state ODE."""

    def __call__(self, x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation,
                 p: PlantParameters, g: GainsT, ops: Ops, /) -> tuple[Value, Value]: ...


class Estimate(Protocol[GainsT]):
    """The theta the law uses at x with this estimator state (or the other way round)."""

    def __call__(self, x: Sequence[Value], value: Value, g: GainsT, ops: Ops, /) -> Value: ...


class LawFunctions(NamedTuple, Generic[GainsT]):
    """A law as pure functions of floats or arrays, written once: ``SourcedLaw`` runs them, and the
    compiled step (``numba_law_step``) compiles these same functions for floats. ``p``: the plant
    parameters the law believes; ``g``: its gains (read by attribute); ``terms``: the generated
    term sets (``values.TermSets``, from ``compiled_law_terms.law_terms``)."""

    evaluate: Evaluate[GainsT]
    advance: Advance[GainsT]
    rates: Rates[GainsT]
    #: the theta the law uses
    estimate: Estimate[GainsT] = same_estimate
    #: the estimator state that makes the law use theta_hat
    estimator_from_estimate: Estimate[GainsT] = same_estimate


class SourcedLaw(Controller):
    """A law defined by its ``LawFunctions`` (the four model-based laws): the methods call them."""

    law: ClassVar[LawFunctions[Any]]

    def evaluate(self, x: Sequence[Value], xb: Value, estimator: Value, ops: Ops) -> LawEvaluation:
        terms = law_terms(ops, self.batch_kernel)
        return self.law.evaluate(x, xb, estimator, self.params, self.gains, ops, terms)

    def internal_rates(self, x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation,
                       ops: Ops) -> tuple[Value, Value]:
        return self.law.rates(x, xb, estimator, ev, self.params, self.gains, ops)

    def advance(self, x: Sequence[Value], xb: Value, estimator: Value, ev: LawEvaluation, dt: float,
                ops: Ops) -> tuple[Value, Value]:
        return self.law.advance(x, xb, estimator, ev, dt, self.params, self.gains, ops)

    def estimate(self, x: Sequence[Value], estimator: Value, ops: Ops) -> Value:
        return self.law.estimate(x, estimator, self.gains, ops)

    def estimator_from_estimate(self, x: Sequence[Value], theta_hat: Value, ops: Ops) -> Value:
        return self.law.estimator_from_estimate(x, theta_hat, self.gains, ops)
