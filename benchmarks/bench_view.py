"""Benchmark of the Foxglove live view: does a connected viewer slow the rig?

Longer than 600 lines on purpose: one script run by path, its conditions, toggle and intervals in
one place.

    .venv/bin/python benchmarks/bench_view.py                 # about 15 minutes
    .venv/bin/python benchmarks/bench_view.py --quick         # smoke run, nothing written
    .venv/bin/python benchmarks/bench_view.py --no-diagnose   # only the target's conditions

The viewer is a process of its own (benchmarks/viewer_process.py, with the tests' protocol client
tests/helpers/foxglove_client.py), as a Foxglove app would be: it subscribes to every topic the
layout plots and keeps every frame. In one run, interleaved (the conditions' order rotates every
repeat, so a slow phase of a shared machine hits each of them):
1. lockstep: paper_case1_nominal at 1 kHz (``--lockstep-seconds`` of sim time, substeps 10,
   rig_1khz gains) without the view, and with ``view_node`` and the viewer at the default
   decimation (100 messages per sim second for the loop's topics, 20 for the status topics) or
   ``--max-rate-hz``. Figure: the plant's own steps per second (its summary line, stepping only):
   the median over ``--repeats`` per condition and the median of the paired ratios (with /
   without of the same repeat). With ``--diagnose`` (default) three more conditions say where a
   view's cost goes: the view node without a viewer, the view node at the default scheduler
   (``sched_idle:=false``), and a view on a grid the publishers' sampling cannot serve (99.9 Hz
   for every topic: the view reads the loop's topics themselves and the publishers send
   /plant/timing and /controller/status every step for it, as for a view that sampled nothing).
2. toggle (the figure the target is judged on): one lockstep run of ``--toggle-seconds`` (200)
   with the view node throughout and the viewer connected for ``--toggle-period`` (2 s) and away
   as long, again and again: the plant's rate in the windows between its progress records (0.1 s
   of sim time, on the plant's own clock), each connected block against the blocks beside it,
   the median and its 95 % bootstrap interval over the blocks. Separate runs of one condition
   differ by up to 2x here (start-up, where the scheduler puts the processes); within one run
   they are gone. With ``--diagnose`` a second toggle run has the view node at the default
   scheduler. 0 skips it.
3. realtime: realtime_1khz_demo for ``--realtime-seconds`` without and with a connected viewer:
   the late share (late commands / steps) and command latency p99 from the plant's summary
   (target: unchanged); then one run of ``--realtime-toggle-seconds`` (120) with the viewer
   coming and going as in 2., the late share of the connected and the away windows (the plant's
   progress records count late commands). Both with the launcher's ``realtime`` process tuning
   (``--realtime-tuning``), as the main job's realtime section runs. The deadline trip and the
   late-share verdict are disabled (1.0) so a late run is measured to its end.
Every condition waits ``plant_node.startup_settle`` = 2 s before step 0 (the viewer subscribes
meanwhile), so the start costs the same. Per run it also reads each node's CPU seconds from /proc
(the whole process life: startup included) and the viewer's message counts (it must receive
something, or the "with" run measured nothing). The load average and the steal share of the
machine over the run are printed and written beside the figures (``--out``: JSON and Markdown).
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import random
import re
import shlex
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
REPO = Path(__file__).resolve().parents[1]
VIEWER = Path(__file__).resolve().parent / "viewer_process.py"
UNSAMPLED_RATE_HZ = 99.9  # [Hz] a grid of 10.01 ms cells: not on the publishers' 10 ms sampling grid
DEFAULT_OUT = REPO / "docs" / "results" / "bench_view"
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
BOOTSTRAP = 2000  # resamples of the blocks for the toggle's 95 % interval (seeded: reproducible)

# condition -> (view node?, viewer?, view_node parameters beside the port), in run order
Condition = tuple[bool, bool, dict[str, Any]]
LOCKSTEP: dict[str, Condition] = {"without": (False, False, {}), "with": (True, True, {})}
DIAGNOSE: dict[str, Condition] = {
    "node only": (True, False, {}),
    "with, view at the default scheduler": (True, True, {"sched_idle": False}),
    "with, every topic off the sampling grid": (True, True, {"max_rate_hz": UNSAMPLED_RATE_HZ,
                                                             "status_rate_hz": UNSAMPLED_RATE_HZ}),
}
REALTIME: dict[str, Condition] = {"without": (False, False, {}), "with": (True, True, {})}
# toggle runs: name -> view_node parameters (the first is the figure the target is judged on)
TOGGLES: dict[str, dict[str, Any]] = {"defaults": {}, "view at the default scheduler": {"sched_idle": False}}


class Viewer:
    """The viewer process (viewer_process.py): ``connect(port)`` before or while a rig runs,
    ``wait()`` until subscribed, ``disconnect()`` -> messages received per topic."""

    def __init__(self) -> None:
        self.process = subprocess.Popen([sys.executable, str(VIEWER)], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, text=True)
        self.cpu_seconds: float | None = None

    def _ask(self, command: str) -> str:
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(command + "\n")
        self.process.stdin.flush()
        return self.process.stdout.readline().strip()

    def connect(self, port: int) -> None:
        self._ask(f"c {port}")

    def wait(self) -> bool:
        return self._ask("w") == "subscribed"

    def disconnect(self) -> dict[str, int]:
        answer = self._ask("d")
        return json.loads(answer.split(" ", 1)[1]) if answer.startswith("closed ") else {}

    def close(self) -> None:
        answer = self._ask("q")
        self.cpu_seconds = float(answer.split()[1]) if answer.startswith("cpu ") else None
        self.process.wait(timeout=30)


def _portable_path(path: Path) -> str:
    """A path inside the repository as written from its root, so a committed report names no machine."""
    try:
        return str(path.resolve().relative_to(REPO))
    except ValueError:
        return str(path)


def progress(message: str) -> None:
    print(f"  {message}", file=sys.stderr, flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def cpu_ticks() -> tuple[int, int]:
    """(steal, total) jiffies of the machine so far (/proc/stat)."""
    fields = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    return fields[7], sum(fields[:8])


class NodeCpu:
    """CPU seconds per node of this process's children (the launcher's nodes), sampled from /proc
    every 0.1 s while a run goes: the last reading before a node exits is its total, within 0.1 s."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def __enter__(self) -> NodeCpu:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _sample(self) -> None:
        me = os.getpid()
        while not self._stop.wait(0.1):
            for entry in Path("/proc").iterdir():
                if not entry.name.isdigit():
                    continue
                try:
                    stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                    if int(stat[1]) != me:
                        continue
                    argv = (entry / "cmdline").read_text().split("\0")
                except (OSError, IndexError, ValueError):
                    continue  # gone meanwhile
                if len(argv) < 3 or argv[1] != "-m":
                    continue
                name = argv[2].rsplit(".", 1)[-1]  # quarter_car_plant.plant_node -> plant_node
                used = (int(stat[11]) + int(stat[12])) / CLOCK_TICKS
                self.seconds[name] = max(self.seconds.get(name, 0.0), used)


