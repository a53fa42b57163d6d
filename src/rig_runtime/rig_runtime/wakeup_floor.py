"""The machine's own floor for a 1 kHz loop: how late a process that only sleeps wakes up.

    .venv/bin/python benchmarks/wakeup_floor.py --seconds 60            # SCHED_FIFO 50 if allowed
    .venv/bin/python -m rig_runtime.wakeup_floor --seconds 60 --priority 0 --json floor.json

A loop sleeps to absolute 1 ms deadlines (``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)``
through ctypes: no rclpy, no DDS, no computation) and records how late each wake-up is, at the
priority the launcher's realtime preset gives the plant and the controller (SCHED_FIFO 50) where
the OS allows it. A rig's realtime late share cannot be lower than the share of periods in which
the plant or the controller is simply not running: with pipelined d = 1 a command is late when
its controller wakes more than about a period minus its compute time late. So the figures here
are the floor that ``bench_graph.py``'s realtime late shares are read against, measured in the
same run, and the one the main job's realtime section states its tolerance against
(``suspension_rig.realtime_report``; both run this module in a child process, since it changes
its own scheduling). Python adds a few microseconds per wake-up; a C
version of the same loop gave the same millisecond stalls on one VM (docs/nodes.md, "The machine's
floor"). Pure: no rclpy (stdlib and ctypes only).

Also reported: the hypervisor's steal share over the run, the process's involuntary context
switches and page faults (a stall without them is the VM's, not another process's or the
kernel's memory reclaim), and the seconds of the run that held stalls over 2 ms (bursts).
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import json
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any

THRESHOLDS_MS = (0.3, 0.5, 1.0, 2.0, 5.0)
# the slack pipelined d leaves a command of about 0.5 ms [ms]: a share of wake-ups later than this
# is the floor of the rig's late share at that d (d = 2 leaves ~1.5 ms; the 1 ms figure stands in)
SLACK_MS = {1: 0.5, 2: 1.0}
FIFO_PRIORITY = 50  # the launcher's realtime preset for plant_node and controller_node


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _cpu_ticks() -> list[int]:
    with open("/proc/stat") as stat:
        return [int(v) for v in stat.readline().split()[1:]]


def _steal_share(before: list[int], after: list[int]) -> float:
    delta = [b - a for a, b in zip(before, after)]
    total = sum(delta)
    return delta[7] / total if total > 0 and len(delta) > 7 else float("nan")


def measure(seconds: float, period: float = 1e-3, priority: int = FIFO_PRIORITY) -> dict[str, Any]:
    """Sleep ``seconds`` in ``period`` steps to absolute deadlines; the wake-up lateness figures."""
    if not (seconds > 0 and period > 0):
        raise ValueError(f"seconds and period must be > 0, got {seconds!r}, {period!r}")
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    nanosleep = libc.clock_nanosleep
    nanosleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p]
    clock_monotonic, timer_abstime = time.CLOCK_MONOTONIC, 1
    scheduling = "default"
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            scheduling = f"fifo={priority}"
        except (PermissionError, OSError) as exc:
            scheduling = f"default (SCHED_FIFO refused: {exc.strerror or exc})"
    n = max(1, round(seconds / period))
    step_ns = round(period * 1e9)
    late_ns = [0] * n
    usage0, ticks0 = resource.getrusage(resource.RUSAGE_SELF), _cpu_ticks()
    deadline = time.clock_gettime_ns(clock_monotonic) + step_ns
    spec = _Timespec()
    for i in range(n):
        spec.tv_sec, spec.tv_nsec = divmod(deadline, 1_000_000_000)
        nanosleep(clock_monotonic, timer_abstime, ctypes.byref(spec), None)
        late_ns[i] = time.clock_gettime_ns(clock_monotonic) - deadline
        deadline += step_ns
    usage1, ticks1 = resource.getrusage(resource.RUSAGE_SELF), _cpu_ticks()
    if priority > 0 and scheduling.startswith("fifo"):
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    ordered = sorted(late_ns)
    burst_seconds = sorted({round(i * period) for i, v in enumerate(late_ns) if v > 2_000_000})
    return {
        "seconds": n * period,
        "period": period,
        "wakeups": n,
        "scheduling": scheduling,
        "late_share_over_ms": {f"{t:g}": sum(1 for v in late_ns if v > t * 1e6) / n for t in THRESHOLDS_MS},
        "p50_ms": ordered[n // 2] / 1e6,
        "p99_ms": ordered[min(n - 1, int(0.99 * n))] / 1e6,
        "p999_ms": ordered[min(n - 1, int(0.999 * n))] / 1e6,
        "max_ms": ordered[-1] / 1e6,
        "seconds_with_stalls_over_2ms": burst_seconds,
        "steal_share": _steal_share(ticks0, ticks1),
        "involuntary_switches": usage1.ru_nivcsw - usage0.ru_nivcsw,
        "major_faults": usage1.ru_majflt - usage0.ru_majflt,
    }


def describe(floor: dict[str, Any]) -> str:
    shares = ", ".join(f"> {t} ms {100 * s:.3f} %" for t, s in floor["late_share_over_ms"].items())
    bursts = floor["seconds_with_stalls_over_2ms"]
    listed = ", ".join(str(s) for s in bursts[:12]) + (" ..." if len(bursts) > 12 else "")
    return (f"{floor['wakeups']} wake-ups in {floor['seconds']:g} s at {floor['scheduling']}: late {shares}; "
            f"p50 {floor['p50_ms']:.3f} ms, p99 {floor['p99_ms']:.3f} ms, p99.9 {floor['p999_ms']:.3f} ms, "
            f"max {floor['max_ms']:.2f} ms; stalls > 2 ms in {len(bursts)} distinct seconds"
            + (f" ({listed})" if bursts else "")
            + f"; steal {100 * floor['steal_share']:.2f} %, involuntary switches "
            f"{floor['involuntary_switches']}, major faults {floor['major_faults']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="length of the run [s] (default 60)")
    parser.add_argument("--priority", type=int, default=FIFO_PRIORITY,
                        help="SCHED_FIFO priority, 0: the default scheduler (default 50, as the realtime "
                        "preset")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="also write the figures as JSON")
    args = parser.parse_args(argv)
    if not 0 < args.seconds <= 3600 or not 0 <= args.priority <= 99:
        parser.error("--seconds must be in (0, 3600] and --priority in 0..99")
    if args.json is not None and not args.json.resolve().parent.is_dir():
        parser.error(f"--json {args.json}: directory {args.json.resolve().parent} does not exist")
    floor = measure(args.seconds, priority=args.priority)
    print(describe(floor))
    if args.json:
        args.json.write_text(json.dumps(floor, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
