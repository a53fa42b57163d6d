"""Offline simulator: plant + controller + road on the rig timeline, no ROS.

Per sample k (docs/architecture.md "Rig timeline", docs/simulator.md): the plant state x_k,
the road sample (r_k, r'_k) = road.sample(t_k), the controller's u_k = step(t_k, x_k, dt),
then ``SampledPlant.advance`` integrates to x_{k+1} with u_{k-d} held and the road held
first-order. The lockstep ROS rig steps through the same ``SampledPlant`` and must reproduce
these arrays to machine precision.

``simulate`` runs one plant on the fast scalar path; ``simulate_continuous`` runs the same loop
at >= 20 kHz without delay as the stand-in for the paper's continuous-time results.
``suspension_sim.batch`` runs many plant variations at once with the same loop.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np

from quarter_car_plant.model import outputs
from quarter_car_plant.numeric_types import Flag, FloatArray, Real
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import PLANT_KERNELS, QuarterCarPlant
from quarter_car_plant.sampled_plant import (
    SampledPlant,
    check_command_limit,
    check_delay,
    check_rate,
    command_sample,
)
from quarter_car_plant.servovalve import COMMAND_LIMIT, CommandProfile
from road_profile.profiles import CosineBump, RoadProfile
from suspension_controllers.delay_compensation import DelayCompensator, check_compensation
from suspension_controllers.law_kernel import check_law_kernel
from suspension_controllers.road_estimate import DEFAULT_ROAD_ESTIMATE, check_road_estimate
from suspension_sim.metrics import DEFAULT_SETTLE_FRACTION, Metrics, compute_metrics

CONTINUOUS_MIN_RATE_HZ = 20000.0

# --- memory guard: a run keeps every sample, so rate_hz x duration sets its memory ---------
# (substeps cost time, not memory: RK4 works in place.) The estimates add up what a run holds
# at its peak per sample k; tests/suspension_rig/test_cli_bad_input.py holds each between 1x and 2.5x the
# per-sample peak tracemalloc measures (docs/simulator.md, "Memory limit"):
#   simulate: t, road, road rate arrays (3 x 8 B) and their Python lists (3 x 32 B); the recorded
#   state tuple (88 B + 6 floats x 24 B + 8 B slot = 240 B); u and u_applied (2 x 32 B); up to
#   10 internal-state series (10 x 32 B); then the padded arrays (states 48 B, u 16 B, internal
#   10 x 8 B) and the outputs (about 8 x 8 B) while the lists are still alive: 952 B, plus a
#   quarter for the allocator.
#   simulate_batch: per sample a fixed part (the list of times, one small numpy array object
#   per internal-state key and step) plus, per member, the (K, 6, N) state block, commands,
#   road and outputs, their transposed copies and NaN masks.
#   What tracemalloc and the RSS show against these: docs/simulator.md, "Memory limit".
_SCALAR_ARRAYS = 3 * 8 + 3 * 32 + 240 + 2 * 32 + 10 * 32 + 48 + 16 + 10 * 8 + 8 * 8  # 952 B
SCALAR_BYTES_PER_SAMPLE = int(_SCALAR_ARRAYS * 1.25)
BATCH_BYTES_PER_SAMPLE = 3200
BATCH_BYTES_PER_MEMBER_SAMPLE = 300
MEMORY_LIMIT_VARIABLE = "RIG_MEMORY_LIMIT_MB"
DEFAULT_MEMORY_LIMIT_MB = 4096.0  # 4 GiB: 3.6 M samples of one run (1 MHz for 3.6 s, 20 kHz for 180 s)


class MemoryLimitError(ValueError):
    """A run would need more memory than the limit; raised before anything is allocated."""


def memory_limit_bytes() -> float:
    """The limit: $RIG_MEMORY_LIMIT_MB (a positive number of MiB) or 4096 MiB."""
    import os

    text = os.environ.get(MEMORY_LIMIT_VARIABLE, "").strip()
    if not text:
        return DEFAULT_MEMORY_LIMIT_MB * 2**20
    try:
        limit = float(text)
    except ValueError:
        limit = math.nan
    if not (math.isfinite(limit) and limit > 0):
        raise MemoryLimitError(f"{MEMORY_LIMIT_VARIABLE} must be a positive number of MiB, got {text!r}")
    return limit * 2**20


def run_memory_bytes(n_samples: float, members: int | None = None) -> float:
    """Peak memory [B] of a run of ``n_samples`` samples: one plant (members None, ``simulate``)
    or a batch of ``members`` plants (``simulate_batch``)."""
    if members is None:
        return float(n_samples) * SCALAR_BYTES_PER_SAMPLE
    return float(n_samples) * (BATCH_BYTES_PER_SAMPLE + BATCH_BYTES_PER_MEMBER_SAMPLE * members)


def check_run_memory(
    duration: float, rate_hz: float, members: int | None = None, what: str = "the run"
) -> None:
    """MemoryLimitError (one line: samples, estimate, limit, what to change) if the run's arrays
    would exceed ``memory_limit_bytes()``. Call it before allocating anything per sample."""
    n_samples = float(duration) * float(rate_hz) + 1.0
    if not math.isfinite(n_samples):
        return  # the settings' own validation reports the non-finite value
    need = run_memory_bytes(n_samples, members)
    limit = memory_limit_bytes()
    if need > limit:
        batch = "" if members is None else f" for {members} plants"
        lower = "the rate or the duration" if members is None else "the rate, the duration or the plants"
        raise MemoryLimitError(
            f"{what} would keep {n_samples:.4g} samples (rate {rate_hz:g} Hz x duration {duration:g} s)"
            f"{batch}, about {need / 2**30:.3g} GiB, over the limit of {limit / 2**30:.3g} GiB; "
            f"lower {lower} (or raise {MEMORY_LIMIT_VARIABLE})"
        )


class Controller(Protocol):
    """What the simulator needs of a control law (docs/architecture.md "Controllers")."""

    def reset(self, x: Sequence[Real] | FloatArray, t: float = 0.0, xb: Real | None = None,
              theta_hat: Real | None = None) -> None:
        """Start from physical state x (one plant's (6,), a batch's (N, 6)) at time t [s]."""
        ...

    def step(self, t: float, x: Sequence[Real] | FloatArray, dt: float) -> Real | CommandProfile:
        """The command u_k [V] (one per member for a batch, or a profile) for state x at t [s]."""
        ...

    def internal_state(self) -> Mapping[str, Real]:
        """The law's internal values to record by name (those that convert to floats become series)."""
        ...


