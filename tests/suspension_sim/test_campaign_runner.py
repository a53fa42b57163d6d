"""Campaigns on a real distributed.LocalCluster (worker processes on 127.0.0.1): the rows equal
the single-process batch, a killed worker loses and duplicates no row, an interrupted campaign
resumes skipping its finished chunks."""

from __future__ import annotations

import math
import os
import signal
from pathlib import Path

import numpy as np
import psutil
import pytest
import yaml

from quarter_car_plant.parameters import PlantParameters
from road_profile.registry import make_profile
from suspension_controllers.registry import make_controller
from suspension_rig import cli
from suspension_sim.batch import simulate_batch
from suspension_sim.campaign_chunks import plan_chunks
from suspension_sim.campaign_file import load_campaign, parse_campaign
from suspension_sim.campaign_runner import (
    QUIET_WORKER_CONFIG,
    chunk_path,
    local_cluster,
    read_rows,
    run_campaign,
    run_local,
)

REPO = Path(__file__).resolve().parents[2]
TINY = REPO / "ros2_ws" / "campaigns" / "ci_tiny.yaml"
KERNEL = "numpy"


@pytest.fixture
def client(tmp_path):
    """A LocalCluster of two worker processes for one test (the leak guard of conftest.py checks
    after every test that nothing it started is left)."""
    from multiprocessing import resource_tracker

    from distributed import Client

    cluster = local_cluster(2, memory_limit="1GiB", local_directory=tmp_path / "dask")
    c = Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()
        # spawn-started workers need multiprocessing's resource tracker; it would outlive the test
        resource_tracker._resource_tracker._stop()
        workers = [
            p for p in psutil.Process().children(recursive=True) if "distributed" in " ".join(p.cmdline())
        ]
        assert not workers, f"worker processes left after the cluster closed: {workers}"


def _rows_by_id(table):
    cols = {n: table.column(n).to_pylist() for n in table.column_names}
    return {rid: {n: cols[n][i] for n in cols} for i, rid in enumerate(cols["run_id"])}


def _same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _worker_settings():
    import dask

    return {key: dask.config.get(key) for key in QUIET_WORKER_CONFIG}


def test_the_workers_run_without_the_profiler_and_fast_ticks(client):
    # the worker processes themselves, asked over the cluster: the settings must reach them
    # (their profiler and ticks took 25 % of a chunk's time on 2 cores)
    answers = client.run(_worker_settings)
    assert len(answers) == 2
    for settings in answers.values():
        assert settings == QUIET_WORKER_CONFIG
        assert settings["distributed.worker.profile.enabled"] is False


def test_rows_equal_the_single_process_batch(client, tmp_path):
    # the cluster: worker processes (not threads), everything on the loopback
    info = client.scheduler_info()
    assert client.scheduler.address.startswith("tcp://127.0.0.1:")
    assert len(info["workers"]) == 2
    pids = client.run(os.getpid)
    assert os.getpid() not in pids.values() and len(set(pids.values())) == 2  # processes, not threads
    for address, worker in info["workers"].items():
        assert address.startswith("tcp://127.0.0.1:") and worker["nthreads"] == 1
    for pid in pids.values():  # nothing of a worker listens beyond the loopback
        for conn in psutil.Process(pid).net_connections(kind="inet"):
            if conn.status == psutil.CONN_LISTEN:
                assert conn.laddr.ip == "127.0.0.1", conn
    campaign = load_campaign(TINY)
    stats = run_campaign(campaign, tmp_path / "out", client=client)
    assert stats.chunks_run == len(plan_chunks(campaign)) and stats.chunks_skipped == 0
    rows = _rows_by_id(read_rows(tmp_path / "out"))
    assert sorted(rows) == list(range(campaign.runs))
    # the reference: one simulate_batch per law over all its members, in this process
    nominal = PlantParameters()
    for law in campaign.laws():
        members = [m for m in campaign.members if m.law == law]
        roads = [make_profile(m.road, **dict(m.road_params)) for m in members]
        theta0 = None
        if not math.isnan(members[0].theta_hat_scale):
            theta0 = np.array([m.theta_hat_scale * nominal.theta for m in members])
        ref = simulate_batch(
            make_controller(law, nominal, "rig_1khz"),
            roads,
            [m.plant_parameters() for m in members],
            theta_hat0=theta0,
            **members[0].timing_dict,
        )
        for i, m in enumerate(members):
            expected = ref.member(i).metrics.as_dict()
            for name in campaign.metrics:
                assert _same(rows[m.run_id][name], expected[name]), (law, m.run_id, name)
    assert (tmp_path / "out" / "campaign.json").is_file()


