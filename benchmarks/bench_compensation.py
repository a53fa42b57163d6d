"""Benchmark of the delay compensator's cost per control step: what the controller node spends.

    python benchmarks/bench_compensation.py [--repeats 3] [--steps 600] [--json PATH] [--markdown PATH]

For every law (paper gains) and compensation (none, predictor, profile; road estimate "wheel",
the default), ``DelayCompensator.step`` at 1 kHz with d = 1 and 10 substeps on the states of a
recorded paper-bump run (0.3-0.9 s: the bump, where the laws work hardest), with the prediction
on the Python plant ("python") and on the compiled kernels ("compiled", the node's default where
numba is installed). Best of --repeats passes, in microseconds per step. The 1 kHz link leaves
one period (1000 us) for the state to reach the controller, the law and the command to come back:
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
from suspension_rig.simulator import simulate

LAWS = ("ii", "backstepping", "adaptive_ii", "adaptive_backstepping")
COMPENSATIONS = ("none", "predictor", "profile")
KERNELS = ("python", "compiled")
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
        comp = DelayCompensator(make_controller(law, p, "paper"), compensation, delay_steps=1,
                                substeps=SUBSTEPS, period=1.0 / RATE_HZ, nominal=p, kernel=kernel)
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
            kernels = ("python",) if compensation == "none" else KERNELS  # none predicts nothing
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
            "| law | none | predictor (python) | predictor (compiled) | profile (python) "
            "| profile (compiled) |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for law, by in figures.items():
            lines.append(f"| {law} | {by['none']['python']:.0f} | {by['predictor']['python']:.0f} | "
                         f"{by['predictor']['compiled']:.0f} | {by['profile']['python']:.0f} | "
                         f"{by['profile']['compiled']:.0f} |")
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