@dataclass(frozen=True)
class SimulationSettings:
    """Timing of a run. The run has samples k = 0..N, N = duration * rate_hz (an integer)."""

    duration: float = 3.0  # [s]
    rate_hz: float = 1000.0  # control rate [Hz]
    substeps: int = 10  # RK4 steps of the plant per control period
    delay_steps: int = 0  # extra samples of command delay: the plant applies u_{k-d}
    initial_command: float = 0.0  # [V] what the plant applies before u_0 arrives (delay > 0)
    command_limit: float = COMMAND_LIMIT  # [V] the servo amplifier's saturation (plant_node's too)
    # delay compensation of the law (suspension_controllers.delay_compensation): "none" (the bare
    # law), "predictor" (the law at the state predicted delay_steps ahead) or "profile" (and
    # `substeps` sub-commands per period, applied substep by substep)
    compensation: str = "none"
    # what the compensator assumes of the road it does not measure: "wheel" (estimated from the wheel's
    # prediction error, suspension_controllers.road_estimate) or "none" (r = r' = 0)
    road_estimate: str = DEFAULT_ROAD_ESTIMATE
    # who integrates the single plant of ``simulate`` (plant_node's plant_kernel): "python", "compiled"
    # (numba, the same states bit for bit) or "auto" = compiled where numba is installed;
    # ``simulate_batch`` has its own ``kernel``
    plant_kernel: str = "auto"
    # how the law runs on floats (controller_node's law_kernel): "python", "compiled" (numba, the same
    # commands bit for bit) or "auto"; None (the default): the controller's own (``Controller.law_kernel``,
    # "python" unless it was built otherwise)
    law_kernel: str | None = None

    def __post_init__(self) -> None:
        if self.law_kernel is not None:
            check_law_kernel(self.law_kernel)
        if self.plant_kernel not in PLANT_KERNELS:
            raise ValueError(
                f"plant_kernel must be one of {', '.join(PLANT_KERNELS)}, got {self.plant_kernel!r}"
            )
        check_rate(self.rate_hz)
        check_command_limit(self.command_limit)
        check_delay(self.delay_steps)
        check_compensation(self.compensation)
        check_road_estimate(self.road_estimate)
        if isinstance(self.substeps, bool) or int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {self.substeps!r}")
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f"duration must be a finite positive time [s], got {self.duration!r}")
        if not math.isfinite(self.initial_command):
            raise ValueError(f"initial_command must be finite, got {self.initial_command!r}")
        steps = self.duration * self.rate_hz
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ValueError(
                "duration * rate_hz must be a whole number of samples, got "
                f"{self.duration!r} s * {self.rate_hz!r} Hz"
            )

    @property
    def n_steps(self) -> int:
        """N: control periods in the run (samples 0..N)."""
        return int(round(self.duration * self.rate_hz))

    @property
    def dt(self) -> float:
        """Control period 1 / rate_hz [s]."""
        return 1.0 / self.rate_hz

    def sample_times(self) -> np.ndarray:
        """t_k = k / rate_hz, k = 0..N (the same numbers as ``sample_time``)."""
        return np.arange(self.n_steps + 1) / self.rate_hz


