"""``rig score``: a fixed, versioned benchmark that ranks control laws on the same cases.

Benchmark version 1 (``BENCHMARK_VERSION``; a change of any number below is a new version):

- ``paper_20khz``: the paper's five cases (``cases.PAPER_CASES``: the bump, plant alpha 1, 1.05,
  0.95; adaptive laws from thetahat(0) = 1.1 and 0.9 theta* in cases 4-5), every law on each,
  20 kHz, 1 substep, no delay, gain set ``paper``; one plant per run, each run a task on the
  same Dask cluster as the robustness set;
- ``paper_1khz_delay``: the same cases at 1 kHz, 20 substeps, one period of command delay (the
  rig's pipelined loop), gain set ``rig_1khz``;
- ``robustness``: ``ROBUSTNESS_DRAWS`` ISO 8608 roads (classes A-E, 5-30 m/s, a seeded phase
  draw) and plants (alpha +-20 %, payload 0-60 kg, tau +-10 %), adaptive laws from thetahat(0)
  within +-20 %, seed ``ROBUSTNESS_SEED``, 3 s at 1 kHz with one period of delay, ``rig_1khz``;
  on the campaign runner (``campaign_runner.run_campaign``), common random numbers: every law
  meets the same roads and plants.

Each run gives RMS and peak body acceleration, peak suspension travel and whether it passed the
8 cm limit, peak valve command (valve effort) and time on the spool stop, and whether it diverged.
The ranking (``rank``): fewer diverged runs first, then the lower mean over every case of RMS
body acceleration relative to the case's best law (a diverged case counts as infinite). Runs
beyond the 8 cm travel limit are a column beside it, not a rank key: ranked first, they would put
the locked piston (``passive``, 30 times the acceleration, never near the limit) above every law.
Runs are deterministic: the same laws, version and seeds give the same table on any machine
(up to the last bits where numba is or is not installed).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, Sequence, TypedDict

import numpy as np

from quarter_car_plant.parameters import PlantParameters
from suspension_controllers.registry import CONTROLLERS, controller_class, make_controller
from suspension_sim.cases import PAPER_CASES, PaperCase
from suspension_sim.simulator import SimulationSettings

if TYPE_CHECKING:
    from distributed import Client

BENCHMARK_VERSION = 1
ROBUSTNESS_SEED = 8608
ROBUSTNESS_DRAWS = 24
PAPER_TIMINGS: dict[str, dict[str, Any]] = {
    "paper_20khz": {"rate_hz": 20000.0, "substeps": 1, "delay_steps": 0, "gain_set": "paper"},
    "paper_1khz_delay": {"rate_hz": 1000.0, "substeps": 20, "delay_steps": 1, "gain_set": "rig_1khz"},
}
PARTS = (*PAPER_TIMINGS, "robustness")
DURATION = 3.0  # [s]
# per-run metrics of the score (campaign_file metric names) and their units
SCORE_METRICS = {
    "rms_body_acceleration": "m/s^2",
    "peak_body_acceleration": "m/s^2",
    "peak_suspension_travel": "m",
    "travel_exceeded": "bool",
    "peak_command": "V",
    "spool_saturation_time": "s",
    "diverged": "bool",
}


@dataclass(frozen=True)
class ScoreRow:
    """One law on one case of one part of the benchmark."""

    part: str
    case: str
    law: str
    runs: int
    rms_body_acceleration: float  # mean over the runs [m/s^2]
    peak_body_acceleration: float  # max over the runs [m/s^2]
    peak_suspension_travel: float  # max over the runs [m]
    travel_violations: int  # runs beyond the 8 cm travel limit
    peak_command: float  # max |u| over the runs [V]
    spool_saturation_time: float  # mean time on the spool stop [s]
    divergences: int  # runs that diverged


def robustness_campaign(laws: Sequence[str], draws: int = ROBUSTNESS_DRAWS) -> dict[str, Any]:
    """The robustness part as a campaign document (``campaign_file.parse_campaign``)."""
    return {
        "name": f"score_v{BENCHMARK_VERSION}_robustness",
        "description": f"rig score benchmark v{BENCHMARK_VERSION}: robustness set",
        "seed": ROBUSTNESS_SEED,
        "draws": int(draws),
        "chunk_draws": max(1, math.ceil(draws / 2)),
        "timing": {"duration": DURATION, "rate_hz": 1000.0, "substeps": 10, "delay_steps": 1},
        "road": {"profile": "iso8608", "iso8608": {
            "road_class": {"choice": ["A", "B", "C", "D", "E"]},
            "speed": {"uniform": [5.0, 30.0]},
            "seed": "draw",
        }},
        "plant": {
            "alpha_scale": {"uniform": [0.8, 1.2]},
            "payload": {"uniform": [0.0, 60.0]},
            "tau": {"uniform": [0.030, 0.0367]},
        },
        "controller": {"law": {"grid": list(laws)}, "gain_set": "rig_1khz",
                       "theta_hat_scale": {"uniform": [0.8, 1.2]}},
        "metrics": list(SCORE_METRICS),
    }


def _row(part: str, case: str, law: str, metrics: dict[str, np.ndarray]) -> ScoreRow:
    def finite_max(values: np.ndarray) -> float:
        finite = values[np.isfinite(values)]
        return float(finite.max()) if finite.size else math.nan

    def finite_mean(values: np.ndarray) -> float:
        finite = values[np.isfinite(values)]
        return float(finite.mean()) if finite.size else math.nan

    diverged = np.asarray(metrics["diverged"], dtype=bool)
    return ScoreRow(
        part=part,
        case=case,
        law=law,
        runs=int(diverged.size),
        rms_body_acceleration=finite_mean(np.asarray(metrics["rms_body_acceleration"], dtype=float)),
        peak_body_acceleration=finite_max(np.asarray(metrics["peak_body_acceleration"], dtype=float)),
        peak_suspension_travel=finite_max(np.asarray(metrics["peak_suspension_travel"], dtype=float)),
        travel_violations=int(np.sum(np.asarray(metrics["travel_exceeded"], dtype=bool))),
        peak_command=finite_max(np.asarray(metrics["peak_command"], dtype=float)),
        spool_saturation_time=finite_mean(np.asarray(metrics["spool_saturation_time"], dtype=float)),
        divergences=int(np.sum(diverged)),
    )


class ScoreIdentity(TypedDict):
    """What a score was computed with; two scores with equal identities compare."""

    benchmark_version: int
    robustness_seed: int
    robustness_draws: int
    paper_cases: list[str]
    parts: list[str]
    standard: bool  # the full benchmark (every case, the standard draws)


def paper_case_row(law: str, case_key: str, part: str) -> ScoreRow:
    """One law on one paper case with the timing of ``part`` (``PAPER_TIMINGS``): one plant, the
    law's compiled step where it has one (the same commands as its Python code, bit for bit)."""
    from road_profile.profiles import CosineBump
    from suspension_sim.cases import case_by_key
    from suspension_sim.simulator import simulate

    timing = dict(PAPER_TIMINGS[part])
    gain_set = timing.pop("gain_set")
    case = case_by_key(case_key)
    nominal = PlantParameters()
    result = simulate(make_controller(law, nominal, gain_set), CosineBump(), nominal,
                      settings=SimulationSettings(duration=DURATION, law_kernel="auto", **timing),
                      plant_alpha_scale=case.plant_alpha_scale, theta_hat0=case.theta_hat0(law, nominal),
                      on_divergence="stop")
    metrics = result.metrics
    values = {name: np.atleast_1d(np.asarray(getattr(metrics, name))) for name in SCORE_METRICS}
    return _row(part, case.key, law, values)


