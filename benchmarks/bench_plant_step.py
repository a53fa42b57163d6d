"""Benchmark of the single plant's step, the law's step and a whole offline run, in one run.

    python benchmarks/bench_plant_step.py [--repeats 3] [--json PATH]

1. Plant cost per step: ``QuarterCarPlant.step`` (one 1 kHz sample, 10 RK4 substeps) with
   kernel "python" and "compiled" over the steps of a 3 s bump run (best of --repeats passes),
   and the bare compiled call.
2. Law cost per step: ``controller.step`` on float states for each law (gain set rig_1khz, the
   states of a recorded run), ``law_kernel`` "python" (the laws' Python functions) and
   "compiled" (``numba_law_step``, compiled from those same functions), and whether their
   commands are equal.
3. One 3 s scenario at 1 kHz with 10 substeps: the plant alone and ``simulate`` with each law:
   the Python plant and law; the compiled plant with the Python law, step by step (``law_kernel``
   "python": how ``simulate`` ran before the compiled loop); and the compiled plant with the whole
   loop compiled (``law_kernel`` None: ``suspension_sim.compiled_run``), best of --repeats, with
   whether the two compiled-plant runs are equal bit for bit (target: < 0.1 s a law).
4. First use in a fresh process: numba's import, the plant's warm-up (compile, or load numba's
   on-disk cache) and the first step, each in a new interpreter.

The load average and the steal time over the run are printed with the figures: speed depends
on the machine and its load, so numbers go to the report, not to tests.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from quarter_car_plant import compiled_integrator
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from road_profile.profiles import CosineBump
from suspension_controllers.law_kernel import LAW_IDS
from suspension_controllers.registry import make_controller
from suspension_sim.simulator import SimulationSettings, simulate

NOMINAL = PlantParameters()
SCENARIO = SimulationSettings(duration=3.0, rate_hz=1000.0, substeps=10)
TARGET_SCENARIO_S = 0.1


def cpu_times() -> tuple[int, int]:
    """(all jiffies, steal jiffies) from /proc/stat (0, 0 where there is none)."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return sum(fields), fields[7] if len(fields) > 7 else 0


def best_pass(passes: int, run: Callable[[], int]) -> float:
    """Best microseconds per item over ``passes`` runs of ``run`` (which returns its item count)."""
    best = float("inf")
    for _ in range(passes):
        start = time.perf_counter()
        items = run()
        best = min(best, (time.perf_counter() - start) / items * 1e6)
    return best


def plant_costs(repeats: int) -> dict[str, float]:
    """us per QuarterCarPlant.step over a 3 s bump with a moving command, per kernel."""
    r, rd = CosineBump().sample(SCENARIO.sample_times())
    road = list(zip(r.tolist(), rd.tolist()))[: SCENARIO.n_steps]
    commands = [0.004 * np.sin(k * 0.01) for k in range(SCENARIO.n_steps)]
    out: dict[str, float] = {}
    finals = {}
    for kernel in ("python", "compiled"):
        plant = QuarterCarPlant(NOMINAL, substeps=SCENARIO.substeps, kernel=kernel)

        def run(plant: QuarterCarPlant = plant) -> int:
            plant.reset()
            for (r0, r_rate), u in zip(road, commands):
                plant.step(u, SCENARIO.dt, r0, r_rate)
            return len(road)

        out[kernel] = best_pass(repeats, run)
        finals[kernel] = plant.state
    out["states_equal"] = bool(np.array_equal(finals["python"], finals["compiled"]))
    hold = compiled_integrator.single_plant_hold()
    vector = compiled_integrator.single_plant_parameters(NOMINAL)

    def bare() -> int:
        y = (0.0,) * 6
        for (r0, r_rate), u in zip(road, commands):
            y = hold(*y, u, r0, r_rate, SCENARIO.dt, SCENARIO.substeps, vector)
        return len(road)

    out["compiled_bare_call"] = best_pass(repeats, bare)
    return out


