"""Running a campaign: chunks of batch members on Dask distributed, one Parquet file per chunk.

``run_members`` is the whole computation of a chunk and runs the same in any process: roads
sampled once per distinct road (``batch.sample_roads``), one ``simulate_batch`` call per law,
gain set and timing (the compiled kernels where numba is installed), and the members with delay
compensation through the scalar ``simulate`` (the compensator predicts one plant with the scalar
integrator; the batch has no compensation). ``run_campaign`` submits the chunks that are not on
disk yet to a ``LocalCluster`` (processes, 127.0.0.1) or an existing scheduler; the client
writes each chunk's rows as it arrives, to a temporary file renamed into place, so a chunk is
on disk whole or not at all and a restarted campaign skips it. A chunk whose worker died is
re-run by the scheduler; its rows are written once, under the chunk's name, whoever computed it.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Hashable, Sequence, TypedDict

import numpy as np

from suspension_sim.campaign_chunks import Chunk, chunk_memory_bytes, plan_chunks
from suspension_sim.campaign_file import Campaign, CampaignError, Member, PlainValue

if TYPE_CHECKING:
    import pyarrow as pa
    from distributed import Client, LocalCluster

    from quarter_car_plant.numeric_types import Flag, FloatArray, Real
    from quarter_car_plant.parameters import PlantParameters
    from road_profile.profiles import RoadProfile
    from suspension_sim.simulator import SimulationResult

Row = dict[str, PlainValue]
"""One run's row: every input (road, plant, law, timing) and the kept metrics, plain values."""


class ChunkResult(TypedDict):
    """What ``run_members`` returns from a worker: the rows and what the chunk cost there."""

    rows: list[Row]
    peak_rss_mb: float  # the worker process's peak resident memory [MB]
    wall_s: float  # the chunk's wall time on the worker [s]
    pid: int  # the worker process

MANIFEST = "campaign.json"
CHUNK_DIR = "chunks"


def _peak_rss_mb() -> float:
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return peak / 1024.0 if sys.platform != "darwin" else peak / 2**20


def _metric_rows(result: SimulationResult, refs: FloatArray, params: Sequence[PlantParameters],
                 metrics: Sequence[str]) -> list[Row]:
    """Each member's metrics with its own settling reference and limits (the batch's own
    ``metrics`` take one reference and the first plant's limits for all)."""
    from suspension_sim.metrics import compute_metrics

    out: list[Row] = [{} for _ in params]
    keys = [(float(refs[i]), p.spool_limit, p.travel_limit) for i, p in enumerate(params)]
    theta_true = np.array([p.theta for p in params])
    for key in dict.fromkeys(keys):
        sel = np.array([k == key for k in keys])
        m = compute_metrics(
            result.t,
            result.body_acceleration[sel],
            result.suspension_travel[sel],
            result.spool[sel],
            result.u_applied[sel],
            result.load_pressure[sel],
            theta_hat=result.theta_hat[sel],
            theta_true=theta_true[sel],
            spool_on_stop=result.spool_on_stop[sel],
            spool_limit=key[1],
            travel_limit=key[2],
            settle_reference=key[0],
            settle_fraction=result.settle_fraction,
        ).as_dict()
        for row_index, i in enumerate(np.flatnonzero(sel)):
            out[i] = {name: _plain(np.asarray(m[name]).reshape(-1)[row_index]) for name in metrics}
    return out


def _plain(value: Real | Flag) -> float | bool:
    """A metric value as a plain Python float or bool (numpy scalars included)."""
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    return float(value)


def _input_row(member: Member, road: RoadProfile, chunk: int, path: str) -> Row:
    import dataclasses

    row: Row = {
        "run_id": member.run_id,
        "cell": member.cell,
        "draw": member.draw,
        "chunk": chunk,
        "law": member.law,
        "gain_set": member.gain_set,
        "gains": json.dumps(dict(member.gains), sort_keys=True),
        "theta_hat_scale": float(member.theta_hat_scale),
        "road": member.road,
        "path": path,
    }
    if not dataclasses.is_dataclass(road):  # fields() would raise the same TypeError
        raise TypeError(f"road profile {road!r} is not a dataclass: its parameters cannot be recorded")
    for f in dataclasses.fields(road):  # every road parameter, defaults included: the run can be rebuilt
        row[f"road.{member.road}.{f.name}"] = getattr(road, f.name)
    for key, value in member.plant:
        row[f"plant.{key}"] = value
    row.update(member.timing)
    return row