def score_paper_cases(
    laws: Sequence[str],
    parts: Sequence[str],
    client: Client,
    cases: Sequence[PaperCase] = PAPER_CASES,
    progress: Callable[[str], None] | None = None,
) -> list[ScoreRow]:
    """Every law on every paper case at the timings of ``parts``, one run per task on ``client``
    (a Dask client), in a fixed order whatever order they finish in."""
    from distributed import as_completed

    jobs = [(law, case.key, part) for part in parts for law in laws for case in cases]
    futures = {client.submit(paper_case_row, *job, pure=False): i for i, job in enumerate(jobs)}
    rows: list[ScoreRow | None] = [None] * len(jobs)
    for done, future in enumerate(as_completed(list(futures)), 1):
        row = future.result()
        rows[futures[future]] = row
        if progress:
            progress(f"[{done}/{len(jobs)} paper runs] {row.part} {row.case} {row.law}: RMS accel "
                     f"{row.rms_body_acceleration:.3g} m/s^2{', DIVERGED' if row.divergences else ''}")
    return [r for r in rows if r is not None]


def score_robustness(
    laws: Sequence[str],
    out_dir: Path,
    client: Client,
    *,
    draws: int = ROBUSTNESS_DRAWS,
    progress: Callable[[str], None] | None = None,
) -> list[ScoreRow]:
    """The robustness set on the campaign runner (``--scheduler`` scales it out); its rows are
    kept as a campaign in ``out_dir`` (resumable)."""
    from suspension_sim.campaign_file import parse_campaign
    from suspension_sim.campaign_runner import read_rows, run_campaign

    campaign = parse_campaign(robustness_campaign(laws, draws), source="rig score robustness set")
    run_campaign(campaign, out_dir, client=client, progress=progress)
    table = read_rows(out_dir)
    rows = table.to_pylist() if hasattr(table, "to_pylist") else list(table)
    out: list[ScoreRow] = []
    for law in laws:
        mine = [r for r in rows if r["law"] == law]
        values = {name: np.array([r[name] for r in mine]) for name in SCORE_METRICS}
        out.append(_row("robustness", f"iso8608 x{draws}", law, values))
    return out