@dataclass
class SimulationResult:
    """Time series of a run. One run: series (K,), states (K, 6). A batch: (B, K) and (B, K, 6).

    Sample k holds the state x_k at t_k, the road sample r_k, the command u_k computed from
    x_k, the command ``u_applied`` held by the plant over [t_k, t_{k+1}) (u_{k-d}), and the
    controller's ``internal_state()`` right after computing u_k (what ControllerStatus
    carries for state k). After a divergence the remaining samples are NaN.
    """

    t: np.ndarray
    states: np.ndarray
    u: np.ndarray
    u_applied: np.ndarray
    road: np.ndarray
    road_rate: np.ndarray
    body_acceleration: np.ndarray
    suspension_travel: np.ndarray
    xb: np.ndarray
    theta_hat: np.ndarray
    spool_on_stop: np.ndarray
    travel_exceeded: np.ndarray
    controller_state: dict[str, np.ndarray]
    plant_params: PlantParameters | Sequence[PlantParameters]  # a sequence for a batch
    settings: SimulationSettings
    controller_name: str
    settle_reference: float
    diverged: Flag  # bool, or (B,) bool
    diverged_at: Real  # [s] first non-finite sample time, NaN if none; (B,) for a batch
    settle_fraction: float = DEFAULT_SETTLE_FRACTION
    extra: dict[str, object] = field(default_factory=dict)

    @property
    def body_position(self) -> np.ndarray:
        """x1, the body position [m] (time on the last axis)."""
        return self.states[..., 0]

    @property
    def wheel_position(self) -> np.ndarray:
        """x3, the wheel position [m]."""
        return self.states[..., 2]

    @property
    def load_pressure(self) -> np.ndarray:
        """x5, the load pressure P_L [Pa]."""
        return self.states[..., 4]

    @property
    def spool(self) -> np.ndarray:
        """x6, the spool position [m]."""
        return self.states[..., 5]

    @property
    def theta_true(self) -> Real:
        """The true plant's theta = alpha A [N/m^3] (one per member for a batch)."""
        if isinstance(self.plant_params, PlantParameters):
            return self.plant_params.theta
        return np.array([p.theta for p in self.plant_params])

    @property
    def is_batch(self) -> bool:
        """A batch result (one plant per member) rather than one run."""
        return not isinstance(self.plant_params, PlantParameters)

    def member(self, index: int) -> "SimulationResult":
        """Batch member ``index`` as a single run."""
        if isinstance(self.plant_params, PlantParameters):
            raise ValueError("member() needs a batch result")
        changes: dict[str, Any] = {"states": self.states[index]}  # dataclasses.replace by field name
        for name in _SERIES:
            if name != "t":
                changes[name] = getattr(self, name)[index]
        changes["controller_state"] = {k: v[index] for k, v in self.controller_state.items()}
        changes["plant_params"] = self.plant_params[index]
        changes["diverged"] = bool(np.asarray(self.diverged)[index])
        changes["diverged_at"] = float(np.asarray(self.diverged_at)[index])
        return dataclasses.replace(self, **changes)

    @cached_property
    def metrics(self) -> Metrics:
        """The run's metrics (``compute_metrics``), with the plant's limits and settling reference."""
        p = self.plant_params if isinstance(self.plant_params, PlantParameters) else self.plant_params[0]
        return compute_metrics(
            self.t,
            self.body_acceleration,
            self.suspension_travel,
            self.spool,
            self.u_applied,  # what the valve got, as a bag's PlantState.applied_command records it
            self.load_pressure,
            theta_hat=self.theta_hat,
            theta_true=self.theta_true,
            spool_on_stop=self.spool_on_stop,
            spool_limit=p.spool_limit,
            travel_limit=p.travel_limit,
            settle_reference=self.settle_reference,
            settle_fraction=self.settle_fraction,
        )

    def every(self, stride: int) -> "SimulationResult":
        """Every ``stride``-th sample (e.g. a 20 kHz run on a 1 kHz grid)."""
        if isinstance(stride, bool) or int(stride) != stride or stride < 1:
            raise ValueError(f"stride must be a positive integer, got {stride!r}")
        every = slice(None, None, int(stride))
        changes: dict[str, Any] = {"states": self.states[..., every, :]}  # as in member()
        for name in _SERIES:
            changes[name] = getattr(self, name)[..., every]
        changes["controller_state"] = {k: v[..., every] for k, v in self.controller_state.items()}
        return dataclasses.replace(self, **changes)


