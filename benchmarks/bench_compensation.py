"""Benchmark of the delay compensator's cost per control step: what the controller node spends.

    python benchmarks/bench_compensation.py [--repeats 3] [--steps 600] [--json PATH] [--markdown PATH]

For every law (paper gains) and compensation (none, predictor, profile; road estimate "wheel",
the default), ``DelayCompensator.step`` at 1 kHz with d = 1 and 10 substeps on the states of a
recorded paper-bump run (0.3-0.9 s: the bump, where the laws work hardest), with the prediction
on the Python plant ("python") and on the compiled kernels ("compiled", the node's default where
numba is installed), the law in Python in both; and with the law compiled too ("compiled_law":
``law_kernel="compiled"``, the law's step and with predictor/profile the whole period in one numba
call, the prediction on the compiled kernels). Best of --repeats passes, in microseconds per step.
The 1 kHz link leaves one period (1000 us) for the state to reach the controller, the law and the
command to come back:
the figures say how much of it the law takes. Load average and steal time are printed with
them: speed depends on the machine and its load, so figures go to the report, not to tests.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump
from suspension_controllers.delay_compensation import DelayCompensator
from suspension_controllers.registry import make_controller
from suspension_sim.simulator import simulate

LAWS = ("ii", "backstepping", "adaptive_ii", "adaptive_backstepping")
COMPENSATIONS = ("none", "predictor", "profile")
KERNELS = ("python", "compiled")  # the prediction's integrator (the law in Python)
COMPILED_LAW = "compiled_law"  # law_kernel="compiled": the law and the compensator's period in numba
RATE_HZ = 1000.0
SUBSTEPS = 10


def steal_ticks() -> tuple[int, int]:
    with open("/proc/stat") as f:
        fields = [int(v) for v in f.readline().split()[1:]]
    return (fields[7] if len(fields) > 7 else 0), sum(fields)


def recorded_states(steps: int) -> np.ndarray:
    """Physical states of I&I with profile compensation on the bump, from t = 0.3 s on."""
    p = PlantParameters()
    run = simulate(make_controller("ii", p, "paper"), CosineBump(), p, duration=0.3 + steps / RATE_HZ + 0.01,
                   rate_hz=RATE_HZ, substeps=SUBSTEPS, delay_steps=1, compensation="profile")
    first = int(0.3 * RATE_HZ)
    return run.states[first:first + steps]


def cost_per_step(law: str, compensation: str, kernel: str, states: np.ndarray, repeats: int) -> float:
    p = PlantParameters()
    rows = [tuple(float(v) for v in x) for x in states]
    best = float("inf")
    for _ in range(repeats):
        controller = make_controller(law, p, "paper")
        if kernel == COMPILED_LAW:
            controller.law_kernel = "compiled"
        plant_kernel = "compiled" if kernel == COMPILED_LAW else kernel
        comp = DelayCompensator(controller, compensation, delay_steps=1,
                                substeps=SUBSTEPS, period=1.0 / RATE_HZ, nominal=p, kernel=plant_kernel)
        comp.reset(rows[0], 0.0)
        comp.step(0.0, rows[0], 1.0 / RATE_HZ)  # compile or load numba's cache outside the timing
        comp.reset(rows[0], 0.0)
        started = time.perf_counter()
        for k, x in enumerate(rows):
            comp.step(k / RATE_HZ, x, 1.0 / RATE_HZ)
        best = min(best, (time.perf_counter() - started) / len(rows))
    return best * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--json", type=Path, default=None, help="write the figures as JSON here too")
    parser.add_argument("--markdown", type=Path, default=None, help="write the table as Markdown here too")
    args = parser.parse_args()
    if args.repeats < 1 or args.steps < 10:
        print("bench_compensation: error: --repeats >= 1 and --steps >= 10", file=sys.stderr)
        return 2
    load_before = os.getloadavg()
    steal0, total0 = steal_ticks()
    states = recorded_states(args.steps)
    figures: dict[str, dict[str, dict[str, float]]] = {}
    print(f"delay compensator, us per control step (1 kHz, d = 1, {SUBSTEPS} substeps, paper gains, "
          f"road estimate wheel; best of {args.repeats} x {args.steps} steps on the bump)")
    for law in LAWS:
        figures[law] = {}
        for compensation in COMPENSATIONS:
            # none predicts nothing: only the law's kernel matters
            kernels = ("python", COMPILED_LAW) if compensation == "none" else (*KERNELS, COMPILED_LAW)
            figures[law][compensation] = {k: cost_per_step(law, compensation, k, states, args.repeats)
                                          for k in kernels}
            cells = "   ".join(f"{k} {v:7.1f} us" for k, v in figures[law][compensation].items())
            print(f"   {law:22s} {compensation:9s} {cells}", flush=True)
    steal1, total1 = steal_ticks()
    load_after = os.getloadavg()
    steal = (steal1 - steal0) / max(1, total1 - total0)
    print(f"   load average {load_before[0]:.2f} before, {load_after[0]:.2f} after; "
          f"steal {100 * steal:.1f} %")
    result: dict[str, Any] = {"rate_hz": RATE_HZ, "substeps": SUBSTEPS, "delay_steps": 1,
                              "us_per_step": figures, "load_average": [load_before[0], load_after[0]],
                              "steal_share": steal, "command": " ".join(["benchmarks/bench_compensation.py",
                                                                         *sys.argv[1:]])}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    if args.markdown:
        lines = [
            "# Delay compensator cost per control step",
            "",
            f"`python {result['command']}`: us per `DelayCompensator.step` at 1 kHz, d = 1, "
            f"{SUBSTEPS} substeps, paper gains, road estimate `wheel`, on the states of a recorded bump "
            f"run; best of {args.repeats} passes of {args.steps} steps. Load average {load_before[0]:.2f} "
            f"before, {load_after[0]:.2f} after, steal {100 * steal:.1f} % over the run. A 1 kHz period "
            "is 1000 us for the whole round trip (state to the controller, the law, command back).",
            "",
            "Columns: the prediction's integrator (python: the pure-Python plant; compiled: the plant's "
            "numba kernels) with the law's Python code; *compiled law*: `law_kernel=compiled`, the law "
            "(and with predictor/profile the whole period: prediction and the law's evaluations) in one "
            "numba call, the same commands bit for bit.",
            "",
            "| law | none | none (compiled law) | predictor (python) | predictor (compiled) "
            "| predictor (compiled law) | profile (python) | profile (compiled) | profile (compiled law) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for law, by in figures.items():
            cells = [by["none"]["python"], by["none"][COMPILED_LAW]]
            for compensation in ("predictor", "profile"):
                cells += [by[compensation][k] for k in (*KERNELS, COMPILED_LAW)]
            lines.append(f"| {law} | " + " | ".join(f"{v:.0f}" for v in cells) + " |")
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
