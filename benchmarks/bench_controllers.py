"""Per-call cost of each control law: one Controller.step on floats, and on a batch of N.

Run from the repository root (with the packages importable, e.g. after scripts/setup.sh or with
PYTHONPATH=src/quarter_car_plant:src/suspension_controllers):

    python benchmarks/bench_controllers.py [--batch 1000]

Prints microseconds per call (best of 5 repeats): ``step`` is what a 1 kHz loop pays per sample
(law + internal-state update + input checks), ``evaluate`` the law alone. The batch path is
measured with the generated terms on numpy and, where numba is installed, compiled.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np

from quarter_car_plant import compiled_integrator
from quarter_car_plant.elementwise import SCALAR
from suspension_controllers.registry import CONTROLLERS, make_controller

STATE = (0.012, 0.3, 0.004, -0.4, 2.0e6, 0.002)


def per_call(fn, number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1000, help="batch size N for the array path")
    parser.add_argument("--number", type=int, default=5000, help="calls per repeat (float path)")
    args = parser.parse_args()
    batch = np.tile(np.array(STATE), (args.batch, 1))
    kernels = ["numpy", "compiled"] if compiled_integrator.available() else ["numpy"]
    columns = " | ".join(f"step, batch N={args.batch}, {k} terms [us per member]" for k in kernels)
    print(f"| law | step, float [us] | evaluate, float [us] | {columns} |")
    print("| --- | --- | --- |" + " --- |" * len(kernels))
    for name in CONTROLLERS:
        ctrl = make_controller(name)
        ctrl.reset(STATE)
        step = per_call(lambda c=ctrl: c.step(0.0, STATE, 1e-3), args.number)
        xb, est = ctrl.internal_state()["xb_next"], ctrl.params.theta
        evaluate = per_call(lambda c=ctrl, xb=xb, est=est: c.evaluate(STATE, xb, est, SCALAR), args.number)
        per_member = []
        for kernel in kernels:  # Controller.batch_kernel: how the generated terms run on arrays
            vec = make_controller(name)
            vec.batch_kernel = kernel
            vec.reset(batch)
            vec.step(0.0, batch, 1e-3)  # the first compiled call loads (or compiles) the loop
            step_batch = per_call(lambda c=vec: c.step(0.0, batch, 1e-3), max(1, args.number // 50))
            per_member.append(f"{step_batch * 1e6 / args.batch:.3f}")
        print(f"| {name} | {step * 1e6:.1f} | {evaluate * 1e6:.1f} | {' | '.join(per_member)} |")

if __name__ == "__main__":
    main()