def run_members(
    members: Sequence[Member], metrics: Sequence[str], chunk: int = -1, kernel: str = "auto"
) -> ChunkResult:
    """Simulate ``members`` in this process: ``{"rows": [...], "peak_rss_mb", "wall_s", "pid"}``,
    rows in the order of ``members``, each with every input and ``metrics``."""
    from quarter_car_plant.parameters import PlantParameters
    from road_profile.registry import make_profile
    from suspension_controllers.registry import CONTROLLERS, make_controller
    from suspension_sim.batch import sample_roads, simulate_batch
    from suspension_sim.simulator import simulate, with_overrides

    t0 = time.perf_counter()
    nominal = PlantParameters()
    roads_by_spec: dict[tuple[Hashable, ...], RoadProfile] = {}
    roads = []
    for m in members:
        spec = (m.road, m.road_params)
        if spec not in roads_by_spec:
            roads_by_spec[spec] = make_profile(m.road, **dict(m.road_params))
        roads.append(roads_by_spec[spec])
    rows: list[Row | None] = [None] * len(members)
    by_timing: dict[tuple[tuple[str, PlainValue], ...], list[int]] = {}
    for i, m in enumerate(members):
        by_timing.setdefault(m.timing, []).append(i)
    for timing, indices in by_timing.items():
        settings = with_overrides(None, dict(timing))
        if settings.compensation != "none":
            for i in indices:
                m = members[i]
                ctrl = make_controller(m.law, nominal, m.gain_set, **dict(m.gains))
                theta0 = m.theta_hat_scale * nominal.theta if CONTROLLERS[m.law].adaptive else None
                res = simulate(
                    ctrl,
                    roads[i],
                    m.plant_parameters(nominal),
                    settings=settings,
                    theta_hat0=theta0,
                    on_divergence="stop",
                )
                row = _input_row(m, roads[i], chunk, "scalar")
                row["diverged_at"] = float(res.diverged_at)
                row.update({name: _plain(res.metrics.as_dict()[name]) for name in metrics})
                rows[i] = row
            continue
        times = settings.sample_times()
        heights, rates, refs = sample_roads([roads[i] for i in indices], times)
        groups: dict[tuple[Hashable, ...], list[int]] = {}
        for pos, i in enumerate(indices):
            groups.setdefault(members[i].batch_key(), []).append(pos)
        for positions in groups.values():
            first = members[indices[positions[0]]]
            ctrl = make_controller(first.law, nominal, first.gain_set, **dict(first.gains))
            group = [members[indices[p]] for p in positions]
            params = [m.plant_parameters(nominal) for m in group]
            thetas: FloatArray | None = None
            if CONTROLLERS[first.law].adaptive:
                thetas = np.array([m.theta_hat_scale * nominal.theta for m in group])
            sel = np.asarray(positions)
            res = simulate_batch(
                ctrl,
                None,
                params,
                settings=settings,
                theta_hat0=thetas,
                kernel=kernel,
                road_samples=(heights[sel], rates[sel], refs[sel]),
            )
            values = _metric_rows(res, refs[sel], params, metrics)
            for k, (p, m) in enumerate(zip(positions, group)):
                row = _input_row(m, roads[indices[p]], chunk, "batch")
                row["diverged_at"] = float(np.asarray(res.diverged_at)[k])
                row.update(values[k])
                rows[indices[p]] = row
    done = [row for row in rows if row is not None]
    assert len(done) == len(rows), "every member has its row"
    return {
        "rows": done,
        "peak_rss_mb": _peak_rss_mb(),
        "wall_s": time.perf_counter() - t0,
        "pid": os.getpid(),
    }


# --- results on disk -----------------------------------------------------------------------


def chunk_path(out_dir: Path, index: int) -> Path:
    """The Parquet file of chunk ``index`` under ``out_dir``."""
    return Path(out_dir) / CHUNK_DIR / f"chunk-{index:05d}.parquet"


def _schema(campaign: Campaign) -> pa.Schema:
    import pyarrow as pa

    types = {"int": pa.int64(), "float": pa.float64(), "str": pa.string(), "bool": pa.bool_()}
    return pa.schema([(name, types[kind]) for name, kind in campaign.column_names().items()])


def write_chunk(campaign: Campaign, out_dir: Path, chunk: Chunk, rows: Sequence[Row]) -> Path:
    """The chunk's rows as one Parquet file, written whole (temporary file, then rename)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema(campaign)
    columns = {name: [row.get(name) for row in rows] for name in schema.names}
    for name, kind in campaign.column_names().items():
        if kind == "int":
            columns[name] = [None if v is None else int(v) for v in columns[name]]
        elif kind == "float":
            columns[name] = [None if v is None else float(v) for v in columns[name]]
        elif kind == "str":
            columns[name] = [None if v is None else str(v) for v in columns[name]]
    table = pa.table(columns, schema=schema)
    path = chunk_path(out_dir, chunk.index)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp, compression="zstd")
    os.replace(tmp, path)
    return path


def chunk_done(campaign: Campaign, out_dir: Path, chunk: Chunk) -> bool:
    """A chunk file with the chunk's runs, in this campaign's schema."""
    import pyarrow.parquet as pq

    path = chunk_path(out_dir, chunk.index)
    if not path.is_file():
        return False
    try:
        meta = pq.read_metadata(path)
        ids = pq.read_table(path, columns=["run_id"]).column("run_id").to_pylist()
    except Exception:  # a damaged file (e.g. the disk filled up): the chunk runs again
        return False
    return meta.schema.to_arrow_schema().equals(_schema(campaign)) and tuple(ids) == chunk.run_ids


def read_rows(out_dir: Path) -> pa.Table:
    """Every finished chunk as one pyarrow Table, ordered by run_id."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((Path(out_dir) / CHUNK_DIR).glob("chunk-*.parquet"))
    if not files:
        raise CampaignError(f"{out_dir}: no finished chunks in {CHUNK_DIR}/")
    table = pa.concat_tables([pq.read_table(f) for f in files])
    return table.sort_by("run_id")