def law_costs(states: np.ndarray, repeats: int) -> dict[str, dict[str, Any]]:
    """us per controller.step on floats, law_kernel "python" and "compiled", and their difference."""
    xs = [tuple(float(v) for v in x) for x in states]
    out: dict[str, dict[str, Any]] = {}
    for name in LAW_IDS:
        costs, commands = {}, {}
        for kernel in ("python", "compiled"):
            ctrl = make_controller(name, NOMINAL, "rig_1khz")
            ctrl.law_kernel = kernel
            ctrl.reset(xs[0])
            ctrl.step(0.0, xs[0], SCENARIO.dt)  # compiles (or loads) the kernels outside the timing
            u: list[float] = []

            def run(ctrl: Any = ctrl, u: list = u) -> int:
                ctrl.reset(xs[0])
                u.clear()
                for k, x in enumerate(xs):
                    u.append(ctrl.step(k * SCENARIO.dt, x, SCENARIO.dt))
                return len(xs)

            costs[kernel] = best_pass(repeats, run)
            commands[kernel] = np.array(u, dtype=float)
        diff = np.abs(commands["python"] - commands["compiled"])
        equal = bool(np.array_equal(commands["python"], commands["compiled"]))
        out[name] = {**costs, "commands_equal": equal, "max_command_difference": float(np.max(diff))}
    return out


def plant_alone(kernel: str) -> None:
    plant = QuarterCarPlant(NOMINAL, substeps=SCENARIO.substeps, kernel=kernel)
    r, rd = CosineBump().sample(SCENARIO.sample_times())
    for k in range(SCENARIO.n_steps):
        plant.step(0.0, SCENARIO.dt, float(r[k]), float(rd[k]))


def best_wall(repeats: int, run: Callable[[], Any]) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return best


#: scenario_times' variants of a law's run: (label, plant kernel, law_kernel)
RUNS = (("python", "python", "python"), ("compiled plant, python law", "compiled", "python"),
        ("compiled loop", "compiled", None))


def scenario_times(repeats: int) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {"plant alone": {}}
    for kernel in ("python", "compiled"):
        out["plant alone"][kernel] = best_wall(repeats, lambda k=kernel: plant_alone(k))
    for name in LAW_IDS:
        out[name] = {}
        results = {}
        for label, plant_kernel, law_kernel in RUNS:
            settings = SimulationSettings(duration=3.0, rate_hz=1000.0, substeps=10,
                                          plant_kernel=plant_kernel, law_kernel=law_kernel)

            def run(s: SimulationSettings = settings, law: str = name, label: str = label,
                    results: dict[str, Any] = results) -> None:
                results[label] = simulate(make_controller(law, NOMINAL, "rig_1khz"), CosineBump(), NOMINAL,
                                          settings=s, on_divergence="stop")

            run()  # compiles (or loads) the kernels outside the timing
            out[name][label] = best_wall(repeats, run)
        before, after = results["compiled plant, python law"], results["compiled loop"]
        out[name]["equal"] = bool(all(np.array_equal(getattr(before, f), getattr(after, f), equal_nan=True)
                                      for f in ("states", "u", "u_applied", "xb", "theta_hat")))
    return out


FRESH = """
import json, time
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
from quarter_car_plant.plant import QuarterCarPlant
from quarter_car_plant import numba_rk4_kernel
p = QuarterCarPlant(kernel="compiled")
t2 = time.perf_counter()
p.step(0.001, 1e-3, 0.01, 0.2)
t3 = time.perf_counter()
s = numba_rk4_kernel.single_hold_interval.stats
print(json.dumps({"numba_import_s": t1 - t0, "warm_up_s": t2 - t1, "first_step_s": t3 - t2,
                  "cache_hits": sum(s.cache_hits.values()), "cache_misses": sum(s.cache_misses.values())}))
"""


