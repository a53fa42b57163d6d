"""What a period's wake-up costs the control law: one law step timed back to back, after a sleep,
after a busy wait and after a sleep with a cache-sized write, in one run.

    .venv/bin/python benchmarks/bench_law_wakeup.py [--law ii] [--compensation profile] [--steps 600]

The controller node sleeps between states, so its law runs on a core that was idle for most of the
period. On a VM a halted vCPU can come back with cold caches; this benchmark shows how much of the
node's law hop (``hop_breakdown``'s ``law``) that is, against the same step back to back. It also
reports whether ``/dev/cpu_dma_latency`` can matter here (the guest's cpuidle driver).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np

WAIT = 0.0008  # [s] about what a 1 kHz controller idles between states
EVICT_BYTES = 4_000_000  # a buffer larger than a core's L2


def cpuidle_driver() -> str:
    try:
        return Path("/sys/devices/system/cpu/cpuidle/current_driver").read_text().strip()
    except OSError:
        return "unknown"


def time_steps(law: object, steps: int, before: str) -> list[float]:
    """Each step's duration [us] with ``before`` (hot, sleep, spin, sleep+evict) ahead of it."""
    x = (0.01, 0.0, 0.005, 0.0, 1e5, 1e-4)
    buffer = np.zeros(EVICT_BYTES // 8)
    durations = []
    for k in range(steps):
        if before == "spin":
            end = time.perf_counter() + WAIT
            while time.perf_counter() < end:
                pass
        elif before != "hot":
            time.sleep(WAIT)
            if before == "sleep+evict":
                buffer += 1.0
        started = time.perf_counter_ns()
        law.step(k * 1e-3, x, 1e-3)  # type: ignore[attr-defined]
        durations.append((time.perf_counter_ns() - started) / 1e3)
    return durations[steps // 6:]  # the first sixth warms up


def main() -> int:
    from quarter_car_plant.parameters import PlantParameters
    from suspension_controllers.controller_node import build_law, warm_up_law
    from suspension_controllers.road_estimate import DEFAULT_ROAD_ESTIMATE

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--law", default="ii")
    parser.add_argument("--compensation", default="profile", choices=("none", "predictor", "profile"))
    parser.add_argument("--law-kernel", default="compiled", choices=("python", "compiled"))
    parser.add_argument("--steps", type=int, default=600)
    args = parser.parse_args()
    values = {"law_kernel": args.law_kernel, "compensation": args.compensation, "pipeline_steps": 1,
              "substeps": 10, "road_estimate": DEFAULT_ROAD_ESTIMATE}
    law = build_law(args.law, values, PlantParameters(), "paper", 1e-3)
    warm_up_law(law, 1e-3)
    law.reset((0.0,) * 6, 0.0)
    print(f"{time.strftime('%Y-%m-%d %H:%M')}  {platform.processor() or platform.machine()}, "
          f"kernel {platform.release()}, cpuidle driver {cpuidle_driver()}")
    print(f"{args.law}, compensation {args.compensation}, law_kernel {args.law_kernel}, "
          f"{args.steps} steps each (first sixth dropped), {WAIT * 1e3:g} ms before each step")
    hot = None
    for before in ("hot", "sleep", "spin", "sleep+evict"):
        d = time_steps(law, args.steps, before)
        p50 = statistics.median(d)
        hot = hot or p50
        print(f"  {before:12s} p50 {p50:7.1f} us  p90 {float(np.percentile(d, 90)):7.1f} us  "
              f"({p50 / hot:.1f}x back to back)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
