"""Offline studies: which control rate each law needs (with and without one sample of delay),
and robustness to the plant's alpha. Plain numpy; ``study_reports`` writes their tables and plots."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from quarter_car_plant.numeric_types import BoolArray, FloatArray
from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump
from suspension_controllers.delay_compensation import check_compensation
from suspension_controllers.registry import make_controller
from suspension_controllers.road_estimate import DEFAULT_ROAD_ESTIMATE
from suspension_sim.batch import alpha_variations, simulate_batch
from suspension_sim.metrics import Metrics
from suspension_sim.simulator import SimulationResult, check_run_memory, simulate

if TYPE_CHECKING:
    from suspension_sim.cases import PaperCase  # cases imports this module's neighbours, not it

REFERENCE_RATE_HZ = 20000.0
PLANT_STEP = 1.0 / REFERENCE_RATE_HZ  # every run integrates the plant with this RK4 step
STUDY_CONTROLLERS = ("backstepping", "ii", "adaptive_ii", "adaptive_backstepping")
DEFAULT_RATES_HZ = (500.0, 1000.0, 2000.0, 4000.0, 5000.0, 10000.0)
COMPARE_GRID_HZ = 500.0  # every rate above samples these instants, so runs compare point by point
# A rate suffices if RMS and peak body acceleration stay within these of the 20 kHz reference.
# Metrics, not the pointwise deviation: backstepping slides on the valve's sign switch (x6 = 0),
# and the timing of those sharp spikes shifts with the rate even when the response is the same.
RMS_TOLERANCE = 0.05
PEAK_TOLERANCE = 0.10


def _substeps_for(rate_hz: float) -> int:
    substeps = REFERENCE_RATE_HZ / rate_hz
    if abs(substeps - round(substeps)) > 1e-9:
        raise ValueError(f"study rates must divide {REFERENCE_RATE_HZ:g} Hz, got {rate_hz:g} Hz")
    return int(round(substeps))


def acceleration_deviation(run: SimulationResult, reference: SimulationResult) -> float:
    """RMS of (a - a_ref) over RMS of a_ref on the common 500 Hz grid; inf if the run diverged."""
    if run.diverged:
        return math.inf
    a = run.every(int(round(run.settings.rate_hz / COMPARE_GRID_HZ))).body_acceleration
    b = reference.every(int(round(reference.settings.rate_hz / COMPARE_GRID_HZ))).body_acceleration
    n = min(a.size, b.size)
    diff = a[:n] - b[:n]
    if not np.all(np.isfinite(diff)):
        return math.inf
    return float(np.sqrt(np.mean(diff**2)) / np.sqrt(np.mean(b[:n] ** 2)))


def within_fidelity(diverged: bool, rms_change: float, peak_change: float, peak_travel: float) -> bool:
    """The fidelity target against a reference run: RMS within RMS_TOLERANCE, peak within
    PEAK_TOLERANCE, travel within the nominal plant's limit, no divergence."""
    return (
        not diverged
        and abs(rms_change) <= RMS_TOLERANCE
        and abs(peak_change) <= PEAK_TOLERANCE
        and peak_travel <= PlantParameters().travel_limit
    )


@dataclass(frozen=True)
class RateRow:
    """One law at one control rate and delay, against the 20 kHz reference run."""

    controller: str
    rate_hz: float
    delay_steps: int
    diverged: bool
    deviation: float  # relative RMS deviation of body acceleration from the 20 kHz reference
    rms_change: float  # RMS body acceleration / reference's - 1
    peak_change: float  # peak body acceleration / reference's - 1
    rms_body_acceleration: float
    peak_body_acceleration: float
    peak_suspension_travel: float
    spool_saturation_time: float
    compensation: str = "none"  # the law's delay compensation (road estimated from the wheel)

    @property
    def acceptable(self) -> bool:
        """Within the fidelity bounds of the reference (``within_fidelity``)."""
        return within_fidelity(self.diverged, self.rms_change, self.peak_change, self.peak_suspension_travel)