def _many_chunks(draws: int = 6) -> dict:
    """Six chunks of two short runs: enough for a kill while chunks are still to run."""
    doc = yaml.safe_load(TINY.read_text())
    doc["draws"] = draws
    doc["chunk_draws"] = 1
    doc["timing"]["duration"] = 0.2
    doc["controller"]["law"] = {"grid": ["backstepping", "adaptive_ii"]}
    return doc


@pytest.fixture(scope="module")
def many_chunks():
    campaign = parse_campaign(_many_chunks())
    # the numpy kernels: these tests are about rows, not kernels, and workers start faster
    return campaign, {r["run_id"]: r for r in run_local(campaign, kernel=KERNEL)}


def test_a_killed_worker_loses_and_duplicates_no_row(client, tmp_path, many_chunks):
    campaign, reference = many_chunks
    killed = []

    def kill_one(chunk, result):
        if not killed:
            pids = client.run(os.getpid)
            victim = next(pid for pid in pids.values())
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)

    stats = run_campaign(campaign, tmp_path / "out", client=client, on_chunk=kill_one, kernel=KERNEL)
    assert killed and stats.chunks_run == len(plan_chunks(campaign))
    table = read_rows(tmp_path / "out")
    ids = table.column("run_id").to_pylist()
    assert ids == list(range(campaign.runs))  # every run, once
    rows = _rows_by_id(table)
    for rid, expected in reference.items():
        for name, value in expected.items():
            if name != "chunk":
                assert _same(rows[rid][name], value), (rid, name)
    assert killed[0] not in client.run(os.getpid).values()  # the worker really died


def test_an_interrupted_campaign_resumes_and_skips_finished_chunks(client, tmp_path, many_chunks):
    campaign, reference = many_chunks
    out = tmp_path / "out"

    def interrupt(chunk, result):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, out, client=client, on_chunk=interrupt, kernel=KERNEL)
    finished = sorted(p.name for p in (out / "chunks").glob("chunk-*.parquet"))
    assert len(finished) == 1
    stamp = {name: (out / "chunks" / name).stat().st_mtime_ns for name in finished}
    stats = run_campaign(campaign, out, client=client, kernel=KERNEL)
    assert stats.chunks_skipped == 1 and stats.chunks_run == len(plan_chunks(campaign)) - 1
    for name, ns in stamp.items():
        assert (out / "chunks" / name).stat().st_mtime_ns == ns  # not run again
    table = read_rows(out)
    assert table.column("run_id").to_pylist() == list(range(campaign.runs))
    rows = _rows_by_id(table)
    assert all(
        _same(rows[r]["rms_body_acceleration"], reference[r]["rms_body_acceleration"]) for r in reference
    )
    # a third run has nothing left to do
    assert run_campaign(campaign, out, client=client).chunks_run == 0
    assert not list((out / "chunks").glob(".*tmp"))
    assert chunk_path(out, 0).is_file()


def test_the_command_runs_a_campaign_and_writes_its_summary(tmp_path, capsys):
    from multiprocessing import resource_tracker

    out = tmp_path / "out"
    assert cli.main(["campaign", str(TINY), "--out", str(out), "--workers", "1", "--kernel", "numpy"]) == 0
    printed = capsys.readouterr()
    assert "runs: 24, chunks: 3" in printed.out and "dashboard" in printed.err
    summary = (out / "summary.md").read_text()
    for law in ("passive", "backstepping", "ii", "adaptive_ii"):
        assert f"| {law} |" in summary
    assert "./rig simulate --controller" in summary
    assert (out / "distributions.png").stat().st_size > 0 and (out / "cdf.png").stat().st_size > 0
    # the same command again resumes: nothing to run
    assert cli.main(["campaign", str(TINY), "--out", str(out), "--workers", "1", "--kernel", "numpy"]) == 0
    assert "nothing to run" in capsys.readouterr().out
    resource_tracker._resource_tracker._stop()