def run(scenario: Any, condition: Condition, max_rate_hz: float | None, viewer: Viewer,
        tuning: str | None = None) -> dict[str, Any]:
    from suspension_rig.launcher import GraphRunError, run_scenario

    with_node, with_client, extra = condition
    port = free_port()
    settings: dict[str, Any] | None = None
    if with_node:
        settings = {"port": port, **extra}
        if max_rate_hz is not None:
            settings["max_rate_hz"] = max_rate_hz
    log_dir = Path(tempfile.mkdtemp(prefix="bench-view-"))
    error = ""
    received: dict[str, int] = {}
    with NodeCpu() as cpu:
        if with_client:
            viewer.connect(port)  # it tries until the view node listens
        try:
            result = run_scenario(scenario, domain_id="auto", log_dir=log_dir, view=settings,
                                  process_tuning=tuning)
        except GraphRunError as exc:
            result, error = exc.result, str(exc).splitlines()[0]
        finally:
            if with_client:
                time.sleep(0.3)
                received = viewer.disconnect()
    s = result.summary
    steps = s.get("step") or 0
    return {"view_node": with_node, "client": with_client, "view_parameters": settings,
            "steps_per_second": s.get("steps_per_second"), "steps": steps,
            "late_commands": s.get("late_commands"),
            "late_share": (s.get("late_commands") or 0) / steps if steps else None,
            "latency_p99": s.get("command_latency_p99"),
            "cpu_seconds": {k: round(v, 2) for k, v in sorted(cpu.seconds.items()) if k != "domain_probe"},
            "received": received, "error": error, "domain_id": result.domain_id}


