"""`rig campaign`: robustness campaigns (roads x plants x laws) on Dask distributed.

    rig campaign FILE --dry-run                  validate, print runs: N and chunks: M, run nothing
    rig campaign FILE --out DIR                  run on a LocalCluster here (workers = cores)
    rig campaign FILE --out DIR --workers 2
    rig campaign FILE --out DIR --scheduler tcp://host:8786   an existing cluster (dask scheduler/worker)
    rig campaign --summary DIR                   redraw DIR/summary.md from the finished chunks

The file is validated (every drawn road, plant and gain set built once) before any worker
starts. Each chunk's rows go to DIR/chunks/chunk-NNNNN.parquet as the chunk finishes; the same
command on the same DIR resumes and skips finished chunks. docs/campaigns.md has the format.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from suspension_rig.errors import RigError


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a whole number of worker processes, got {text!r}"
        ) from None
    if not 1 <= value <= 256:
        raise argparse.ArgumentTypeError(f"must be between 1 and 256, got {value}")
    return value


def _say(message: str) -> None:
    print(f"  {message}", file=sys.stderr, flush=True)


def cmd_campaign(args: argparse.Namespace) -> int:
    from suspension_sim.campaign_chunks import describe, plan_chunks
    from suspension_sim.campaign_file import CampaignError, load_campaign

    if args.summary:
        if args.file:
            raise RigError("give FILE or --summary DIR, not both")
        from suspension_sim.campaign_summary import write_summary

        try:
            print(f"wrote {write_summary(Path(args.summary))}")
        except CampaignError as exc:
            raise RigError(str(exc)) from None
        return 0
    if not args.file:
        raise RigError("a campaign FILE is needed (or --summary DIR)")
    if args.scheduler and args.workers:
        raise RigError("--workers is for the local cluster; an existing --scheduler has its own workers")
    try:
        campaign = load_campaign(args.file)
        chunks = plan_chunks(campaign)
    except CampaignError as exc:
        raise RigError(str(exc)) from None
    if args.dry_run:
        print("\n".join(describe(campaign, chunks)))
        return 0
    if not args.out:
        raise RigError("--out DIR is needed to run a campaign (or --dry-run)")
    from suspension_sim.campaign_runner import run_campaign
    from suspension_sim.campaign_summary import write_summary

    out = Path(args.out)
    print(f"campaign {campaign.name}: runs: {campaign.runs}, chunks: {len(chunks)} -> {out}", flush=True)
    try:
        stats = run_campaign(
            campaign, out, scheduler=args.scheduler, workers=args.workers, progress=_say, kernel=args.kernel
        )
    except CampaignError as exc:
        raise RigError(str(exc)) from None
    except KeyboardInterrupt:
        print(
            f"interrupted: the finished chunks are in {out / 'chunks'}; the same command resumes",
            file=sys.stderr,
        )
        return 130
    if stats.chunks_run:
        rate = stats.runs_run / stats.wall_s if stats.wall_s else float("nan")
        peak = max(stats.worker_peak_rss_mb.values(), default=float("nan"))
        print(
            f"ran {stats.runs_run} runs in {stats.chunks_run} chunks on {stats.workers} worker(s): "
            f"{stats.wall_s:.1f} s, {rate:.1f} runs/s; peak memory per worker {peak:.0f} MiB "
            f"(estimate per chunk {stats.chunk_memory_mb:.0f} MiB)"
        )
    else:
        print(f"nothing to run: all {stats.chunks} chunks are in {out / 'chunks'}")
    if not args.no_summary:
        print(f"wrote {write_summary(out)}")
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "campaign",
        help="robustness campaign: many roads x plants x laws on Dask, rows to Parquet, a summary",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", nargs="?", metavar="FILE", help="campaign YAML file (ros2_ws/campaigns/*.yaml)")
    p.add_argument(
        "--dry-run", action="store_true", help="validate and print the plan (runs, chunks); run nothing"
    )
    p.add_argument("--out", metavar="DIR", help="results directory (chunks/*.parquet, summary.md, PNGs)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="an existing Dask scheduler (tcp://host:8786); default: a LocalCluster on 127.0.0.1",
    )
    p.add_argument(
        "--workers",
        type=_workers,
        default=None,
        metavar="N",
        help=f"LocalCluster worker processes (default: the cores, {os.cpu_count()} here)",
    )
    p.add_argument(
        "--kernel",
        default="auto",
        choices=("auto", "numpy", "compiled"),
        help="batch kernels (auto: compiled where numba is installed; the same numbers)",
    )
    p.add_argument("--no-summary", action="store_true", help="write the chunks only")
    p.add_argument("--summary", metavar="DIR", help="only (re)write DIR/summary.md from DIR's chunks")
    p.set_defaults(func=cmd_campaign)