def prepare_out_dir(campaign: Campaign, out_dir: Path, chunks: Sequence[Chunk]) -> None:
    """Create DIR with the campaign's manifest, or check that DIR holds this same campaign."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise CampaignError(f"--out {out_dir} exists and is not a directory")
    manifest = out_dir / MANIFEST
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError):
            raise CampaignError(f"{manifest}: unreadable manifest; use another --out") from None
        if old.get("digest") != campaign.digest():
            raise CampaignError(
                f"--out {out_dir} holds another campaign ({old.get('name')!r}, digest {old.get('digest')}); "
                "use another --out or remove it"
            )
        return
    if out_dir.is_dir() and any(out_dir.iterdir()):
        raise CampaignError(f"--out {out_dir} is not empty and holds no campaign; use another --out")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "campaign.yaml").write_text(
            campaign.path.read_text(encoding="utf-8") if campaign.path.is_file() else ""
        )
        manifest.write_text(
            json.dumps(
                {
                    "name": campaign.name,
                    "digest": campaign.digest(),
                    "file": str(campaign.path),
                    "runs": campaign.runs,
                    "chunks": len(chunks),
                },
                indent=2,
            )
            + "\n"
        )
    except OSError as exc:
        raise CampaignError(f"--out {out_dir}: cannot write ({exc.strerror or exc})") from None


# --- the Dask side -------------------------------------------------------------------------


@dataclass
class CampaignRun:
    """What a run of ``run_campaign`` did (figures for the terminal and the benchmark)."""

    chunks: int = 0
    chunks_run: int = 0
    chunks_skipped: int = 0
    runs: int = 0
    runs_run: int = 0
    wall_s: float = 0.0
    workers: int = 0
    dashboard: str | None = None
    worker_peak_rss_mb: dict[int, float] = field(default_factory=dict)
    chunk_memory_mb: float = 0.0
    compute_s: float = 0.0  # sum of the chunks' own wall times on the workers


def _dashboard_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


# A chunk is one long compiled batch call on the worker's one task thread; the worker's own
# threads take the GIL from it: its statistical profiler (a stack sample every 10 ms), its event
# loop's ticks and its memory monitor. What that cost and what these settings gave back:
# docs/campaigns.md, "Benchmark". The price: the dashboard's profile page stays empty, and a
# worker over its memory limit is noticed within 0.5 s instead of 0.1 s.
QUIET_WORKER_CONFIG: dict[str, str | bool] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "500ms",
}


def local_cluster(
    workers: int, memory_limit: str | float | None = "auto", local_directory: str | Path | None = None
) -> LocalCluster:
    """A LocalCluster of ``workers`` processes, one thread each, on 127.0.0.1 only;
    ``local_directory``: the workers' scratch space (default: dask's, under the temp dir)."""
    import dask
    from distributed import LocalCluster

    # the scheduler's scratch space follows dask's temporary-directory, the workers' this argument
    settings: dict[str, str | bool] = dict(QUIET_WORKER_CONFIG)
    if local_directory is not None:
        settings["temporary-directory"] = str(local_directory)
    with dask.config.set(settings):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0" if _dashboard_available() else None,
            worker_dashboard_address=None,
            memory_limit=memory_limit,
            silence_logs=40,
            local_directory=None if local_directory is None else str(local_directory),
        )


def run_campaign(
    campaign: Campaign,
    out_dir: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    client: Client | None = None,
    progress: Callable[[str], None] | None = None,
    on_chunk: Callable[[Chunk, ChunkResult], None] | None = None,
    kernel: str = "auto",
) -> CampaignRun:
    """Run the chunks of ``campaign`` not yet in ``out_dir``: on ``client`` if given, else on the
    scheduler at ``scheduler``, else on a new LocalCluster of ``workers`` processes (default: the
    cores). ``on_chunk(chunk, result)`` is called after each chunk is written."""
    say = progress or (lambda message: None)
    out_dir = Path(out_dir)
    chunks = plan_chunks(campaign)
    prepare_out_dir(campaign, out_dir, chunks)
    stats = CampaignRun(chunks=len(chunks), runs=campaign.runs)
    stats.chunk_memory_mb = max(chunk_memory_bytes(campaign, c) for c in chunks) / 2**20
    todo = [c for c in chunks if not chunk_done(campaign, out_dir, c)]
    stats.chunks_skipped = len(chunks) - len(todo)
    if stats.chunks_skipped:
        say(f"resuming: {stats.chunks_skipped} of {len(chunks)} chunks already in {out_dir / CHUNK_DIR}")
    if not todo:
        return stats
    t0 = time.perf_counter()
    own_cluster = None
    own_client = None
    scratch = None
    try:
        if client is None:
            from distributed import Client

            if scheduler is not None:
                try:
                    own_client = Client(scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise CampaignError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
            else:
                # the workers' scratch space lives as long as the cluster, then goes
                scratch = tempfile.TemporaryDirectory(prefix="rig-campaign-dask-")
                own_cluster = local_cluster(workers or os.cpu_count() or 1, local_directory=scratch.name)
                own_client = Client(own_cluster)
            client = own_client
        info = client.scheduler_info()
        stats.workers = len(info.get("workers", {}))
        stats.dashboard = client.dashboard_link if _dashboard_available() or scheduler else None
        say(
            f"scheduler: {getattr(client.scheduler, 'address', None)}, {stats.workers} worker(s); dashboard: "
            f"{stats.dashboard or 'not served (pip install bokeh for the Dask dashboard)'}"
        )
        _submit_and_write(campaign, out_dir, todo, client, stats, say, on_chunk, kernel, t0)
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
        if scratch is not None:
            scratch.cleanup()
    stats.wall_s = time.perf_counter() - t0
    return stats


def _submit_and_write(
    campaign: Campaign,
    out_dir: Path,
    todo: Sequence[Chunk],
    client: Client,
    stats: CampaignRun,
    say: Callable[[str], None],
    on_chunk: Callable[[Chunk, ChunkResult], None] | None,
    kernel: str,
    t0: float,
) -> None:
    from distributed import as_completed

    by_key = {}
    futures = []
    submission = uuid.uuid4().hex[:8]
    for chunk in todo:
        members = [campaign.members[i] for i in chunk.run_ids]
        # the key names the campaign, the chunk and this submission: an interrupted run cancels its
        # futures on the way out, and a resume in the same client under the same key got that
        # cancelled future back (FutureCancelledError, seen once in the resume test under CI)
        key = f"campaign-{campaign.digest()}-chunk-{chunk.index:05d}-{submission}"
        future = client.submit(
            run_members, members, campaign.metrics, chunk.index, kernel, key=key, pure=False, retries=1
        )
        by_key[future.key] = chunk
        futures.append(future)
    total_runs = sum(len(c.run_ids) for c in todo)
    try:
        for future in as_completed(futures):
            chunk = by_key[future.key]
            try:
                result = future.result()
            except Exception as exc:  # the worker's exception: the campaign stops, finished chunks stay
                raise CampaignError(
                    f"chunk {chunk.index} failed on its worker: {exc.__class__.__name__}: {exc}"
                ) from None
            write_chunk(campaign, out_dir, chunk, result["rows"])
            future.release()
            stats.chunks_run += 1
            stats.runs_run += len(chunk.run_ids)
            stats.compute_s += float(result["wall_s"])
            pid = int(result["pid"])
            stats.worker_peak_rss_mb[pid] = max(
                stats.worker_peak_rss_mb.get(pid, 0.0), float(result["peak_rss_mb"])
            )
            elapsed = time.perf_counter() - t0
            rate = stats.runs_run / elapsed if elapsed > 0 else math.nan
            left = (total_runs - stats.runs_run) / rate if rate > 0 else math.nan
            say(
                f"[{stats.chunks_run + stats.chunks_skipped}/{stats.chunks} chunks] "
                f"{stats.runs_run}/{total_runs} runs, {rate:.1f} runs/s, about {left:.0f} s left"
            )
            if on_chunk is not None:
                on_chunk(chunk, result)
    finally:
        for future in futures:
            if not future.done():
                future.cancel()


def run_local(campaign: Campaign, kernel: str = "auto") -> list[Row]:
    """Every chunk in this process, one after the other (no Dask): the reference rows."""
    rows: list[Row] = []
    for chunk in plan_chunks(campaign):
        members = [campaign.members[i] for i in chunk.run_ids]
        rows.extend(run_members(members, campaign.metrics, chunk.index, kernel)["rows"])
    return sorted(rows, key=_run_id)


def _run_id(row: Row) -> int:
    run_id = row["run_id"]
    assert isinstance(run_id, int), "run_id is an int (Member.run_id)"
    return run_id