def _run(name: str, gain_set: str, rate_hz: float, delay: int, duration: float,
         compensation: str = "none") -> SimulationResult:
    nominal = PlantParameters()
    return simulate(
        make_controller(name, nominal, gain_set),
        CosineBump(),
        nominal,
        duration=duration,
        rate_hz=rate_hz,
        substeps=_substeps_for(rate_hz),
        delay_steps=delay,
        compensation=compensation,
        on_divergence="stop",
    )


def rate_study(
    controllers: Sequence[str] = STUDY_CONTROLLERS,
    rates_hz: Sequence[float] = DEFAULT_RATES_HZ,
    delays: Sequence[int] = (0, 1),
    gain_set: str = "paper",
    duration: float = 3.0,
    progress: Callable[[str], None] | None = None,
    compensations: Sequence[str] = ("none",),
) -> list[RateRow]:
    """Every controller at every rate, delay and compensation on the paper's bump, against a
    20 kHz reference. A compensation other than "none" runs only with a delay (d >= 1): without
    one there is nothing to predict."""
    for rate in rates_hz:
        _substeps_for(rate)  # every rate checked before the first run, not at its turn
    for compensation in compensations:
        check_compensation(compensation)
    plan = [(rate, delay, comp) for rate in rates_hz for delay in delays for comp in compensations
            if comp == "none" or delay >= 1]
    rows = []
    total = len(controllers) * (1 + len(plan))
    done = 0
    for name in controllers:
        reference = _run(name, gain_set, REFERENCE_RATE_HZ, 0, duration)
        ref = reference.metrics
        done += 1
        for rate, delay, compensation in plan:
            done += 1
            if progress:
                how = f", {compensation}" if compensation != "none" else ""
                progress(f"[{done}/{total}] {name} at {rate:g} Hz, delay {delay}{how}")
            run = _run(name, gain_set, rate, delay, duration, compensation)
            m = run.metrics
            rows.append(
                RateRow(
                    name,
                    float(rate),
                    int(delay),
                    bool(run.diverged),
                    acceleration_deviation(run, reference),
                    float(m.rms_body_acceleration / ref.rms_body_acceleration - 1.0),
                    float(m.peak_body_acceleration / ref.peak_body_acceleration - 1.0),
                    float(m.rms_body_acceleration),
                    float(m.peak_body_acceleration),
                    float(m.peak_suspension_travel),
                    float(m.spool_saturation_time),
                    compensation,
                )
            )
    return rows


def required_rates(rows: Sequence[RateRow]) -> dict[tuple[str, int, str], float]:
    """(controller, delay, compensation) -> the lowest rate from which every faster studied rate
    is acceptable (NaN if not even the fastest is)."""
    out: dict[tuple[str, int, str], float] = {}
    for key in sorted({(r.controller, r.delay_steps, r.compensation) for r in rows}):
        ladder = sorted((r for r in rows if (r.controller, r.delay_steps, r.compensation) == key),
                        key=lambda r: r.rate_hz)
        needed = math.nan
        for row in reversed(ladder):
            if not row.acceptable:
                break
            needed = row.rate_hz
        out[key] = needed
    return out


@dataclass(frozen=True)
class SweepResult:
    """One law over the alpha sweep: the metrics per alpha scale (the paper's +-5 % and beyond)."""

    controller: str
    alpha_scales: FloatArray
    rms_body_acceleration: FloatArray
    peak_body_acceleration: FloatArray
    peak_suspension_travel: FloatArray
    diverged: BoolArray

    def relative_rms_change(self) -> FloatArray:
        """RMS body acceleration relative to the nominal plant's (alpha scale 1)."""
        i = int(np.argmin(np.abs(self.alpha_scales - 1.0)))
        change: FloatArray = self.rms_body_acceleration / self.rms_body_acceleration[i] - 1.0
        return change


