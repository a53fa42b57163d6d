"""Many plant variations at once: the simulator's loop on arrays with a leading batch axis.

One controller instance (built with the nominal parameters it believes) computes the commands
for all N members at once; the control laws are written with ``quarter_car_plant.elementwise``
ops and run on arrays unchanged. Member i reproduces ``simulate(controller, road, params[i])``
(same operation order; the tests hold it to rounding). A member that diverges is frozen and
NaN-filled from the first missing sample instead of stopping the batch.

Each member may have its own road (a list of profiles, e.g. ISO 8608 roads of per-member class,
speed and seed): ``sample_roads`` samples each distinct profile once (frozen profiles compare by
value), and its arrays can be handed to several batch calls (``road_samples``), so a campaign's
laws on the same roads pay for the roads once. ``result.extra["settle_references"]`` holds each
member's own settling reference (its road's end).
"""

from __future__ import annotations

import math
from typing import Any, Sequence, cast

import numpy as np
from numpy.typing import ArrayLike

from quarter_car_plant.model import outputs
from quarter_car_plant.numeric_types import FloatArray, Real
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import BatchQuarterCarPlant
from quarter_car_plant.sampled_plant import SampledPlant
from road_profile.profiles import CosineBump, RoadProfile
from suspension_sim.simulator import (
    Controller,
    SimulationResult,
    SimulationSettings,
    controller_name,
    disturbance_end,
    numeric_series,
    with_overrides,
)