PROGRESS_LINE = re.compile(r"plant_node: t = ([0-9.]+) /")
TOGGLE_SETTLE = 0.3  # [s] windows starting this soon after a viewer came or went are left out


def plant_clock_marks(log_dir: Path, arrivals: list[tuple[float, float]]) -> list[tuple[float, float, int]]:
    """(wall, sim t, late commands so far) of the plant's progress records on its own clock, not
    when the launcher read them (it polls the log, so arrival times bunch). The plant's
    ``wall_time`` counts from its own start on CLOCK_MONOTONIC, the clock of ``time.monotonic``
    here: the start is placed where every record arrives at or after it was written (the smallest
    arrival - wall_time)."""
    logs = sorted(log_dir.rglob("plant_node.log"))
    if not logs:
        return [(wall, t, 0) for wall, t in arrivals]
    written: list[tuple[float, float, int]] = []
    for line in logs[0].read_text(errors="replace").splitlines():
        if line.startswith("RIG progress "):
            try:
                record = json.loads(line[len("RIG progress "):])
                written.append((float(record["wall_time"]), float(record["t"]), int(record["late_commands"])))
            except (ValueError, KeyError):
                continue
    by_t = {round(t, 6): wall for wall, t, _late in written}
    offsets = [arrived - by_t[round(t, 6)] for arrived, t in arrivals if round(t, 6) in by_t]
    if not offsets:
        return [(wall, t, 0) for wall, t in arrivals]
    start = min(offsets)
    return [(start + wall, t, late) for wall, t, late in written]


def late_share_difference_interval(blocks: list[tuple[bool, list[int]]]) -> list[float] | None:
    """95 % bootstrap interval of (late share connected - late share away), resampling whole blocks
    (late commands come in bursts, so single steps are not independent): blocks are
    (connected, [late commands, steps])."""
    on = [c for connected, c in blocks if connected and c[1]]
    off = [c for connected, c in blocks if not connected and c[1]]
    if len(on) < 2 or len(off) < 2:
        return None

    def share(sample: list[list[int]]) -> float:
        return sum(late for late, _ in sample) / sum(steps for _, steps in sample)

    rng = random.Random(17)
    differences = sorted(share(rng.choices(on, k=len(on))) - share(rng.choices(off, k=len(off)))
                         for _ in range(BOOTSTRAP))
    return [differences[int(0.025 * BOOTSTRAP)], differences[int(0.975 * BOOTSTRAP) - 1]]