@dataclass(frozen=True)
class Ranking:
    """A law's aggregate over every case of the benchmark."""

    rank: int
    law: str
    origin: str
    relative_rms_acceleration: float  # mean over cases of RMS accel / the case's best law's [1]
    rms_body_acceleration: float  # mean over cases [m/s^2]
    peak_body_acceleration: float  # max [m/s^2]
    peak_suspension_travel: float  # max [m]
    travel_violations: int
    peak_command: float  # max [V]
    divergences: int


def rank(rows: Sequence[ScoreRow]) -> list[Ranking]:
    """Laws ordered by diverged runs, then relative RMS acceleration (module doc)."""
    best: dict[tuple[str, str], float] = {}
    for r in rows:
        if math.isfinite(r.rms_body_acceleration) and r.divergences == 0:
            key = (r.part, r.case)
            best[key] = min(best.get(key, math.inf), r.rms_body_acceleration)
    laws = list(dict.fromkeys(r.law for r in rows))
    sources = CONTROLLERS.sources()
    aggregates: list[dict[str, Any]] = []
    for law in laws:
        mine = [r for r in rows if r.law == law]
        rel = [r.rms_body_acceleration / best[(r.part, r.case)] if r.divergences == 0
               and (r.part, r.case) in best and math.isfinite(r.rms_body_acceleration) else math.inf
               for r in mine]
        aggregates.append(dict(
            law=law,
            origin=sources[law].origin if law in sources else "?",
            relative_rms_acceleration=float(np.mean(rel)),
            rms_body_acceleration=float(np.nanmean([r.rms_body_acceleration for r in mine])),
            peak_body_acceleration=float(np.nanmax([r.peak_body_acceleration for r in mine])),
            peak_suspension_travel=float(np.nanmax([r.peak_suspension_travel for r in mine])),
            travel_violations=sum(r.travel_violations for r in mine),
            peak_command=float(np.nanmax([r.peak_command for r in mine])),
            divergences=sum(r.divergences for r in mine),
        ))
    aggregates.sort(key=lambda a: (a["divergences"], a["relative_rms_acceleration"], a["law"]))
    return [Ranking(rank=i + 1, **a) for i, a in enumerate(aggregates)]


