"""How a campaign's runs are cut into chunks of work, and the dry run's description of them.

The layout depends on the campaign file only (never on the workers), so a campaign resumes on
any cluster: chunks per timing in order of first appearance, each a block of draws x every cell
of that timing, sized by the file's ``chunk_draws`` or its memory budget.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Hashable, Mapping, Sequence

from suspension_sim.campaign_file import MAX_DRAWS_PER_CHUNK, Campaign, PlainValue, plain_float


@dataclass(frozen=True)
class Chunk:
    """A unit of work: members of one timing, a block of draws, every cell of that timing."""

    index: int
    run_ids: tuple[int, ...]
    draws: tuple[int, int]  # [first, last + 1)



def samples_per_run(timing: Mapping[str, PlainValue]) -> int:
    """Samples of one run of ``timing``: duration x rate_hz + 1."""
    return int(round(plain_float(timing["duration"]) * plain_float(timing["rate_hz"]))) + 1


def draws_per_chunk(campaign: Campaign, timing: Mapping[str, PlainValue], cells_in_group: int) -> int:
    """Draws per chunk: the file's ``chunk_draws``, else as many as the memory budget allows
    (a batch call of the draws of one cell at a time, ``simulator.run_memory_bytes``), at most
    ``MAX_DRAWS_PER_CHUNK``. The layout depends on the file only, never on the workers, so a
    campaign resumes on any cluster."""
    from suspension_sim.simulator import run_memory_bytes

    if campaign.chunk_draws is not None:
        return campaign.chunk_draws
    n = samples_per_run(timing)
    budget = campaign.memory_per_chunk_mb * 2**20
    road_bytes = 2 * 8 * n  # each distinct road's heights and rates, kept for the chunk
    best = 1
    for m in range(1, MAX_DRAWS_PER_CHUNK + 1):
        if run_memory_bytes(n, m) + road_bytes * m * cells_in_group <= budget:
            best = m
        else:
            break
    return best


def chunk_memory_bytes(campaign: Campaign, chunk: Chunk) -> float:
    """Estimated peak memory of one chunk on a worker (its largest batch call and its roads)."""
    from suspension_sim.simulator import run_memory_bytes

    members = [campaign.members[i] for i in chunk.run_ids]
    n = samples_per_run(members[0].timing_dict)
    groups: dict[tuple[Hashable, ...], int] = {}
    for m in members:
        groups[m.batch_key()] = groups.get(m.batch_key(), 0) + 1
    return run_memory_bytes(n, max(groups.values())) + 2 * 8 * n * len(members)


def plan_chunks(campaign: Campaign) -> list[Chunk]:
    """Chunks in a fixed order: per timing (in order of first appearance), blocks of draws x
    every cell of that timing. One chunk holds several batch calls (one per law and gain set)
    that share the sampled roads of its draws."""
    by_timing: dict[tuple[tuple[str, PlainValue], ...], list[int]] = {}
    for m in campaign.members:
        if m.draw == 0:
            by_timing.setdefault(m.timing, []).append(m.cell)
    chunks: list[Chunk] = []
    for timing, cells in by_timing.items():
        step = draws_per_chunk(campaign, dict(timing), len(cells))
        for lo in range(0, campaign.draws, step):
            hi = min(lo + step, campaign.draws)
            ids = tuple(c * campaign.draws + j for c in cells for j in range(lo, hi))
            chunks.append(Chunk(len(chunks), ids, (lo, hi)))
    return chunks


def describe(campaign: Campaign, chunks: Sequence[Chunk]) -> list[str]:
    """The dry run's lines: what would run, without running it."""
    lines = [f"campaign: {campaign.name} ({campaign.path})", f"seed: {campaign.seed}"]
    for s in campaign.grid_axes:
        lines.append(f"grid: {s.path} = {', '.join(map(str, s.values))}")
    for s in campaign.drawn:
        what = "seed per draw" if s.kind == "seed" else f"{s.kind} {list(s.values)}"
        lines.append(f"draw: {s.path} ~ {what}")
    lines.append(f"cells: {campaign.cells}")
    lines.append(f"draws: {campaign.draws}")
    lines.append(f"runs: {campaign.runs}")
    lines.append(f"chunks: {len(chunks)}")
    if chunks:
        peak = max(chunk_memory_bytes(campaign, c) for c in chunks)
        sizes = sorted({len(c.run_ids) for c in chunks})
        lines.append(f"runs per chunk: {', '.join(map(str, sizes))}")
        lines.append(
            f"memory per chunk: about {peak / 2**20:.0f} MiB (budget {campaign.memory_per_chunk_mb:g} MiB)"
        )
    scalar = sum(1 for m in campaign.members if m.timing_dict["compensation"] != "none")
    lines.append(f"batch runs: {campaign.runs - scalar}, scalar runs (delay compensation): {scalar}")
    lines.append(f"metrics: {', '.join(campaign.metrics)}")
    return lines