def toggle_run(scenario: Any, period: float, max_rate_hz: float | None, viewer: Viewer,
               extra: dict[str, Any] | None = None,
               tuning: str | dict[str, str] | None = None) -> dict[str, Any]:
    """One lockstep run with the view node throughout and a viewer that connects for ``period``
    wall seconds, then stays away for as long, and so on: the plant's rate in the windows between
    its progress lines (every 0.1 s of sim time), with and without a connected viewer. The runs'
    differences (start-up, where the scheduler put the processes) are gone; a slow phase of the
    machine falls on both states alike."""
    from suspension_rig.launcher import GraphRunError, run_scenario

    port = free_port()
    settings: dict[str, Any] = {"port": port, **(extra or {})}
    if max_rate_hz is not None:
        settings["max_rate_hz"] = max_rate_hz
    marks: list[tuple[float, float]] = []  # (wall, sim t) of the plant's progress lines
    states: list[tuple[float, bool]] = [(0.0, False)]  # (wall from, viewer connected)
    started, stop = threading.Event(), threading.Event()
    closing: list[float] = []  # [s] each close handshake

    def on_progress(line: str) -> None:
        found = PROGRESS_LINE.search(line)
        if found:
            marks.append((time.monotonic(), float(found.group(1))))
            started.set()

    def toggler() -> None:
        started.wait()
        while not stop.is_set():
            viewer.connect(port)
            if viewer.wait():
                states.append((time.monotonic(), True))
            stop.wait(period)
            left = time.monotonic()
            states.append((left, False))  # it stops reading now; the close handshake may take longer
            viewer.disconnect()
            closing.append(time.monotonic() - left)
            stop.wait(max(0.0, period - (time.monotonic() - left)))

    thread = threading.Thread(target=toggler, daemon=True)
    thread.start()
    log_dir = Path(tempfile.mkdtemp(prefix="bench-view-toggle-"))
    error = ""
    try:
        result = run_scenario(scenario, domain_id="auto", log_dir=log_dir, view=settings,
                              progress=on_progress, process_tuning=tuning)
    except GraphRunError as exc:
        result, error = exc.result, str(exc).splitlines()[0]
    finally:
        stop.set()
        thread.join(timeout=15)
    records = plant_clock_marks(log_dir, marks)
    rate_hz = float(scenario.rate_hz)
    windows: dict[bool, list[float]] = {True: [], False: []}
    late = {True: [0, 0], False: [0, 0]}  # connected -> [late commands, steps] in its windows
    late_blocks: dict[float, tuple[bool, list[int]]] = {}  # state began -> (connected, [late, steps])
    blocks: list[tuple[float, bool, list[float]]] = []  # (state began, connected, its windows' rates)
    for (w0, t0, late0), (w1, t1, late1) in zip(records, records[1:]):
        if w1 <= w0 or t1 <= t0:
            continue
        began, on = [(at, connected) for at, connected in states if at <= w0][-1]
        if w0 - began < TOGGLE_SETTLE or any(w0 < change <= w1 for change, _ in states):
            continue  # just after a change, or a change inside the window
        rate = (t1 - t0) * rate_hz / (w1 - w0)
        windows[on].append(rate)
        late[on][0] += late1 - late0
        late[on][1] += round((t1 - t0) * rate_hz)
        counts = late_blocks.setdefault(began, (on, [0, 0]))[1]
        counts[0] += late1 - late0
        counts[1] += round((t1 - t0) * rate_hz)
        if blocks and blocks[-1][0] == began:
            blocks[-1][2].append(rate)
        else:
            blocks.append((began, on, [rate]))
    # each connected block against the mean of the blocks without a viewer beside it
    ratios = []
    for i, (_began, on, rates) in enumerate(blocks):
        beside = [statistics.median(r) for _b, o, r in blocks[max(0, i - 1):i + 2] if not o]
        if on and beside:
            ratios.append(statistics.median(rates) / statistics.mean(beside))
    rng = random.Random(13)
    interval = None
    if len(ratios) >= 2:
        medians = sorted(statistics.median(rng.choices(ratios, k=len(ratios))) for _ in range(BOOTSTRAP))
        interval = [medians[int(0.025 * BOOTSTRAP)], medians[int(0.975 * BOOTSTRAP) - 1]]
    late_interval = late_share_difference_interval(list(late_blocks.values()))
    return {
        "view_parameters": {k: v for k, v in settings.items() if k != "port"},
        "late_share_difference_interval": late_interval,
        "block_ratio_interval": interval,
        "period": period, "steps_per_second": result.summary.get("steps_per_second"), "error": error,
        "windows_connected": len(windows[True]), "windows_alone": len(windows[False]),
        "median_connected": statistics.median(windows[True]) if windows[True] else None,
        "median_alone": statistics.median(windows[False]) if windows[False] else None,
        "block_ratios": ratios, "block_ratio_median": statistics.median(ratios) if ratios else None,
        "connections": sum(1 for _at, on in states if on),
        "close_seconds_max": max(closing, default=None),
        "late_share_connected": late[True][0] / late[True][1] if late[True][1] else None,
        "late_share_alone": late[False][0] / late[False][1] if late[False][1] else None,
        "late_counts": {"connected": late[True], "away": late[False]},
        # the raw record: (wall s from the first progress line, sim s, late commands so far) and
        # (wall s, connected)
        "marks": [(round(w - records[0][0], 4), t, n) for w, t, n in records] if records else [],
        "states": [(round(max(0.0, at - records[0][0]), 4), on) for at, on in states] if records else [],
    }