def sample_roads(
    roads: Sequence[RoadProfile], times: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heights and rates (N, K) of one road per member, and each member's settling reference (N,).

    A profile that appears several times is sampled once (profiles are frozen dataclasses, equal
    by value): the rows are the profile's own ``sample(times)``, bit for bit.
    """
    times = np.asarray(times, dtype=float)
    heights = np.empty((len(roads), times.size))
    rates = np.empty((len(roads), times.size))
    references = np.empty(len(roads))
    first: dict[RoadProfile, int] = {}
    for i, r in enumerate(roads):
        try:
            j = first.setdefault(r, i)
        except TypeError:  # an unhashable profile: sampled on its own
            j = i
        if j != i:
            heights[i], rates[i], references[i] = heights[j], rates[j], references[j]
            continue
        h, hd = r.sample(times)
        heights[i] = np.asarray(h, float)
        rates[i] = np.asarray(hd, float)
        references[i] = disturbance_end(r)
    if not (np.all(np.isfinite(heights)) and np.all(np.isfinite(rates))):
        raise ValueError("a road profile returned non-finite samples")
    return heights, rates, references


def _road_samples(road: RoadProfile | Sequence[RoadProfile], times: FloatArray,
                  size: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Road heights and rates of shape (N, K) and the settling references (N,): one profile for
    all, or one per member."""
    if not isinstance(road, (list, tuple)):
        road = cast(RoadProfile, road)  # not a list or tuple of profiles: one profile for all
        h, hd = road.sample(times)
        heights = np.broadcast_to(np.asarray(h, float), (size, times.size))
        rates = np.broadcast_to(np.asarray(hd, float), (size, times.size))
        references = np.full(size, disturbance_end(road))
        if not (np.all(np.isfinite(heights)) and np.all(np.isfinite(rates))):
            raise ValueError("a road profile returned non-finite samples")
        return heights, rates, references
    roads = list(road)
    if len(roads) != size:
        raise ValueError(f"got {len(roads)} road profiles for {size} batch members")
    return sample_roads(roads, times)


def _given_samples(
    road_samples: Sequence[ArrayLike], times: FloatArray, size: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Precomputed (heights, rates[, references]) of shape (N, K), checked."""
    if not isinstance(road_samples, (tuple, list)) or len(road_samples) not in (2, 3):
        raise ValueError("road_samples must be (heights, rates) or (heights, rates, settle_references)")
    heights = np.asarray(road_samples[0], dtype=float)
    rates = np.asarray(road_samples[1], dtype=float)
    for name, a in (("heights", heights), ("rates", rates)):
        if a.shape != (size, times.size):
            raise ValueError(f"road_samples {name} must have shape {(size, times.size)}, got {a.shape}")
    if not (np.all(np.isfinite(heights)) and np.all(np.isfinite(rates))):
        raise ValueError("road_samples hold non-finite values")
    references = np.zeros(size) if len(road_samples) == 2 else np.asarray(road_samples[2], dtype=float)
    if references.shape != (size,):
        raise ValueError(f"road_samples settle_references must have shape ({size},), got {references.shape}")
    return heights, rates, references


def _per_member(value: ArrayLike, size: int, name: str) -> FloatArray:
    """``value`` (a scalar or one per member) as a new (size,) float array."""
    a = np.asarray(value, dtype=float)
    try:
        return np.broadcast_to(a, (size,)).copy()
    except ValueError:
        raise ValueError(f"{name} must be a scalar or have {size} entries, got shape {a.shape}") from None


def _run_loop(
    controller: Controller,
    sampled: SampledPlant[FloatArray],
    plant: BatchQuarterCarPlant,
    t_list: list[float],
    r_cols: np.ndarray,
    rd_cols: np.ndarray,
    dt: float,
    states: np.ndarray,
    u_rec: np.ndarray,
    applied_rec: np.ndarray,
    internal: dict[str, list[object]],
) -> None:
    """The rig timeline on the batch (the same order as ``simulator.simulate``)."""
    size = plant.size
    step = controller.step
    internal_state = controller.internal_state
    n = len(t_list)
    with np.errstate(all="ignore"):  # diverged members may overflow in the controller; they are masked
        for k in range(n):
            block = plant.physical_block()
            states[k] = block
            u = np.asarray(step(t_list[k], tuple(block), dt), dtype=float)
            if u.shape != (size,):
                u = np.broadcast_to(u, (size,))
            u_rec[k] = u
            applied_rec[k] = sampled.next_applied_command(u)
            for key, value in internal_state().items():
                per_member = np.broadcast_to(value, (size,)) if np.ndim(value) == 0 else value
                internal.setdefault(key, []).append(per_member)
            if k < n - 1:
                sampled.advance(u, r_cols[k], rd_cols[k])


def simulate_batch(
    controller: Controller,
    road: RoadProfile | Sequence[RoadProfile] | None = None,
    plant_params: Sequence[PlantParameters] = (),
    *,
    settings: SimulationSettings | None = None,
    x0: ArrayLike | None = None,
    xb0: ArrayLike | None = None,
    theta_hat0: ArrayLike | None = None,
    settle_reference: float | None = None,
    kernel: str = "auto",
    road_samples: Sequence[ArrayLike] | None = None,
    **setting_overrides: Any,
) -> SimulationResult:
    """Simulate N = len(plant_params) true plants with one (array-capable) controller.

    road: one profile for all members or one per member (default the paper's bump). x0: one
    state (6,) or one per member (N, 6); xb0, theta_hat0: scalars or (N,). Returns a
    ``SimulationResult`` with series (N, K), states (N, K, 6), ``diverged`` and
    ``diverged_at`` of shape (N,); ``result.member(i)`` is member i as a single run. kernel:
    how the plant's RK4 and the law's generated terms run (``quarter_car_plant.plant.BATCH_KERNELS``;
    "auto" compiles them where numba is installed); the plant gives the same numbers on every
    kernel, the law the same to the last bits. road_samples: (heights, rates[, settle_references])
    already sampled on ``settings.sample_times()`` (``sample_roads``), in place of ``road``.
    ``result.extra["settle_references"]``: each member's settling reference (N,).
    """
    params = list(plant_params)
    if not params:
        raise ValueError("simulate_batch needs at least one PlantParameters")
    settings = with_overrides(settings, setting_overrides)
    if settings.compensation != "none":
        # the compensator predicts one plant with the scalar integrator, and the batch plant holds one
        # command per period (no profiles): run simulate() per plant instead
        raise ValueError(
            f"simulate_batch has no delay compensation (got compensation {settings.compensation!r}); "
            "run simulate() for each plant"
        )
    size = len(params)
    times = settings.sample_times()
    if road_samples is not None:
        if road is not None:
            raise ValueError("give road or road_samples, not both")
        heights, rates, references = _given_samples(road_samples, times, size)
    else:
        heights, rates, references = _road_samples(road if road is not None else CosineBump(), times, size)
    reference = float(np.max(references))

    plant = BatchQuarterCarPlant(params, settings.substeps, allow_divergence=True, kernel=kernel)
    x_init = np.zeros((size, 6)) if x0 is None else np.asarray(x0, dtype=float)
    plant.reset(x_init)
    sampled: SampledPlant[FloatArray] = SampledPlant(
        plant, settings.rate_hz, settings.delay_steps, settings.initial_command, settings.command_limit)
    reset_kwargs: dict[str, Real] = {}
    if xb0 is not None:
        reset_kwargs["xb"] = _per_member(xb0, size, "xb0")
    if theta_hat0 is not None:
        reset_kwargs["theta_hat"] = _per_member(theta_hat0, size, "theta_hat0")
    controller.reset(plant.state_tuple(), 0.0, **reset_kwargs)

    n = times.size
    dt = settings.dt
    t_list = times.tolist()
    r_cols = np.ascontiguousarray(heights.T)
    rd_cols = np.ascontiguousarray(rates.T)
    states = np.empty((n, 6, size))
    u_rec = np.empty((n, size))
    applied_rec = np.empty((n, size))
    internal: dict[str, list[object]] = {}
    # for the run: a member whose law blows up gets a NaN command (the plant then freezes it)
    # instead of the controller raising for the whole batch; the law's terms run on `kernel`
    run_settings = {"mask_divergence": True, "batch_kernel": kernel}
    previous = {name: getattr(controller, name) for name in run_settings if hasattr(controller, name)}
    for name in previous:
        setattr(controller, name, run_settings[name])
    try:
        _run_loop(
            controller, sampled, plant, t_list, r_cols, rd_cols, dt, states, u_rec, applied_rec, internal
        )
    finally:
        for name, value in previous.items():
            setattr(controller, name, value)

    states_b = np.transpose(states, (2, 0, 1)).copy()  # (N, K, 6)
    series_internal = numeric_series(internal, n, lambda v, m: np.asarray(v, dtype=float).T.copy())
    invalid = plant.diverged[:, None] & (times[None, :] >= plant.diverged_at[:, None])
    states_b[invalid] = np.nan
    u_b = np.where(invalid, np.nan, u_rec.T)
    applied_b = np.where(invalid, np.nan, applied_rec.T)
    for key in series_internal:
        series_internal[key] = np.where(invalid, np.nan, series_internal[key])
    # outputs on the (K, N) layout, where the per-member parameters (N,) broadcast
    out_kn = outputs(tuple(np.moveaxis(states, 1, 0)), plant.params)
    out = type(out_kn)(*(np.asarray(v).T for v in (
        out_kn.body_acceleration, out_kn.suspension_travel, out_kn.spool_on_stop, out_kn.travel_exceeded
    )))
    out = type(out)(
        body_acceleration=np.where(invalid, np.nan, out.body_acceleration),
        suspension_travel=np.where(invalid, np.nan, out.suspension_travel),
        spool_on_stop=out.spool_on_stop,
        travel_exceeded=out.travel_exceeded,
    )
    nan_series = np.full((size, n), np.nan)
    return SimulationResult(
        t=times,
        states=states_b,
        u=u_b,
        u_applied=applied_b,
        road=np.array(heights),
        road_rate=np.array(rates),
        body_acceleration=np.asarray(out.body_acceleration, dtype=float),
        suspension_travel=np.asarray(out.suspension_travel, dtype=float),
        xb=series_internal.get("xb", nan_series),
        theta_hat=series_internal.get("theta_hat", nan_series),
        spool_on_stop=np.asarray(out.spool_on_stop, dtype=bool) & ~invalid,
        travel_exceeded=np.asarray(out.travel_exceeded, dtype=bool) & ~invalid,
        controller_state=series_internal,
        plant_params=params,
        settings=settings,
        controller_name=controller_name(controller),
        settle_reference=reference if settle_reference is None else float(settle_reference),
        diverged=plant.diverged.copy(),
        diverged_at=plant.diverged_at.copy(),
        extra={"settle_references": references.copy()},
    )


def alpha_variations(
    scales: Sequence[float], nominal: PlantParameters | None = None
) -> list[PlantParameters]:
    """The nominal plant with alpha scaled by each of ``scales`` (e.g. the +-5 % sweep)."""
    nominal = nominal or PlantParameters()
    out = []
    for s in scales:
        if not (math.isfinite(s) and s > 0.0):
            raise ValueError(f"alpha scale must be a finite positive number, got {s!r}")
        out.append(nominal.with_alpha_scale(s))
    return out