# fields with time on the last axis
_SERIES = (
    "t", "u", "u_applied", "road", "road_rate", "body_acceleration", "suspension_travel",
    "xb", "theta_hat", "spool_on_stop", "travel_exceeded",
)


def disturbance_end(road: RoadProfile) -> float:
    """The reference time of the settling metric: the road's ``end`` if it has one, else 0."""
    end = getattr(road, "end", None)
    return float(end) if end is not None else 0.0


def with_overrides(settings: SimulationSettings | None, overrides: Mapping[str, Any]) -> SimulationSettings:
    """``settings`` (default ones) with keyword overrides; an unknown name is a ValueError."""
    names = {f.name for f in dataclasses.fields(SimulationSettings)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(
            f"unknown simulation setting(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
        )
    return dataclasses.replace(settings or SimulationSettings(), **overrides)


def _reset_controller(controller: Controller, x0: FloatArray, xb0: Real | None,
                      theta_hat0: Real | None) -> None:
    kwargs: dict[str, Real] = {}
    if xb0 is not None:
        kwargs["xb"] = xb0
    if theta_hat0 is not None:
        kwargs["theta_hat"] = theta_hat0
    controller.reset(x0, 0.0, **kwargs)


def controller_name(controller: object) -> str:
    """The law's ``name`` (its class name if it has none)."""
    return str(getattr(controller, "name", type(controller).__name__))


class _Recorder:
    """Collects per-sample values; NaN-fills what a divergence left unwritten."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.u: list[Real] = []
        self.u_applied: list[Real] = []
        self.states: list[Sequence[float] | FloatArray] = []
        self.internal: dict[str, list[object]] = {}

    def add(self, x: Sequence[float] | FloatArray, u: Real, u_applied: Real,
            internal: Mapping[str, object]) -> None:
        self.states.append(x)
        self.u.append(u)
        self.u_applied.append(u_applied)
        for key, value in internal.items():
            self.internal.setdefault(key, []).append(value)

    def drop_last(self) -> None:
        self.states.pop()
        self.u.pop()
        self.u_applied.pop()
        for values in self.internal.values():
            values.pop()

    @staticmethod
    def padded(values: Sequence[object], n: int, tail: tuple[int, ...] = ()) -> FloatArray:
        a = np.full((n, *tail), np.nan)
        if values:
            a[: len(values)] = np.asarray(values, dtype=float)
        return a


def simulate(
    controller: Controller,
    road: RoadProfile | None = None,
    plant_params: PlantParameters | None = None,
    *,
    settings: SimulationSettings | None = None,
    plant_alpha_scale: float = 1.0,
    x0: Sequence[float] | None = None,
    xb0: float | None = None,
    theta_hat0: float | None = None,
    settle_reference: float | None = None,
    on_divergence: str = "raise",
    **setting_overrides: object,
) -> SimulationResult:
    """Run one plant with ``controller`` (which keeps the parameters it was built with).

    road: default the paper's bump. plant_params: the *true* plant (default nominal), scaled
    by ``plant_alpha_scale``. Timing from ``settings`` and keyword overrides (duration,
    rate_hz, substeps, delay_steps, initial_command, compensation: with "predictor" or "profile"
    the controller runs inside a ``DelayCompensator`` built from its nominal parameters,
    delay_steps and substeps; ``u`` records a profile's first sub-command).
    ``on_divergence``: "raise" re-raises ``PlantDivergedError``, the controller's
    ``ControllerDivergedError`` (both FloatingPointErrors) or the ``ValueError`` of a non-finite
    command; "stop" ends the run there and returns NaN from the first sample that could not be
    computed, ``diverged`` set.
    """
    if on_divergence not in ("raise", "stop"):
        raise ValueError(f"on_divergence must be 'raise' or 'stop', got {on_divergence!r}")
    settings = with_overrides(settings, setting_overrides)
    check_run_memory(settings.duration, settings.rate_hz)
    road = road if road is not None else CosineBump()
    params = (plant_params or PlantParameters()).with_alpha_scale(plant_alpha_scale)
    x_init = [0.0] * 6 if x0 is None else [float(v) for v in x0]

    times = settings.sample_times()
    heights, rates = road.sample(times)
    heights = np.asarray(heights, dtype=float)
    rates = np.asarray(rates, dtype=float)
    if not (np.all(np.isfinite(heights)) and np.all(np.isfinite(rates))):
        raise ValueError("the road profile returned non-finite samples")
    t_list = times.tolist()
    r_list = heights.tolist()
    rd_list = rates.tolist()

    plant = QuarterCarPlant(params, x_init, settings.substeps, kernel=settings.plant_kernel)
    sampled = SampledPlant(plant, settings.rate_hz, settings.delay_steps, settings.initial_command,
                           settings.command_limit)
    if settings.law_kernel is not None and hasattr(controller, "law_kernel"):
        controller.law_kernel = settings.law_kernel
    if settings.compensation != "none":
        controller = DelayCompensator(
            controller,  # type: ignore[arg-type]
            settings.compensation,
            delay_steps=settings.delay_steps,
            substeps=settings.substeps,
            period=settings.dt,
            nominal=getattr(controller, "params", None),
            initial_command=settings.initial_command,
            command_limit=settings.command_limit,
            road_estimate=settings.road_estimate,
        )
    _reset_controller(controller, np.array(x_init), xb0, theta_hat0)

    n = settings.n_steps + 1
    dt = settings.dt
    rec = _Recorder(n)
    diverged_at = math.nan
    step = controller.step
    internal_state = controller.internal_state
    state_tuple = plant.state_tuple
    try:
        for k in range(n):
            x = state_tuple()
            u = step(t_list[k], x, dt)
            u = u if isinstance(u, tuple) else float(u)  # a profile goes to the plant as it is
            applied = sampled.next_applied_command(u)
            rec.add(x, command_sample(u), applied, internal_state())
            if k < n - 1:
                sampled.advance(u, r_list[k], rd_list[k])
    except (FloatingPointError, ValueError) as exc:
        # PlantDivergedError and the controllers' ControllerDivergedError are FloatingPointErrors
        non_finite_command = isinstance(exc, ValueError) and "command must be finite" in str(exc)
        if on_divergence == "raise" or not (isinstance(exc, FloatingPointError) or non_finite_command):
            raise
        if non_finite_command:
            rec.drop_last()  # that sample has no valid command
        # the first sample without a valid state and command
        diverged_at = t_list[len(rec.states)]
    return _assemble(
        rec, times, heights, rates, params, settings, controller, road, settle_reference, diverged_at
    )


def numeric_series(values: Mapping[str, list[object]], n: int,
                   pad: Callable[[list[object], int], FloatArray]) -> dict[str, FloatArray]:
    """The numeric entries of the recorded internal states as padded arrays (others dropped)."""
    out = {}
    for key, series in values.items():
        try:
            out[key] = pad(series, n)
        except (TypeError, ValueError):
            continue
    return out


def _assemble(
    rec: _Recorder,
    times: np.ndarray,
    heights: np.ndarray,
    rates: np.ndarray,
    params: PlantParameters,
    settings: SimulationSettings,
    controller: Controller,
    road: RoadProfile,
    settle_reference: float | None,
    diverged_at: float,
) -> SimulationResult:
    n = times.size
    states = rec.padded(rec.states, n, (6,))
    u = rec.padded(rec.u, n)
    u_applied = rec.padded(rec.u_applied, n)
    internal = numeric_series(rec.internal, n, rec.padded)
    out = outputs(tuple(states.T), params)
    return SimulationResult(
        t=times,
        states=states,
        u=u,
        u_applied=u_applied,
        road=heights,
        road_rate=rates,
        body_acceleration=np.asarray(out.body_acceleration, dtype=float),
        suspension_travel=np.asarray(out.suspension_travel, dtype=float),
        xb=internal.get("xb", np.full(n, np.nan)),
        theta_hat=internal.get("theta_hat", np.full(n, np.nan)),
        spool_on_stop=np.asarray(out.spool_on_stop, dtype=bool),
        travel_exceeded=np.asarray(out.travel_exceeded, dtype=bool),
        controller_state=internal,
        plant_params=params,
        settings=settings,
        controller_name=controller_name(controller),
        settle_reference=disturbance_end(road) if settle_reference is None else float(settle_reference),
        diverged=not math.isnan(diverged_at),
        diverged_at=diverged_at,
    )


def simulate_continuous(
    controller: Controller,
    road: RoadProfile | None = None,
    plant_params: PlantParameters | None = None,
    *,
    rate_hz: float = CONTINUOUS_MIN_RATE_HZ,
    substeps: int = 1,
    duration: float = 3.0,
    **kwargs: Any,
) -> SimulationResult:
    """The fine-step stand-in for continuous time: controller at >= 20 kHz, no extra delay.

    The paper's laws are continuous-time; at 20 kHz the hold's effect on the paper's gains
    (p = 1200 rad/s, p Ts = 0.06) is small and the results converge (docs/simulator.md).
    """
    if rate_hz < CONTINUOUS_MIN_RATE_HZ:
        raise ValueError(f"continuous mode needs rate_hz >= {CONTINUOUS_MIN_RATE_HZ:g} Hz, got {rate_hz!r}")
    if kwargs.get("delay_steps", 0):
        raise ValueError("continuous mode has no command delay (delay_steps must be 0)")
    settings = SimulationSettings(duration=duration, rate_hz=rate_hz, substeps=substeps)
    return simulate(controller, road, plant_params, settings=settings, **kwargs)