def alpha_sweep(
    controllers: Sequence[str] = ("passive", *STUDY_CONTROLLERS),
    scales: Sequence[float] = tuple(np.round(np.linspace(0.8, 1.2, 9), 4)),
    rate_hz: float = REFERENCE_RATE_HZ,
    gain_set: str = "paper",
    duration: float = 3.0,
    progress: Callable[[str], None] | None = None,
) -> list[SweepResult]:
    """Each controller (nominal alpha) against true plants with alpha scaled, in one batch each."""
    nominal = PlantParameters()
    if not any(abs(s - 1.0) < 1e-12 for s in scales):
        scales = (*scales, 1.0)
    # before anything per plant or per sample: simulate_batch keeps every sample of every member
    check_run_memory(duration, rate_hz, len(scales), what="the sweep's batch")
    _substeps_for(rate_hz)
    scales_arr = np.array(sorted(scales), dtype=float)
    plants = alpha_variations(scales_arr.tolist(), nominal)
    out = []
    for i, name in enumerate(controllers):
        if progress:
            progress(
                f"[{i + 1}/{len(controllers)}] {name}: {scales_arr.size} plants at {rate_hz:g} Hz (batch)"
            )
        result = simulate_batch(
            make_controller(name, nominal, gain_set),
            CosineBump(),
            plants,
            duration=duration,
            rate_hz=rate_hz,
            substeps=_substeps_for(rate_hz),
        )
        m = result.metrics
        out.append(
            SweepResult(
                name,
                scales_arr,
                np.asarray(m.rms_body_acceleration, float),
                np.asarray(m.peak_body_acceleration, float),
                np.asarray(m.peak_suspension_travel, float),
                np.asarray(result.diverged, bool),
            )
        )
    return out


# --- delay compensation at a slow link (docs/controllers.md "Delay compensation") -------------

# the compensations with the road as the controller assumes it: "predictor" and "profile" with the
# default road estimate (from the wheel, suspension_controllers.road_estimate), "..., r = 0" without
# one, and "profile, known road" with the bump itself handed to it (an oracle no controller has)
COMPENSATION_VARIANTS = ("none", "predictor, r = 0", "predictor", "profile, r = 0", "profile",
                         "profile, known road")


@dataclass(frozen=True)
class CompensationRow:
    """One law in one paper case with one delay compensation, against the 20 kHz run."""

    case: str
    controller: str
    compensation: str  # a COMPENSATION_VARIANTS entry; "known road" is the study's oracle
    diverged: bool
    rms_body_acceleration: float
    peak_body_acceleration: float
    peak_suspension_travel: float
    rms_change: float  # RMS body acceleration / the 20 kHz run's - 1
    peak_change: float  # peak body acceleration / the 20 kHz run's - 1
    reference_rms: float
    reference_peak: float

    @property
    def acceptable(self) -> bool:
        """Within the fidelity bounds of the 20 kHz run (``within_fidelity``)."""
        return within_fidelity(self.diverged, self.rms_change, self.peak_change, self.peak_suspension_travel)


def compensated_run(
    name: str,
    case: object,
    compensation: str,
    *,
    rate_hz: float,
    delay_steps: int,
    substeps: int,
    gain_set: str = "paper",
    duration: float = 3.0,
) -> SimulationResult:
    """One law of a paper case (``cases.PaperCase``) on the bump at ``rate_hz`` with the delay and
    a COMPENSATION_VARIANTS entry. "..., r = 0" assumes a flat road over the horizon, the plain
    "predictor" and "profile" estimate it from the wheel (the default, as in the node); "profile,
    known road" hands the compensator the bump itself (an oracle no controller has)."""
    from suspension_controllers.delay_compensation import DelayCompensator

    nominal = PlantParameters()
    road = CosineBump()
    law = make_controller(name, nominal, gain_set)
    mode, _, road_note = compensation.partition(", ")
    controller: object = law
    road_estimate = "none" if road_note == "r = 0" else DEFAULT_ROAD_ESTIMATE
    if compensation == "profile, known road":

        def preview(t: float) -> tuple[float, float]:
            h, hd = road.sample(t)
            return float(h), float(hd)

        controller = DelayCompensator(law, "profile", delay_steps=delay_steps, substeps=substeps,
                                      period=1.0 / rate_hz, road_preview=preview)
        mode = "none"  # already wrapped
    elif compensation not in COMPENSATION_VARIANTS:
        raise ValueError(
            f"compensation must be one of {', '.join(COMPENSATION_VARIANTS)}, got {compensation!r}"
        )
    return simulate(
        controller,  # type: ignore[arg-type]
        road,
        nominal,
        plant_alpha_scale=case.plant_alpha_scale,  # type: ignore[attr-defined]
        theta_hat0=case.theta_hat0(name, nominal),  # type: ignore[attr-defined]
        duration=duration,
        rate_hz=rate_hz,
        substeps=substeps,
        delay_steps=delay_steps,
        compensation=mode,
        road_estimate=road_estimate,
        on_divergence="stop",
    )