def section(title: str, scenario: Any, conditions: dict[str, Condition], repeats: int,
            max_rate_hz: float | None, key: str, viewer: Viewer, tuning: str | None = None) -> dict[str, Any]:
    names = list(conditions)
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name in names}
    for i in range(repeats):
        order = names[i % len(names):] + names[:i % len(names)]  # rotated: no condition always first
        for name in order:
            progress(f"{title}: repeat {i + 1}/{repeats}, {name}")
            outcome = run(scenario, conditions[name], max_rate_hz, viewer, tuning)
            progress(f"  {key} {outcome[key]}, cpu {outcome['cpu_seconds']}, received {outcome['received']}"
                     + (f", ERROR {outcome['error']}" if outcome["error"] else ""))
            runs[name].append(outcome)

    def usable(r: dict[str, Any]) -> bool:
        # a run the verdict calls invalid (a starved road on a loaded machine) still measured its figure
        return r[key] is not None and bool(r["steps"])

    figures: dict[str, Any] = {}
    base = runs[names[0]]
    for name in names:
        values = [r[key] for r in runs[name] if usable(r)]
        pairs = [r[key] / b[key] for r, b in zip(runs[name], base) if usable(r) and usable(b) and b[key]]
        cpu: dict[str, float] = {}
        for node in sorted({n for r in runs[name] for n in r["cpu_seconds"]}):
            cpu[node] = statistics.median(r["cpu_seconds"].get(node, 0.0) for r in runs[name])
        figures[name] = {"median": statistics.median(values) if values else None,
                         "values": values,
                         "paired_ratio": statistics.median(pairs) if pairs else None,
                         "cpu_seconds_median": cpu}
    return {"figure": key, "conditions": figures, "runs": runs}


