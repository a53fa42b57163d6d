"""Benchmark of the pure core: control-law call cost, one 3 s scenario, batch vs loop throughput.

    python benchmarks/bench_core.py [--variations 256] [--loop-sample 16] [--full-loop] [--repeats 2]

1. Microseconds per control-law call (``controller.step`` on a float state) for each law,
   over the states of a recorded backstepping run of the paper's bump (median of 5 passes).
2. Wall time of one 3 s scenario at 1 kHz with 10 plant substeps: the plant alone (valve
   closed) and the offline simulator with each law (best of 3).
3. Batch-vs-loop throughput for N plant variations (alpha 0.95..1.05, backstepping): one
   ``simulate_batch`` call against N one-at-a-time ``simulate`` calls. The loop time is
   measured on ``--loop-sample`` variations and scaled to N unless ``--full-loop``; both sides
   take the best of ``--repeats`` runs, so a burst of load on a shared machine hits neither.
   With numba, both batch kernels (numpy, compiled) are measured, and the loop with its single
   plant on each kernel: compiled (``plant_kernel`` "auto", the product's default where numba is
   installed) and the pure-Python reference. benchmarks/bench_plant_step.py has the single
   plant's and the laws' cost per step.

Speed depends on the machine and its load: numbers go to the report, not to tests.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from typing import Any

import numpy as np

from quarter_car_plant import compiled_integrator
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import BatchQuarterCarPlant, QuarterCarPlant, resolve_plant_kernel
from road_profile.profiles import CosineBump
from suspension_controllers.registry import CONTROLLERS, make_controller
from suspension_sim.batch import alpha_variations, simulate_batch
from suspension_sim.simulator import SimulationSettings, simulate

NOMINAL = PlantParameters()
SCENARIO = SimulationSettings(duration=3.0, rate_hz=1000.0, substeps=10)


def law_call_cost(states: np.ndarray) -> dict[str, float]:
    """Median microseconds per step() over a trajectory of float states."""
    xs = [tuple(float(v) for v in x) for x in states]
    costs = {}
    for name in CONTROLLERS:
        ctrl = make_controller(name, NOMINAL)
        passes = []
        for _ in range(5):
            ctrl.reset(xs[0])
            start = time.perf_counter()
            for k, x in enumerate(xs):
                ctrl.step(k * 1e-3, x, 1e-3)
            passes.append((time.perf_counter() - start) / len(xs) * 1e6)
        costs[name] = statistics.median(passes)
    return costs


def best_of(n: int, run) -> tuple[float, float]:
    """Best wall time and best CPU time of this process over n runs [s]."""
    wall = cpu = float("inf")
    for _ in range(n):
        w0, c0 = time.perf_counter(), time.process_time()
        run()
        wall = min(wall, time.perf_counter() - w0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def plant_alone() -> None:
    plant = QuarterCarPlant(NOMINAL, substeps=SCENARIO.substeps, kernel=SCENARIO.plant_kernel)
    r, rd = CosineBump().sample(SCENARIO.sample_times())
    for k in range(SCENARIO.n_steps):
        plant.step(0.0, SCENARIO.dt, float(r[k]), float(rd[k]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variations", type=int, default=256)
    parser.add_argument("--loop-sample", type=int, default=16)
    parser.add_argument("--full-loop", action="store_true")
    parser.add_argument("--law", default="backstepping", help="law of the batch benchmark")
    parser.add_argument("--repeats", type=int, default=2,
                        help="best of this many runs for the batch and for each loop run (noisy machines)")
    args = parser.parse_args()

    reference = simulate(make_controller("backstepping", NOMINAL), CosineBump(), NOMINAL, settings=SCENARIO)
    print("1. control-law call (scalar path), us per step():")
    for name, us in law_call_cost(reference.states).items():
        print(f"   {name:24s} {us:7.1f} us")

    setup = f"{SCENARIO.rate_hz:g} Hz, {SCENARIO.substeps} substeps, {resolve_plant_kernel('auto')} plant"
    print(f"2. one 3 s scenario, {setup}, gain set rig_1khz, best of 3 (wall, CPU):")
    wall, cpu = best_of(3, plant_alone)
    print(f"   {'plant alone':24s} {wall:7.3f} s  {cpu:7.3f} s")
    # the paper's gains are unstable at 1 kHz (I&I diverges and would end its run early, looking
    # fast): the scenario uses the gain set made for the 1 kHz rig, and says if a run diverged
    for name in CONTROLLERS:
        runs: list = []

        def one(name: str = name, runs: list = runs) -> None:
            runs.append(simulate(make_controller(name, NOMINAL, "rig_1khz"), CosineBump(), NOMINAL,
                                 settings=SCENARIO, on_divergence="stop"))

        wall, cpu = best_of(3, one)
        note = "  (diverged)" if runs[-1].diverged else ""
        print(f"   {name:24s} {wall:7.3f} s  {cpu:7.3f} s{note}")

    n = args.variations
    params = alpha_variations(np.linspace(0.95, 1.05, n))
    kernels = [k for k in ("numpy", "compiled") if k == "numpy" or compiled_integrator.available()]
    if "compiled" in kernels:
        # the first use in a process compiles (or loads numba's on-disk cache): not throughput
        t0 = time.perf_counter()
        BatchQuarterCarPlant(params[:2], SCENARIO.substeps, kernel="compiled").step(np.zeros(2), SCENARIO.dt)
        print(f"   (compiled kernel ready in {time.perf_counter() - t0:.2f} s: compiled or read from cache)",
              flush=True)
    batch_times: dict[str, tuple[float, float]] = {}
    batches: dict[str, Any] = {}
    for kernel in kernels:
        def batch_run(kernel: str = kernel) -> None:
            ctrl = make_controller(args.law, NOMINAL)
            batches[kernel] = simulate_batch(ctrl, CosineBump(), params, settings=SCENARIO, kernel=kernel)

        batch_times[kernel] = best_of(args.repeats, batch_run)
    sample = params if args.full_loop else params[:: max(1, n // args.loop_sample)]

    def loop_time(plant_kernel: str = "auto") -> tuple[float, float]:
        settings = dataclasses.replace(SCENARIO, plant_kernel=plant_kernel)
        loop_wall = loop_cpu = 0.0
        for p in sample:
            wall, cpu = best_of(args.repeats, lambda p=p: simulate(
                make_controller(args.law, NOMINAL), CosineBump(), p, settings=settings, on_divergence="stop"))
            loop_wall, loop_cpu = loop_wall + wall, loop_cpu + cpu
        return loop_wall * n / len(sample), loop_cpu * n / len(sample)

    loop_wall, loop_cpu = loop_time()
    python_loop = loop_time("python") if "compiled" in kernels else None
    how = "measured" if args.full_loop else f"scaled from {len(sample)} runs"
    print(f"3. batch vs loop, {n} variations of alpha, {args.law}, 3 s each ({how}; best of {args.repeats}"
          f" for each batch and for each run of the loop; the loop's single plant:"
          f" {resolve_plant_kernel('auto')}):")
    for kernel, (batch_wall, batch_cpu) in batch_times.items():
        for what, b, loop in (("wall", batch_wall, loop_wall), ("CPU ", batch_cpu, loop_cpu)):
            print(f"   {kernel:8s} kernel, {what}: batch {b:7.2f} s   loop {loop:7.2f} s"
                  f"   throughput ratio {loop / b:5.1f}x")
    if python_loop is not None:
        # the loop before the compiled single plant: its pure-Python reference
        ratio = python_loop[0] / batch_times["compiled"][0]
        print(f"   the loop on the pure-Python single plant takes {python_loop[0]:7.2f} s; the compiled batch"
              f" is {ratio:5.1f}x that")
    if len(batches) == 2:
        a, b = batches["compiled"].states, batches["numpy"].states
        if np.array_equal(a, b, equal_nan=True):
            print("   the two kernels' states are identical")
        else:  # the compiled law terms round a few operations differently (docs/controllers.md)
            worst = np.nanmax(np.abs(a - b), axis=(0, 1)) / np.nanmax(np.abs(b), axis=(0, 1))
            print(f"   the two kernels' states differ by at most {np.max(worst):.1e} of a component's range")
    else:
        print("   (numba not installed: only the numpy kernel was measured)")
    for kernel, batch in batches.items():
        print(f"   diverged members in the {kernel} batch: {int(np.sum(batch.diverged))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