def reference_run(case: PaperCase, name: str, *, gain_set: str = "paper",
                  duration: float = 3.0) -> SimulationResult:
    """Law ``name`` in paper case ``case`` (``cases.PaperCase``) on the bump at 20 kHz without
    delay: the offline stand-in for the paper's continuous time."""
    nominal = PlantParameters()
    return simulate(
        make_controller(name, nominal, gain_set), CosineBump(), nominal,
        plant_alpha_scale=case.plant_alpha_scale, theta_hat0=case.theta_hat0(name, nominal),
        duration=duration, rate_hz=REFERENCE_RATE_HZ, substeps=1, on_divergence="stop",
    )


def reference_metrics(case: PaperCase, name: str, *, gain_set: str = "paper",
                      duration: float = 3.0) -> Metrics:
    """The metrics of ``reference_run``."""
    return reference_run(case, name, gain_set=gain_set, duration=duration).metrics


def compensation_study(
    case_keys: Sequence[str] | None = None,
    variants: Sequence[str] = COMPENSATION_VARIANTS,
    rate_hz: float = 1000.0,
    delay_steps: int = 1,
    substeps: int = 10,
    gain_set: str = "paper",
    duration: float = 3.0,
    progress: Callable[[str], None] | None = None,
) -> list[CompensationRow]:
    """Every law of every paper case at ``rate_hz`` with ``delay_steps`` of delay, for each
    compensation, against the same law and case at 20 kHz without delay (the offline stand-in
    for the paper's continuous time)."""
    from suspension_sim.cases import PAPER_CASES, case_by_key

    cases = [case_by_key(k) for k in case_keys] if case_keys else list(PAPER_CASES)
    for v in variants:
        if v not in COMPENSATION_VARIANTS:
            raise ValueError(f"compensation must be one of {', '.join(COMPENSATION_VARIANTS)}, got {v!r}")
    check_run_memory(duration, REFERENCE_RATE_HZ, what="each 20 kHz reference")
    bump = CosineBump()
    if not duration > bump.start:
        # the figures are ratios to the reference, whose body acceleration is zero before the bump
        raise ValueError(f"duration must reach the bump (starts at {bump.start:g} s, ends at "
                         f"{bump.end:g} s), got {duration:g} s")
    rows = []
    total = sum(len(c.controllers) for c in cases) * (1 + len(variants))
    done = 0
    for case in cases:
        for name in case.controllers:
            done += 1
            if progress:
                progress(f"[{done}/{total}] {case.key}: {name} at {REFERENCE_RATE_HZ:g} Hz (reference)")
            reference = reference_metrics(case, name, gain_set=gain_set, duration=duration)
            for variant in variants:
                done += 1
                if progress:
                    progress(f"[{done}/{total}] {case.key}: {name} at {rate_hz:g} Hz, "
                             f"delay {delay_steps}, {variant}")
                m = compensated_run(name, case, variant, rate_hz=rate_hz, delay_steps=delay_steps,
                                    substeps=substeps, gain_set=gain_set, duration=duration).metrics
                rows.append(CompensationRow(
                    case.key, name, variant, bool(m.diverged),
                    float(m.rms_body_acceleration), float(m.peak_body_acceleration),
                    float(m.peak_suspension_travel),
                    float(m.rms_body_acceleration / reference.rms_body_acceleration - 1.0),
                    float(m.peak_body_acceleration / reference.peak_body_acceleration - 1.0),
                    float(reference.rms_body_acceleration), float(reference.peak_body_acceleration),
                ))
    return rows
