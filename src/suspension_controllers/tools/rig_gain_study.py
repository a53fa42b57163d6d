"""Sample-rate and delay study behind the ``rig_1khz`` gain set (docs/controllers.md).

Each run is the simplest digital loop: at t_k the plant state x_k goes to the controller,
u_k = step(t_k, x_k, dt), and the plant (QuarterCarPlant, RK4 with 10 substeps) integrates
over [t_k, t_k + dt] with the command held (ZOH) -- or, with ``delay=1``, with u_{k-1} (one
extra sample of transport delay). The road is the paper's bump, r = a (1 - cos 8 pi t) for
0.5 <= t <= 0.75 s, a = 0.04 m, held first-order between samples with its exact rate.

A run is *stable* when it neither diverges nor leaves the +-8 cm travel band, and the body
acceleration has died out in the last 0.5 s (RMS below 2 % of the peak). Adaptive laws start
from thetahat(0) = 1.1 theta* (the paper's case 4).

Usage (repository root, PYTHONPATH with src/quarter_car_plant and src/suspension_controllers)::

    python src/suspension_controllers/tools/rig_gain_study.py             # the table in the docs
    python src/suspension_controllers/tools/rig_gain_study.py --sweep     # the candidate sweep
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.model import outputs
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from suspension_controllers.base import ControllerDivergedError
from suspension_controllers.registry import make_controller

LAWS = ("backstepping", "ii", "adaptive_ii", "adaptive_backstepping")
BUMP_HEIGHT = 0.04  # a [m]
T_END = 3.0


def bump(t: float) -> tuple[float, float]:
    """The paper's road: height [m] and its exact rate [m/s]."""
    if 0.5 <= t <= 0.75:
        w = 8.0 * math.pi
        return BUMP_HEIGHT * (1.0 - math.cos(w * t)), BUMP_HEIGHT * w * math.sin(w * t)
    return 0.0, 0.0


@dataclass(frozen=True)
class RunResult:
    law: str
    gains: str
    rate_hz: float
    delay: int
    stable: bool
    reason: str
    max_travel: float  # max |x1 - x3| [m]
    peak_accel: float  # max |x2'| [m/s^2]
    tail_rms_accel: float  # RMS of x2' over the last 0.5 s [m/s^2]
    spool_on_stop: float  # fraction of samples with the spool on its stop


def run(
    law: str,
    gain_set: str = "paper",
    rate_hz: float = 1000.0,
    delay: int = 0,
    plant_params: PlantParameters | None = None,
    t_end: float = T_END,
    label: str | None = None,
    **overrides: float,
) -> RunResult:
    params = plant_params or PlantParameters()
    ctrl = make_controller(law, params, gain_set, **overrides)
    dt = 1.0 / rate_hz
    n = int(round(t_end * rate_hz))
    plant = QuarterCarPlant(params, substeps=10)
    x = plant.state
    ctrl.reset(x, theta_hat=1.1 * params.theta if ctrl.adaptive else None)
    pending = [0.0] * delay
    travel = np.zeros(n)
    accel = np.zeros(n)
    on_stop = np.zeros(n, dtype=bool)
    reason = ""
    for k in range(n):
        t = k * dt
        r0, r_rate = bump(t)
        try:
            u = ctrl.step(t, x, dt)
        except ControllerDivergedError as exc:
            reason = str(exc)
            break
        pending.append(u)
        applied = pending.pop(0)
        if not math.isfinite(applied) or abs(applied) > 1e6:
            reason = f"command {applied:.3g} m at t={t:.3f} s"
            break
        try:
            x = plant.step(applied, dt, r0, r_rate)
        except PlantDivergedError as exc:
            reason = str(exc)
            break
        out = outputs(x, params)
        travel[k], accel[k], on_stop[k] = out.suspension_travel, out.body_acceleration, out.spool_on_stop
        if abs(out.suspension_travel) > 0.5:
            reason = f"travel {out.suspension_travel:.3g} m at t={t:.3f} s"
            break
    tail = accel[n - int(0.5 * rate_hz) :]
    peak = float(np.max(np.abs(accel)))
    tail_rms = float(np.sqrt(np.mean(tail**2)))
    max_travel = float(np.max(np.abs(travel)))
    if not reason and max_travel > params.travel_limit:
        reason = f"travel {max_travel * 100:.1f} cm > {params.travel_limit * 100:.0f} cm"
    if not reason and tail_rms > 0.02 * peak:
        reason = f"still oscillating: tail RMS {tail_rms:.3g} m/s^2 (peak {peak:.3g})"
    return RunResult(
        law, label or gain_set, rate_hz, delay, not reason, reason or "ok", max_travel, peak, tail_rms,
        float(np.mean(on_stop)),
    )


def row(r: RunResult) -> str:
    return (
        f"| {r.law} | {r.gains} | {r.rate_hz / 1000:g} kHz | {r.delay} | {'yes' if r.stable else '**no**'} "
        f"| {r.max_travel * 100:.2f} | {r.peak_accel:.2f} | {r.spool_on_stop * 100:.1f} | {r.reason} |"
    )


HEADER = (
    "| law | gains | rate | extra delay [samples] | stable | max travel [cm] | peak x2' [m/s^2] "
    "| spool on stop [%] | note |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
)

CONDITIONS = ((10000.0, 0), (1000.0, 0), (1000.0, 1))


def table(gain_sets: tuple[str, ...] = ("paper", "rig_1khz")) -> list[RunResult]:
    results = []
    for gain_set in gain_sets:
        for law in LAWS:
            for rate, delay in CONDITIONS:
                results.append(run(law, gain_set, rate, delay))
                print(row(results[-1]), flush=True)
    return results


def sweep() -> None:
    """Candidate gains at 1 kHz with one sample of delay (the hard case), per law family."""
    print(HEADER)
    for c in (200.0, 100.0, 75.0, 50.0, 35.0, 25.0):
        gains = {"c1": c, "c2": c, "c3": c, "c4": c}
        for law in ("backstepping", "adaptive_ii", "adaptive_backstepping"):
            print(row(run(law, "paper", 1000.0, 1, label=f"c1..c4={c:g}", **gains)), flush=True)
    for c in (200.0, 100.0, 50.0):
        for p in (1200.0, 600.0, 300.0, 200.0, 150.0, 100.0):
            gains = {"c1": c, "c2": c, "p1": p, "p2": p}
            print(row(run("ii", "paper", 1000.0, 1, label=f"c1,c2={c:g} p1,p2={p:g}", **gains)), flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", action="store_true", help="sweep candidate gains (1 kHz, 1 sample delay)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    if args.sweep:
        sweep()
    else:
        print(HEADER)
        table()
    print(f"\n({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