def fresh_process_costs(runs: int = 2) -> list[dict[str, float]]:
    out = []
    for _ in range(runs):
        done = subprocess.run([sys.executable, "-c", FRESH], capture_output=True, text=True, check=True,
                              timeout=120, env=os.environ.copy())
        out.append(json.loads(done.stdout.strip().splitlines()[-1]))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="best of this many passes for every figure")
    parser.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    args = parser.parse_args()
    if not compiled_integrator.available():
        print("bench_plant_step: error: numba is not installed: nothing compiled to compare", file=sys.stderr)
        return 2
    load_before = os.getloadavg()
    total0, steal0 = cpu_times()
    wall0 = time.perf_counter()
    report: dict[str, Any] = {}

    fresh = fresh_process_costs()
    report["fresh_process"] = fresh
    print("0. first use in a new process (numba import; plant warm-up = compile or load numba's cache;"
          " first step):")
    for i, f in enumerate(fresh):
        print(f"   run {i + 1}: import {f['numba_import_s']:.2f} s, warm-up {f['warm_up_s']:.2f} s,"
              f" first step {f['first_step_s'] * 1e6:.0f} us, cache hits {f['cache_hits']},"
              f" misses {f['cache_misses']}")

    plant = plant_costs(args.repeats)
    report["plant_us_per_step"] = plant
    print(f"1. plant step (1 kHz sample, {SCENARIO.substeps} RK4 substeps), us per step, best of"
          f" {args.repeats}:")
    print(f"   python {plant['python']:7.2f} us   compiled {plant['compiled']:6.2f} us"
          f"   ({plant['python'] / plant['compiled']:.0f}x; bare compiled call"
          f" {plant['compiled_bare_call']:.2f} us)   states equal: {plant['states_equal']}")

    reference = simulate(make_controller("backstepping", NOMINAL, "rig_1khz"), CosineBump(), NOMINAL,
                         settings=SCENARIO)
    laws = law_costs(reference.states, args.repeats)
    report["law_us_per_step"] = laws
    print("2. law step() on floats, gain set rig_1khz, us per step: law_kernel python vs compiled")
    for name, c in laws.items():
        print(f"   {name:24s} python {c['python']:6.2f} us   compiled {c['compiled']:6.2f} us"
              f"   ({c['python'] / c['compiled']:4.1f}x)   commands equal: {c['commands_equal']}"
              f" (max |du| {c['max_command_difference']:.1e} V)")

    scenarios = scenario_times(args.repeats)
    report["scenario_3s_wall_s"] = scenarios
    print(f"3. one 3 s scenario, 1 kHz, {SCENARIO.substeps} substeps, gain set rig_1khz, wall s, best of"
          f" {args.repeats} (target with the compiled step: < {TARGET_SCENARIO_S} s):")
    alone = scenarios["plant alone"]
    print(f"   {'plant alone':24s} python {alone['python']:6.3f} s   compiled {alone['compiled']:6.3f} s")
    for name in LAW_IDS:
        t = scenarios[name]
        after = t["compiled loop"]
        verdict = "met" if after < TARGET_SCENARIO_S else "NOT met"
        print(f"   {name:24s} python {t['python']:6.3f} s   compiled plant, python law"
              f" {t['compiled plant, python law']:6.3f} s   compiled loop {after:6.3f} s"
              f"   (target {verdict}; equal: {t['equal']})")

    total1, steal1 = cpu_times()
    steal = (steal1 - steal0) / (total1 - total0) if total1 > total0 else 0.0
    load_after = os.getloadavg()
    report["machine"] = {"load_average_before": load_before[0], "load_average_after": load_after[0],
                         "steal_share": steal, "wall_s": time.perf_counter() - wall0}
    print(f"   load average {load_before[0]:.2f} before, {load_after[0]:.2f} after; steal {steal * 100:.1f} %"
          f" of CPU time over the run ({time.perf_counter() - wall0:.0f} s)")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
