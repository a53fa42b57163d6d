"""Benchmark of `rig campaign`: the same runs single-process and on Dask.

    .venv/bin/python benchmarks/bench_campaign.py                 # full size: 5 laws x 2000 draws
    .venv/bin/python benchmarks/bench_campaign.py --draws 80      # a reduced size (400 runs)

Runs: 5 laws x DRAWS draws on random ISO 8608 roads (A-E, 5-30 m/s) and plants, 3 s at 1 kHz with
10 substeps. Prints: the single-process wall time (every chunk one after the other in this
process, no Dask), then LocalCluster runs with 1 and 2 worker processes (wall time from submit to
the last chunk written, cluster start apart), runs/s, the Dask overhead (1 worker vs the single
process; target < 10 %), the 2-worker speed-up (target >= 1.8x) and the peak memory per worker
against the chunk estimate the chunk size is chosen from.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from suspension_sim.campaign_chunks import plan_chunks
from suspension_sim.campaign_file import parse_campaign
from suspension_sim.campaign_runner import local_cluster, run_campaign, run_local


def campaign_doc(draws: int, chunk_draws: int | None, duration: float) -> dict:
    doc = {
        "name": f"bench_{draws}",
        "seed": 12,
        "draws": draws,
        "timing": {"duration": duration, "rate_hz": 1000.0, "substeps": 10, "delay_steps": 1},
        "road": {
            "profile": "iso8608",
            "iso8608": {
                "road_class": {"choice": list("ABCDE")},
                "speed": {"uniform": [5.0, 30.0]},
                "seed": "draw",
            },
        },
        "plant": {"alpha_scale": {"uniform": [0.8, 1.2]}, "payload": {"uniform": [0.0, 60.0]}},
        "controller": {
            "law": {"grid": ["passive", "backstepping", "ii", "adaptive_ii", "adaptive_backstepping"]},
            "gain_set": "rig_1khz",
            "theta_hat_scale": {"uniform": [0.8, 1.2]},
        },
    }
    if chunk_draws:
        doc["chunk_draws"] = chunk_draws
    return doc


def on_cluster(campaign, workers: int, root: Path) -> tuple[float, float, dict]:
    from distributed import Client

    t0 = time.perf_counter()
    cluster = local_cluster(workers, local_directory=root / f"dask{workers}")
    client = Client(cluster)
    start = time.perf_counter() - t0
    try:
        stats = run_campaign(campaign, root / f"out{workers}", client=client)
    finally:
        client.close()
        cluster.close()
    return start, stats.wall_s, stats.worker_peak_rss_mb


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--draws", type=int, default=2000, help="draws per law (default 2000: 10 000 runs)")
    parser.add_argument(
        "--chunk-draws",
        type=int,
        default=None,
        help="draws per chunk (default: from the memory budget, at most 200)",
    )
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--skip-single", action="store_true", help="skip the single-process reference")
    args = parser.parse_args()
    campaign = parse_campaign(campaign_doc(args.draws, args.chunk_draws, args.duration), "bench")
    chunks = plan_chunks(campaign)
    print(
        f"campaign: {campaign.runs} runs (5 laws x {args.draws} draws, {args.duration:g} s at 1 kHz, "
        f"10 substeps, ISO 8608 roads), {len(chunks)} chunks of {len(chunks[0].run_ids)} runs; "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}"
    )
    single = None
    if not args.skip_single:
        t0 = time.perf_counter()
        run_local(campaign)
        single = time.perf_counter() - t0
        print(f"single process (no Dask): {single:.1f} s, {campaign.runs / single:.1f} runs/s")
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        root = Path(tmp)
        walls = {}
        for workers in (1, 2):
            start, wall, rss = on_cluster(campaign, workers, root)
            walls[workers] = wall
            peak = max(rss.values(), default=float("nan"))
            print(
                f"LocalCluster {workers} worker(s): {wall:.1f} s ({campaign.runs / wall:.1f} runs/s), "
                f"cluster start {start:.1f} s; peak memory per worker {peak:.0f} MiB"
            )
    from suspension_sim.campaign_chunks import chunk_memory_bytes

    estimate = max(chunk_memory_bytes(campaign, c) for c in chunks) / 2**20
    print(f"chunk memory estimate {estimate:.0f} MiB (budget {campaign.memory_per_chunk_mb:g} MiB per chunk)")
    if single is not None:
        overhead = walls[1] / single - 1.0
        print(
            f"Dask overhead (1 worker vs single process): {100 * overhead:+.1f} % (target < 10 %: "
            f"{'met' if overhead < 0.10 else 'not met'})"
        )
    speedup = walls[1] / walls[2]
    print(
        f"2 workers vs 1: {speedup:.2f}x (target >= 1.8x: {'met' if speedup >= 1.8 else 'not met'}); "
        f"load at the end {os.getloadavg()[0]:.2f}"
    )


if __name__ == "__main__":
    main()