def fmt(value: Any, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def markdown(report: dict[str, Any]) -> str:
    a = report["args"]
    lock, real = report["lockstep"]["conditions"], report["realtime"]["conditions"]
    decimation = "default (100 Hz of sim time)" if a["max_rate_hz"] is None else f"{a['max_rate_hz']:g} Hz"
    lines = [
        "# bench_view: what a connected Foxglove viewer costs the rig",
        "",
        f"`{report['command']}`",
        "",
        f"{report['cpus']} CPUs; load average {report['load_before'][0]:.2f} before, "
        f"{report['load_after'][0]:.2f} after (1 min; 5 min {report['load_after'][1]:.2f}); steal "
        f"{100 * report['steal_share']:.1f} % of the CPU time over the run; {a['repeats']} repeats per "
        f"condition, interleaved; wall time {report['wall_time']:.0f} s; view decimation "
        f"{decimation}.",
        "",
        f"## Lockstep 1 kHz, {a['lockstep_seconds']:g} s of sim time: the plant's steps per second",
        "",
        "| condition | steps/s (median) | runs | with / without (median of paired runs) | "
        "CPU s per node (median) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, f in lock.items():
        cpu = ", ".join(f"{n} {v:.1f}" for n, v in f["cpu_seconds_median"].items())
        lines.append(f"| {name} | {fmt(f['median'], '.0f')} | {', '.join(f'{v:.0f}' for v in f['values'])} | "
                     f"{fmt(f['paired_ratio'], '.3f')} | {cpu} |")
    toggles = report.get("toggles") or {}
    if toggles:
        lines += [
            "",
            f"## Lockstep 1 kHz, one run of {a['toggle_seconds']:g} s per row with the view node, a viewer "
            f"{a['toggle_period']:g} s on and {a['toggle_period']:g} s off",
            "",
            "The plant's rate between its progress lines (0.1 s of sim time), windows starting "
            f"{TOGGLE_SETTLE:g} s or more after the viewer came or went; each connected block against the "
            "blocks without a viewer beside it (median, and its 95 % bootstrap interval over the blocks):",
            "",
            "| view node | connected blocks | connected / away (median) | 95 % interval | "
            "steps/s connected | steps/s away | longest close [s] |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for name, t in toggles.items():
            interval = t["block_ratio_interval"]
            lines.append(
                f"| {name} | {len(t['block_ratios'])} | **{fmt(t['block_ratio_median'], '.3f')}** | "
                + (f"{interval[0]:.3f}-{interval[1]:.3f}" if interval else "n/a")
                + f" | {fmt(t['median_connected'], '.0f')} | {fmt(t['median_alone'], '.0f')} | "
                f"{fmt(t['close_seconds_max'], '.2f')} |")
    lines += [
        "",
        f"## Realtime 1 kHz, {a['realtime_seconds']:g} s, process tuning {a['realtime_tuning']}: late share "
        "(late commands / steps)",
        "",
        "| condition | late share (median) | runs | latency p99 [ms] (median) |",
        "| --- | --- | --- | --- |",
    ]
    for name, f in real.items():
        p99 = [r["latency_p99"] for r in report["realtime"]["runs"][name] if r["latency_p99"] is not None]
        lines.append(f"| {name} | {fmt(f['median'], '.4f')} | {', '.join(f'{v:.4f}' for v in f['values'])} | "
                     f"{fmt(1e3 * statistics.median(p99) if p99 else None, '.2f')} |")
    rt = report.get("realtime_toggle")
    if rt:
        counts = rt["late_counts"]
        lines += [
            "",
            f"One realtime run of {a['realtime_toggle_seconds']:g} s with the view node, a viewer "
            f"{a['toggle_period']:g} s on and {a['toggle_period']:g} s off (the same windows):",
            "",
            "| viewer | late commands / steps | late share |",
            "| --- | --- | --- |",
            f"| connected | {counts['connected'][0]} / {counts['connected'][1]} | "
            f"{fmt(rt['late_share_connected'], '.4f')} |",
            f"| away | {counts['away'][0]} / {counts['away'][1]} | {fmt(rt['late_share_alone'], '.4f')} |",
        ]
        interval = rt.get("late_share_difference_interval")
        if interval:
            lines += ["", f"Connected minus away, 95 % bootstrap interval over the blocks: "
                          f"{100 * interval[0]:+.1f} to {100 * interval[1]:+.1f} percentage points."]
    viewer_cpu = report.get("viewer_cpu_seconds")
    lines += ["", "Conditions: *without* no view node; *with* view_node at its defaults and a viewer, a "
              "process of its own speaking the Foxglove protocol (benchmarks/viewer_process.py) subscribed "
              "to every plotted topic; *node only* view_node, no viewer; *with, view at the default "
              "scheduler* as *with*, view_node with `sched_idle:=false`; *with, every topic off the "
              f"sampling grid* a view at {UNSAMPLED_RATE_HZ:g} Hz for every topic, a grid the publishers' "
              "sampling cannot serve, so it reads /plant/state and /controller/command themselves and "
              "/plant/timing and /controller/status go out every step for it (a view the publishers' "
              "sampling does not serve). CPU "
              "seconds are per process life (startup included)"
              + (f"; the viewer process used {viewer_cpu:.1f} s of CPU in all" if viewer_cpu is not None
                 else "")
              + ". Noisy: a shared 2-core machine; compare within this table only.", ""]
    return "\n".join(lines)


RAW_NAME = "bench_view_raw.json.gz"  # the toggle runs' raw records, beside the report


def write_report(out: Path, report: dict[str, Any]) -> None:
    """bench_view.json (indented, without the toggle runs' raw records) and the raw records
    (each toggle run's ``marks`` and ``states``, by run) compact and gzipped: they are thousands
    of points, and they let every figure be computed again."""
    toggle_runs = {**{f"lockstep {name}": t for name, t in (report.get("toggles") or {}).items()},
                   **({"realtime": report["realtime_toggle"]} if report.get("realtime_toggle") else {})}
    raw = {name: {"marks": t["marks"], "states": t["states"]} for name, t in toggle_runs.items()}
    slim = json.loads(json.dumps(report))
    slimmed = list((slim.get("toggles") or {}).values())
    if slim.get("realtime_toggle"):
        slimmed.append(slim["realtime_toggle"])
    for t in slimmed:
        del t["marks"], t["states"]
    slim["raw_records"] = RAW_NAME
    (out / "bench_view.json").write_text(json.dumps(slim, indent=2) + "\n")
    with gzip.open(out / RAW_NAME, "wt") as stream:
        json.dump(raw, stream, separators=(",", ":"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lockstep-seconds", type=float, default=10.0,
                        help="sim time of a lockstep run [s]")
    parser.add_argument("--realtime-seconds", type=float, default=10.0, help="length of a realtime run [s]")
    parser.add_argument("--repeats", type=int, default=3, help="runs per condition (median)")
    parser.add_argument("--max-rate-hz", type=float, default=None,
                        help="the view's decimation (default: its own)")
    parser.add_argument("--no-diagnose", dest="diagnose", action="store_false",
                        help="only the target's conditions: leave out the lockstep conditions of DIAGNOSE "
                             "and the toggle run with the view at the default scheduler")
    parser.add_argument("--toggle-seconds", type=float, default=200.0,
                        help="sim time of the one lockstep run with a viewer that comes and goes [s] "
                             "(0: skip)")
    parser.add_argument("--realtime-toggle-seconds", type=float, default=120.0,
                        help="length of the one realtime run with a viewer that comes and goes [s] (0: skip)")
    parser.add_argument("--realtime-tuning", choices=("realtime", "none"), default="realtime",
                        help="process tuning of the realtime runs: the launcher's preset (plant and "
                             "controller SCHED_FIFO 50, road 40; the main job's realtime section runs so) "
                             "or none")
    parser.add_argument("--toggle-period", type=float, default=2.0,
                        help="wall time the viewer stays connected, then away [s]")
    parser.add_argument("--quick", action="store_true", help="2 s runs, one repeat, nothing written")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help="where bench_view.json and bench_view.md go (default docs/results/bench_view)")
    args = parser.parse_args(argv)
    if args.quick:
        args.lockstep_seconds, args.realtime_seconds, args.repeats = 2.0, 2.0, 1
        args.toggle_seconds = min(args.toggle_seconds, 10.0)
        args.realtime_toggle_seconds = min(args.realtime_toggle_seconds, 10.0)
    if not (args.toggle_seconds >= 0 and args.realtime_toggle_seconds >= 0 and args.toggle_period > 0):
        parser.error("--toggle-seconds and --realtime-toggle-seconds must be >= 0, --toggle-period > 0")
    command = shlex.join([".venv/bin/python", "benchmarks/bench_view.py", *(sys.argv[1:] if argv is None
                                                                            else argv)])
    started = time.monotonic()
    load_before = os.getloadavg()
    steal0, total0 = cpu_ticks()
    from suspension_rig.scenario import resolve

    def scenario_for(name: str, seconds: float, lockstep: bool) -> Any:
        overrides: dict[str, Any] = {"duration": seconds, "plant_node.startup_settle": 2.0,
                                     "plant_node.verdict.max_late_share": 1.0,
                                     "plant_node.trip.late_share": 1.0}
        if lockstep:
            overrides.update({"rate_hz": 1000.0, "plant_node.substeps": 10,
                              "controller_node.gain_set": "rig_1khz"})
        return resolve(name).with_overrides(overrides)

    lock_conditions = {**LOCKSTEP, **(DIAGNOSE if args.diagnose else {})}
    viewer = Viewer()
    try:
        lockstep = section("lockstep 1 kHz", scenario_for("paper_case1_nominal", args.lockstep_seconds, True),
                           lock_conditions, args.repeats, args.max_rate_hz, "steps_per_second", viewer)
        toggles: dict[str, Any] = {}
        if args.toggle_seconds > 0:
            toggle_scenario = scenario_for("paper_case1_nominal", args.toggle_seconds, True).with_overrides(
                {"plant_node.progress_interval": 0.1})
            for name, extra in (TOGGLES if args.diagnose else dict(list(TOGGLES.items())[:1])).items():
                progress(f"lockstep 1 kHz, {args.toggle_seconds:g} s, view node {name}, a viewer for "
                         f"{args.toggle_period:g} s on, {args.toggle_period:g} s off")
                toggles[name] = toggle_run(toggle_scenario, args.toggle_period, args.max_rate_hz, viewer,
                                           extra)
                t = toggles[name]
                progress(f"  connected / away {fmt(t['block_ratio_median'], '.3f')} over "
                         f"{len(t['block_ratios'])} blocks, 95 % interval {t['block_ratio_interval']}")
        realtime = section("realtime 1 kHz", scenario_for("realtime_1khz_demo", args.realtime_seconds, False),
                           REALTIME, args.repeats, args.max_rate_hz, "late_share", viewer,
                           args.realtime_tuning)
        realtime_toggle = None
        if args.realtime_toggle_seconds > 0:
            progress(f"realtime 1 kHz, {args.realtime_toggle_seconds:g} s, a viewer for "
                     f"{args.toggle_period:g} s on, {args.toggle_period:g} s off")
            realtime_toggle = toggle_run(
                scenario_for("realtime_1khz_demo", args.realtime_toggle_seconds, False).with_overrides(
                    {"plant_node.progress_interval": 0.1}), args.toggle_period, args.max_rate_hz, viewer,
                tuning=args.realtime_tuning)
            progress(f"  late share connected {realtime_toggle['late_share_connected']}, away "
                     f"{realtime_toggle['late_share_alone']}")
    finally:
        viewer.close()
    steal1, total1 = cpu_ticks()
    report = {"command": command,
              "args": {k: (_portable_path(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
              "lockstep": lockstep, "toggles": toggles, "realtime": realtime,
              "realtime_toggle": realtime_toggle,
              "viewer_cpu_seconds": viewer.cpu_seconds,
              "wall_time": time.monotonic() - started,
              "cpus": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg(),
              "steal_share": (steal1 - steal0) / max(1, total1 - total0)}
    text = markdown(report)
    print(text)
    ratio = lockstep["conditions"]["with"]["paired_ratio"]
    slower = None if ratio is None else 1 - ratio
    change = "n/a" if slower is None else (f"{100 * slower:.1f} % slower" if slower >= 0
                                          else f"{-100 * slower:.1f} % faster")
    print(f"lockstep with a viewer: {change} (median of paired runs; target under 5 % slower: "
          f"{'met' if slower is not None and slower < 0.05 else 'not met'})")
    toggle = next(iter(toggles.values()), None)
    if toggle and toggle["block_ratio_median"] is not None:
        slower = 1 - toggle["block_ratio_median"]
        interval = toggle["block_ratio_interval"]
        print(f"lockstep, one run, a viewer connected against away: {100 * slower:.1f} % slower (median of "
              f"{len(toggle['block_ratios'])} blocks"
              + (f", 95 % interval {100 * (1 - interval[1]):.1f} to {100 * (1 - interval[0]):.1f} % slower"
                 if interval else "")
              + f"; target under 5 % slower: {'met' if slower < 0.05 else 'not met'})")
    if realtime_toggle and realtime_toggle["late_share_difference_interval"]:
        low, high = realtime_toggle["late_share_difference_interval"]
        print(f"realtime, one run, late share with a viewer connected minus away: "
              f"{100 * (realtime_toggle['late_share_connected'] - realtime_toggle['late_share_alone']):+.2f} "
              f"points (95 % interval {100 * low:+.1f} to {100 * high:+.1f}; target unchanged: "
              f"{'met, 0 is inside' if low <= 0 <= high else 'not met'})")
    if not args.quick:
        args.out.mkdir(parents=True, exist_ok=True)
        write_report(args.out, report)
        (args.out / "bench_view.md").write_text(text)
        print(f"wrote {args.out / 'bench_view.json'}, {args.out / RAW_NAME} and {args.out / 'bench_view.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
