"""Delay compensation: run a control law at the time its command takes effect (no rclpy).

The rig's pipelined timing (and ``SimulationSettings.delay_steps``) gives the loop d whole
periods of transport delay: the command computed from the state x_k at t_k is applied by the
plant over [t_(k+d), t_(k+d+1)); over steps k .. k+d-1 the plant applies the commands
u_(k-d) .. u_(k-1) sent earlier (the commands *in flight*), and ``initial_command`` before any
exists. ``DelayCompensator`` wraps a ``Controller`` with the same ``reset`` / ``step`` /
``internal_state`` interface and one of three modes (``COMPENSATIONS``):

- ``none``: u_k = law.step(t_k, x_k, dt), the bare law (bit for bit; the delay is ignored).
- ``predictor``: integrate the controller's *nominal* model from the measured x_k over the d
  periods with the commands in flight, with the plant package's own integrator
  (``quarter_car_plant.plant.integrate_hold`` / ``integrate_profile``, the same substeps, the
  same clipping to ``command_limit`` as ``SampledPlant``), to the predicted x^_(k+d); then
  u_k = law.step(t_(k+d), x^_(k+d), dt). The law is reset at the predicted state of the first
  sample (its filter xb starts at the predicted wheel position).
- ``profile``: the command is a tuple of M = substeps sub-commands for the M substeps of the
  period it takes effect in. From z_0 = x^_(k+d) the law runs at M times the rate along the
  predicted trajectory: u_k[m] = law.step(t_(k+d) + m h, z_m, h), h = dt / M, and z_(m+1) is
  one RK4 substep of the nominal model with u_k[m] held (the spool's stop applied at the end of
  the period, as the plant does). The commands in flight are then profiles too. This is how a
  law designed for 10 kHz runs on a 1 kHz link: it assumes an amplifier that plays a short
  command buffer (M samples per period), as a trajectory controller interpolates between set
  points. It stops working where the prediction does (model error, road content within the
  horizon), because within a period and over the delay the law sees no measurement.

What the predictor assumes of the road (``road_estimate``): the road is not measured. With
"none", r = 0 and r' = 0 over the horizon (the static-equilibrium road, the plant's own
reference): on the paper's bump the wheel is pushed by a road the predictor does not know of, and
most of the 1 kHz fidelity is lost. With "wheel" (the default), ``road_estimate.WheelRoadEstimator``
reads the road from the wheel velocity's one-period prediction error and extrapolates it over the
horizon; docs/controllers.md "Delay compensation" measures both against the 20 kHz offline run.

What "reproduces the undelayed loop" means (tests/suspension_controllers/test_delay_compensation.py).
Take an exact
nominal model (the plant's parameters), a flat road and d >= 1. The plant's first d steps run
open loop on ``initial_command``, so x_1 .. x_d are the same with or without the controller.
At sample k the prediction integrates from x_k with exactly the commands the plant applies
over steps k .. k+d-1, so x^_(k+d) = x_(k+d): the law at sample k computes its command from
the state at the instant the command starts to act, which is what the undelayed loop does with
no delay. So the compensated run, shifted by d samples (its state x_(d+j), its command u_j),
equals the undelayed loop started from x_d at sample j (state y_j, command v_j): x_(d+j) = y_j
and u_j = v_j for j >= 0. The laws are time-invariant (t only labels the sample), so the time
shift does not enter the arithmetic. Bit for bit this holds when the plant's pressure scaling
mu is a power of two: the plant integrates y5 = mu x5 and the controller measures x5 = y5 / mu,
so the prediction starts from mu (y5 / mu), which for mu = 1e-7 (the default) differs from the
plant's y5 in the last bit for some values; with the default mu the states agree to rounding
(about 1e-15 relative; the test allows 1e-12).

With the law's ``law_kernel`` "compiled", ``predictor`` and ``profile`` run the prediction and the
law's evaluations of a period in one numba call (``numba_law_step.period_step``; the road estimate
stays here, one compiled hold call): the same floats as this module's Python loop, bit for bit
(tests/suspension_controllers/test_law_kernel.py).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Callable, Sequence, cast

import numpy as np

from quarter_car_plant import compiled_integrator
from quarter_car_plant.elementwise import SCALAR
from quarter_car_plant.integrator import rk4_hold_scalar6
from quarter_car_plant.model import from_scaled, scaled_vector_field, to_scaled
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import integrate_hold, integrate_profile, resolve_plant_kernel
from quarter_car_plant.servovalve import COMMAND_LIMIT
from suspension_controllers.base import (
    Controller,
    ControllerDivergedError,
    LawEvaluation,
    StateInput,
    state_components,
)
from suspension_controllers.road_estimate import (
    DEFAULT_ROAD_ESTIMATE,
    WheelRoadEstimator,
    check_road_estimate,
)
from suspension_controllers.values import Value

COMPENSATIONS = ("none", "predictor", "profile")

Command = Any  # a float (held over the period) or a tuple of M floats (a profile)
RoadPreview = Callable[[float], tuple[float, float]]  # t -> (r(t), r'(t)), a study's oracle

# A period handed to step() may differ from the construction's by the rounding of 1/rate.
_PERIOD_TOLERANCE = 1e-9


def check_compensation(compensation: object) -> str:
    if compensation not in COMPENSATIONS:
        raise ValueError(f"compensation must be one of {', '.join(COMPENSATIONS)}, got {compensation!r}")
    return str(compensation)


def _clip(u: float, limit: float) -> float:
    # SampledPlant.clip_command's rule (floats stay floats, bit for bit)
    return limit if u > limit else -limit if u < -limit else u


class DelayCompensator:
    """A control law run at the time its command takes effect (see the module doc).

    ``law``: the Controller (it keeps the nominal parameters it was built with).
    ``compensation``: "none", "predictor" or "profile". ``delay_steps``: d >= 0, the periods
    between a state and the step its command is applied in (the commands in flight).
    ``substeps``: M, the plant's RK4 substeps per period (the predictor's too; a profile has M
    sub-commands). ``period``: the control period [s] (1 / rate). ``nominal``: the model the
    predictor integrates (default the law's ``params``). ``initial_command`` and
    ``command_limit``: what the plant applies before the first command and where it clips
    (``SampledPlant``'s), so the prediction applies what the plant applies.
    ``road_preview``: for studies only, an oracle t -> (r, r') the prediction uses instead of
    r = r' = 0 (held first-order over each period, as the plant holds it), to measure what not
    knowing the road costs; a real controller has no such thing. ``road_estimate``: "wheel" or
    "none" (see the module doc; default "wheel", "none" with a ``road_preview``). ``kernel``: the
    prediction's integrator, "python", "compiled" or "auto" (the plant's ``PLANT_KERNELS``).

    Not for batch (array) states: the prediction integrates one plant.
    """

    def __init__(
        self,
        law: Controller,
        compensation: str = "none",
        *,
        delay_steps: int = 0,
        substeps: int = 10,
        period: float,
        nominal: PlantParameters | None = None,
        initial_command: float = 0.0,
        command_limit: float = COMMAND_LIMIT,
        road_preview: RoadPreview | None = None,
        kernel: str = "auto",
        road_estimate: str | None = None,
    ) -> None:
        self.law = law
        self.compensation = check_compensation(compensation)
        if isinstance(delay_steps, bool) or int(delay_steps) != delay_steps or delay_steps < 0:
            raise ValueError(f"delay_steps must be an integer >= 0 [samples], got {delay_steps!r}")
        self.delay_steps = int(delay_steps)
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self.substeps = int(substeps)
        period = float(period)
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"period must be a finite positive time [s], got {period!r}")
        self.period = period
        self.nominal = nominal if nominal is not None else law.params
        if not isinstance(self.nominal, PlantParameters):
            raise TypeError(f"nominal must be PlantParameters, got {type(self.nominal).__name__}")
        limit = float(command_limit)
        if not (math.isfinite(limit) and limit > 0.0):
            raise ValueError(f"command_limit must be a finite positive voltage [V], got {command_limit!r}")
        self.command_limit = limit
        self.road_preview = road_preview
        # the prediction's integrator: the plant's own, or its compiled twin (the same states bit
        # for bit, ~20x cheaper: what lets `profile` answer within a 1 kHz period in the node)
        self.kernel = resolve_plant_kernel(kernel)
        self._compiled: tuple[Any, Any, Any, np.ndarray] | None = None
        if self.kernel == "compiled":
            self._compiled = (compiled_integrator.single_plant_hold(),
                              compiled_integrator.single_plant_profile(),
                              compiled_integrator.single_plant_substep(),
                              compiled_integrator.single_plant_parameters(self.nominal))
            self._warm_up()
        if road_estimate is None:  # a study's preview is the true road: nothing to estimate then
            road_estimate = "none" if road_preview is not None else DEFAULT_ROAD_ESTIMATE
        self.road_estimate = check_road_estimate(road_estimate)
        if self.road_estimate != "none" and road_preview is not None:
            raise ValueError("road_estimate and road_preview exclude each other (a preview is the true road)")
        self._road: WheelRoadEstimator | None = None
        if self.road_estimate == "wheel" and self.compensation != "none":
            self._road = WheelRoadEstimator(self.nominal, period, self._one_period)
        initial = float(initial_command)
        if not math.isfinite(initial):
            raise ValueError(f"initial_command must be finite, got {initial_command!r}")
        self.initial_command = _clip(initial, limit)
        self._in_flight: deque[Command] = deque([self.initial_command] * self.delay_steps)
        self.predicted_state: tuple[float, ...] | None = None  # x^_(k+d) of the last command
        self._internal: dict[str, Any] | None = None
        self._reset_done = False
        # the compiled period (numba_law_step.period_step) when the law runs compiled
        self._period_buffers: tuple[np.ndarray, ...] | None = None
        self._sync_flight()

    # --- what the simulator and the node use ---------------------------------------------------

    @property
    def name(self) -> str:
        return self.law.name

    @property
    def params(self) -> PlantParameters:
        return self.law.params

    @property
    def in_flight(self) -> tuple[Command, ...]:
        """The d commands the plant applies before the next one computed takes effect, oldest
        first, clipped as the plant clips them (floats, or tuples of M floats for profiles).
        Right after ``step`` at sample k: u_(k-d+1) .. u_k."""
        return tuple(self._in_flight)

    def reset(self, x: StateInput, t: float = 0.0, xb: Value | None = None,
              theta_hat: Value | None = None) -> None:
        """Start from the measured x at t: the in-flight commands are ``initial_command``, and
        the law is reset at the state predicted for t + d periods (``none``: at x)."""
        self._in_flight = deque([self.initial_command] * self.delay_steps)
        self._sync_flight()
        self._internal = None
        if self._road is not None:
            self._road.reset()
        if self.compensation == "none":
            self.law.reset(x, t, xb=xb, theta_hat=theta_hat)
        else:
            predicted, _ = self._predict(x, t)
            self.law.reset(predicted, t + self.delay_steps * self.period, xb=xb, theta_hat=theta_hat)
        self._reset_done = True

    def step(self, t: float, x: StateInput, dt: float) -> Command:
        """The command answering state x at t (sample k), to be applied d periods later: a float,
        or with ``profile`` a tuple of M sub-commands. ``dt`` must be the period (one call per
        sample) except with ``none``, which passes it to the law unchanged."""
        if self.compensation == "none":
            u = self.law.step(t, x, dt)
            if self.delay_steps and isinstance(u, float):  # (a batch's arrays are not tracked)
                self._in_flight.append(_clip(u, self.command_limit))
                self._in_flight.popleft()
            return u
        if not (isinstance(dt, (int, float)) and abs(dt - self.period) <= _PERIOD_TOLERANCE * self.period):
            raise ValueError(
                f"{self.compensation} compensation runs one step per period of {self.period:g} s, "
                f"got dt={dt!r}"
            )
        if not self._reset_done:
            self.reset(x, t)
        measured: tuple[float, ...] | None = None
        if self._road is not None:
            measured = to_scaled(self._state_floats(x), self.nominal)
            self._road.observe(t, measured)
        if self._period_buffers is not None and self.law.compiled_law() is not None:
            u, applied = self._compiled_period(t, x)
        else:
            u, applied = self._python_period(t, x)
        acting = applied  # what the plant applies over [t, t + period]
        if self.delay_steps:
            self._in_flight.append(applied)
            acting = self._in_flight.popleft()
        if self._road is not None and measured is not None:
            self._road.applied(t, measured, acting)
        return u

    def _python_period(self, t: float, x: StateInput) -> tuple[Command, Command]:
        # the prediction and the law's evaluations of one period in Python (the reference)
        predicted, scaled = self._predict(x, t)
        t_effect = t + self.delay_steps * self.period
        if self.compensation == "predictor":
            u: Command = self.law.step(t_effect, predicted, self.period)
            self._internal = None
            applied: Command = _clip(float(u), self.command_limit)
        else:
            u, applied = self._profile(t_effect, predicted, scaled)
        return u, applied

    def _sync_flight(self) -> None:
        """The compiled period's buffers from the commands in flight (a held command as M equal
        sub-commands: a constant profile integrates as the held command, bit for bit); None when
        the law runs its Python code."""
        if self.compensation == "none" or self.law.compiled_law() is None:
            self._period_buffers = None
            return
        m_sub = self.substeps if self.compensation == "profile" else 1
        flight = np.empty((self.delay_steps, self.substeps))
        for row, command in zip(flight, self._in_flight):
            row[:] = command
        if self._period_buffers is None:
            self._pv = compiled_integrator.single_plant_parameters(self.nominal)
            self._kernels = self._step_module()
        self._period_buffers = (flight, np.zeros((self.delay_steps + 1, 2)), np.empty(m_sub),
                                np.empty(m_sub), np.empty(self._kernels.OUT_SIZE))

    @staticmethod
    def _step_module() -> Any:
        from suspension_controllers.law_kernel import compiled_step_module

        return compiled_step_module()

    def _compiled_period(self, t: float, x: StateInput) -> tuple[Command, Command]:
        # _python_period in one numba_law_step.period_step call, and the same errors
        kernels = self._kernels
        law = self.law
        law_id, pg = law.compiled_law()  # type: ignore[misc]
        flight, roads, subs, applied, out = self._period_buffers  # type: ignore[misc]
        comps = self._state_floats(x)
        if not self.delay_steps:
            state_components(comps)  # the law's own check of a measured state (ValueError)
        preview = self._preview()
        if preview is not None:
            for j in range(self.delay_steps + 1):
                roads[j, 0], roads[j, 1] = preview(t + j * self.period)
        t_effect = t + self.delay_steps * self.period
        profile = self.compensation == "profile"
        xb, estimator = law._xb, law._estimator
        status, m = kernels.period_step(kernels.PROFILE if profile else kernels.PREDICTOR, law_id, *comps,
                                        flight, roads, xb, estimator, self.period, self._pv,
                                        self.command_limit, pg, subs, applied, out)
        values = out.tolist()
        if status == kernels.PREDICTION_NOT_FINITE:
            raise ControllerDivergedError(
                f"{self.name}: predicted state not finite at t={t:.6f} s (from x={comps!r})")
        self.predicted_state = tuple(values[kernels.OUT_PREDICTED:kernels.OUT_PREDICTED + 6])
        h = self.period / subs.shape[0]
        done = m + 1 if status == kernels.SUBSTEP_NOT_FINITE else m  # law evaluations that succeeded
        if done:  # the law's state after them, as its own steps leave it
            n_errors = len(law.error_names)
            last = values[kernels.OUT_LAST:kernels.OUT_LAST + 7]
            law.record_compiled_step(
                tuple(values[kernels.OUT_LAST_X:kernels.OUT_LAST_X + 6]), last[6],
                values[kernels.OUT_NEXT], values[kernels.OUT_NEXT + 1],
                LawEvaluation(last[0], tuple(last[1:1 + n_errors]), last[5]))
            law.t = float(t_effect + (done - 1) * h) + h
        if status == kernels.SUBSTEP_NOT_FINITE:
            raise ControllerDivergedError(
                f"{self.name}: predicted state not finite within the period at t={t_effect:.6f} s")
        if status == kernels.LAW_NOT_FINITE:
            raise ControllerDivergedError(
                f"{self.name}: command or internal state not finite at t={t_effect + m * h:.6f} s "
                f"(compiled law step, sub-step {m})")
        # (period_step has moved the commands in flight on by one: the oldest out, this one in)
        if not profile:
            self._internal = None
            return float(subs[0]), float(applied[0])
        first = values[kernels.OUT_FIRST:kernels.OUT_FIRST + 7]
        internal: dict[str, Any] = {"u": first[0], "xb": first[6], "theta_hat": first[5]}
        internal.update(zip(law.error_names, first[1:5]))
        internal["xb_next"] = values[kernels.OUT_NEXT]
        last_x = tuple(values[kernels.OUT_LAST_X:kernels.OUT_LAST_X + 6])  # the law's _last_x
        internal["theta_hat_next"] = law.estimate(last_x, values[kernels.OUT_NEXT + 1], SCALAR)
        self._internal = internal
        return tuple(subs.tolist()), tuple(applied.tolist())

    def internal_state(self) -> dict[str, Any]:
        """The law's internal state for the last command (with ``profile``: the one its first
        sub-command was computed with, and ``xb_next`` / ``theta_hat_next`` after the whole
        period). Under compensation it belongs to the predicted state, d periods ahead."""
        if self._internal is not None:
            return self._internal
        return self.law.internal_state()

    # attributes simulate_batch sets on a controller for a run
    @property
    def mask_divergence(self) -> bool:
        return self.law.mask_divergence

    @mask_divergence.setter
    def mask_divergence(self, value: bool) -> None:
        self.law.mask_divergence = value

    @property
    def law_kernel(self) -> str:
        return self.law.law_kernel

    @law_kernel.setter
    def law_kernel(self, value: str) -> None:
        self.law.law_kernel = value
        self._sync_flight()

    @property
    def batch_kernel(self) -> str:
        return self.law.batch_kernel

    @batch_kernel.setter
    def batch_kernel(self, value: str) -> None:
        self.law.batch_kernel = value

    def __getattr__(self, name: str) -> Any:
        # what describes the law (adaptive, gains, error_names, gains_type) is the law's own; only
        # attributes this class does not define reach here
        if name.startswith("_") or name == "law":
            raise AttributeError(name)
        return getattr(self.law, name)

    def __repr__(self) -> str:
        return (
            f"DelayCompensator({self.law!r}, {self.compensation!r}, delay_steps={self.delay_steps}, "
            f"substeps={self.substeps}, period={self.period!r})"
        )

    # --- the prediction ------------------------------------------------------------------------

    def _warm_up(self) -> None:
        # compile or load numba's cache now (0.5-3 s) with the argument types of every later call,
        # not at the first state of a run
        hold, profile, substep, pv = self._compiled  # type: ignore[misc]
        y = (0.0,) * 6
        hold(*y, 0.0, 0.0, 0.0, self.period, self.substeps, pv)
        profile(*y, np.zeros(self.substeps), 0.0, 0.0, self.period, pv)
        substep(*y, 0.0, 0.0, 0.0, self.period / self.substeps, pv)

    def _preview(self) -> RoadPreview | None:
        return self._road.preview if self._road is not None else self.road_preview

    def _one_period(self, y: Sequence[float], command: Command, r0: float, r_rate: float) -> Sequence[float]:
        if isinstance(command, tuple):
            return self._hold_profile(y, command, r0, r_rate)
        return self._hold(y, command, r0, r_rate)

    def _hold(self, y: Sequence[float], u: float, r0: float, r_rate: float) -> tuple[float, ...]:
        if self._compiled is None:
            return integrate_hold(y, u, r0, r_rate, self.period, self.substeps, self.nominal)
        hold, _, _, pv = self._compiled
        return cast(tuple[float, ...], hold(*y, float(u), r0, r_rate, self.period, self.substeps, pv))

    def _hold_profile(self, y: Sequence[float], commands: tuple[float, ...], r0: float,
                      r_rate: float) -> tuple[float, ...]:
        if self._compiled is None:
            return integrate_profile(y, commands, r0, r_rate, self.period, self.nominal)
        _, profile, _, pv = self._compiled
        return cast(tuple[float, ...],
                    profile(*y, np.array(commands, dtype=np.float64), r0, r_rate, self.period, pv))

    def _substep(self, y: Sequence[float], u: float, r0: float, r_rate: float, h: float) -> tuple[float, ...]:
        if self._compiled is None:
            return rk4_hold_scalar6(scaled_vector_field, y, u, r0, r_rate, self.nominal, SCALAR, h, 1)
        _, _, substep, pv = self._compiled
        return cast(tuple[float, ...], substep(*y, u, r0, r_rate, h, pv))

    def _state_floats(self, x: StateInput) -> tuple[float, ...]:
        try:
            comps = tuple(float(c) for c in x)
        except (TypeError, ValueError):
            raise ValueError(
                f"delay compensation needs one plant's state (6 numbers), got {x!r}"
            ) from None
        if len(comps) != 6:
            raise ValueError(f"state must have 6 components x1..x6, got {len(comps)}")
        return comps

    def _predict(self, x: StateInput, t: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """x^_(k+d): the nominal model from x over the d periods with the commands in flight and
        the road at r = 0, r' = 0 (unknown to the controller), as the plant integrates them.
        Returns (physical, scaled) state: the profile goes on from the scaled one."""
        comps = self._state_floats(x)
        p = self.nominal
        y = to_scaled(comps, p)
        if not self.delay_steps:
            self.predicted_state = comps
            return comps, y
        preview = self._preview()
        r0 = r_rate = 0.0
        try:
            for j, command in enumerate(self._in_flight):
                if preview is not None:
                    r0, r_rate = preview(t + j * self.period)
                if isinstance(command, tuple):
                    y = self._hold_profile(y, command, r0, r_rate)
                else:
                    y = self._hold(y, command, r0, r_rate)
        except OverflowError as exc:
            raise ControllerDivergedError(
                f"{self.name}: prediction overflowed at t={t:.6f} s ({exc})"
            ) from None
        predicted = from_scaled(y, p)
        if not all(math.isfinite(v) for v in predicted):
            raise ControllerDivergedError(
                f"{self.name}: predicted state not finite at t={t:.6f} s (from x={comps!r})"
            )
        self.predicted_state = predicted
        return predicted, y

    def _profile(
        self, t_effect: float, start: Sequence[float], y: Sequence[float]
    ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The law at M x rate along the nominal trajectory from x^_(k+d) (physical ``start``,
        scaled ``y``) over one period: (the profile as the law computed it, as the plant will
        apply it, clipped)."""
        p = self.nominal
        m_sub = self.substeps
        h = self.period / m_sub
        law_step = self.law.step_components
        limit = self.command_limit
        subs: list[float] = []
        applied: list[float] = []
        z = start
        first: dict[str, Any] | None = None
        r0 = r_rate = 0.0
        preview = self._preview()
        if preview is not None:
            r0, r_rate = preview(t_effect)
        try:
            for m in range(m_sub):
                # the first sub-command through the checking step (the measured or predicted state
                # may be malformed); the rest from states checked finite below
                u = float(self.law.step(t_effect, z, h) if m == 0
                          else law_step(t_effect + m * h, cast(tuple[float, ...], z), SCALAR, h))
                if m == 0:
                    first = self.law.internal_state()
                subs.append(u)
                applied.append(_clip(u, limit))
                if m < m_sub - 1:
                    # one substep as integrate_profile takes it (the same rk4_hold_scalar6 step
                    # with substeps=1 and h; the stop is applied at the period's end only, as there)
                    r_m = r0 + r_rate * (m * h)
                    y = self._substep(y, applied[-1], r_m, r_rate, h)
                    z = from_scaled(y, p)
                    if not all(math.isfinite(v) for v in z):
                        raise ControllerDivergedError(
                            f"{self.name}: predicted state not finite within the period at t={t_effect:.6f} s"
                        )
        except OverflowError as exc:
            raise ControllerDivergedError(
                f"{self.name}: prediction overflowed at t={t_effect:.6f} s ({exc})"
            ) from None
        last = self.law.internal_state()
        assert first is not None
        first = dict(first)
        first["xb_next"] = last["xb_next"]
        first["theta_hat_next"] = last["theta_hat_next"]
        self._internal = first
        return tuple(subs), tuple(applied)