@contextlib.contextmanager
def _dask_client(scheduler: str | None, workers: int | None,
                 progress: Callable[[str], None] | None) -> Iterator[Client]:
    """A client of the scheduler at ``scheduler``, else of a new LocalCluster of ``workers``
    processes (default: the cores), closed afterwards."""
    import os
    import tempfile

    from distributed import Client

    from suspension_sim.campaign_file import CampaignError
    from suspension_sim.campaign_runner import local_cluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise CampaignError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            yield client
        finally:
            client.close()
        return
    with tempfile.TemporaryDirectory(prefix="rig-score-dask-") as scratch:
        cluster = local_cluster(workers or os.cpu_count() or 1, local_directory=scratch)
        try:
            client = Client(cluster)
            if progress:
                progress(f"LocalCluster of {len(cluster.workers)} worker(s)")
            try:
                yield client
            finally:
                client.close()
        finally:
            cluster.close()


@dataclass
class ScoreReport:
    """A ``rig score`` result: the rows per law and part, the ranking and what was run."""

    laws: list[str]
    rows: list[ScoreRow]
    ranking: list[Ranking]
    draws: int
    cases: list[str]
    parts: list[str]
    wall_s: float
    standard: bool  # the full benchmark (every case, the standard draws)

    def identity(self) -> ScoreIdentity:
        """What the score was computed with (version, seed, draws, cases): equal identities compare."""
        return {
            "benchmark_version": BENCHMARK_VERSION,
            "robustness_seed": ROBUSTNESS_SEED,
            "robustness_draws": self.draws,
            "paper_cases": self.cases,
            "parts": self.parts,
            "standard": self.standard,
        }


def run_score(
    laws: Sequence[str],
    out_dir: Path,
    *,
    cases: Sequence[PaperCase] = PAPER_CASES,
    draws: int = ROBUSTNESS_DRAWS,
    parts: Sequence[str] = PARTS,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> ScoreReport:
    """The benchmark for ``laws`` (each checked against the registry first); fewer ``cases``,
    ``parts`` or other ``draws`` make a partial score (``ScoreReport.standard`` False)."""
    for law in laws:
        controller_class(law)  # ValueError naming the unknown law (or the plugin that failed)
    unknown = sorted(set(parts) - set(PARTS))
    if unknown or not parts:
        raise ValueError(f"unknown score part(s) {', '.join(unknown) or '(none given)'}; "
                         f"parts: {', '.join(PARTS)}")
    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise ValueError(f"draws must be a whole number >= 1, got {draws!r}")
    t0 = time.perf_counter()
    rows: list[ScoreRow] = []
    with _dask_client(scheduler, workers, progress) as client:
        paper_parts = [p for p in PAPER_TIMINGS if p in parts]
        if paper_parts:
            rows.extend(score_paper_cases(laws, paper_parts, client, cases, progress))
        if "robustness" in parts:
            rows.extend(score_robustness(laws, Path(out_dir) / "robustness_campaign", client, draws=draws,
                                         progress=progress))
    standard = (draws == ROBUSTNESS_DRAWS and [c.key for c in cases] == [c.key for c in PAPER_CASES]
                and list(parts) == list(PARTS))
    return ScoreReport(list(laws), rows, rank(rows), draws, [c.key for c in cases],
                       [p for p in PARTS if p in parts], time.perf_counter() - t0, standard)


def rows_as_dicts(rows: Sequence[ScoreRow] | Sequence[Ranking]) -> list[dict[str, object]]:
    """The rows as plain dictionaries (the JSON report)."""
    return [dataclasses.asdict(r) for r in rows]
