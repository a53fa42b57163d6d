"""Sample-rate and delay study behind the ``rig_1khz`` gain set (docs/controllers.md).

Each run is the simplest digital loop: at t_k the plant state x_k goes to the controller,
u_k = step(t_k, x_k, dt), and the plant (QuarterCarPlant, RK4 with 10 substeps) integrates
over [t_k, t_k + dt] with the command held (ZOH) -- or, with one sample of extra delay, with
u_{k-1}. The road is the paper's bump, r = a (1 - cos 8 pi t) for 0.5 <= t <= 0.75 s,
a = 0.04 m, held first-order between samples with its exact rate. 0 to 3 s.

A run is *stable* when it neither diverges nor leaves the +-8 cm travel band and the body
acceleration has died out in the last 0.5 s (RMS below 2 % of its peak). Adaptive laws start
from thetahat(0) = 1.1 theta* unless stated (the paper's case 4).

The small-signal table linearises the sampled loop (plant over one hold interval, the law,
its filter update and the delay line) at the origin by central differences and reports the
slowest decay rate -ln|lambda|/dt of the modes that depend on the gains (the filter pole at
-eps0 is left out), worst over plant alpha x0.95, x1, x1.05 with the law on the nominal alpha.
At the origin an adaptive law behaves like backstepping with its estimate frozen.

Usage (repository root, PYTHONPATH with src/quarter_car_plant and src/suspension_controllers)::

    python src/suspension_controllers/tools/rig_gain_study.py            # the docs' tables (~1 min)
    python src/suspension_controllers/tools/rig_gain_study.py --sweep    # the candidate grid (~5 min)
    python src/suspension_controllers/tools/rig_gain_study.py --literal  # b3 = b4 = 0.01 (~1 min)
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from quarter_car_plant.elementwise import SCALAR
from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.model import from_scaled, outputs
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant, integrate_hold
from suspension_controllers import generated_laws
from suspension_controllers.backstepping import backstepping_terms
from suspension_controllers.base import ControllerDivergedError
from suspension_controllers.registry import make_controller, make_gains

LAWS = ("backstepping", "ii", "adaptive_ii", "adaptive_backstepping")
BUMP_HEIGHT = 0.04  # a [m]
T_END = 3.0
NOMINAL = PlantParameters()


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
    case: str
    stable: bool
    reason: str
    max_travel: float  # max |x1 - x3| [m]
    peak_accel: float  # max |x2'| [m/s^2]
    max_force: float  # max |A x5| [N]
    spool_on_stop: float  # fraction of samples with the spool on its stop


def run(
    law: str,
    gain_set: str = "paper",
    rate_hz: float = 1000.0,
    delay: int = 0,
    alpha_scale: float = 1.0,
    theta0_scale: float = 1.1,
    label: str | None = None,
    **overrides: float,
) -> RunResult:
    """One closed-loop bump run; the controller believes the nominal plant."""
    plant_params = NOMINAL.with_alpha_scale(alpha_scale)
    ctrl = make_controller(law, NOMINAL, gain_set, **overrides)
    dt = 1.0 / rate_hz
    n = int(round(T_END * rate_hz))
    plant = QuarterCarPlant(plant_params, substeps=10)
    x = plant.state
    ctrl.reset(x, theta_hat=theta0_scale * plant_params.theta if ctrl.adaptive else None)
    pending = [0.0] * delay
    travel, accel, force = np.zeros(n), np.zeros(n), np.zeros(n)
    on_stop = np.zeros(n, dtype=bool)
    reason = ""
    for k in range(n):
        t = k * dt
        r0, r_rate = bump(t)
        try:
            pending.append(ctrl.step(t, x, dt))
            x = plant.step(pending.pop(0), dt, r0, r_rate)
        except (ControllerDivergedError, PlantDivergedError) as exc:
            reason = f"diverged: {str(exc)[:70]}"
            break
        except ValueError as exc:  # a non-finite command reaches the plant
            reason = f"diverged: {str(exc)[:70]}"
            break
        out = outputs(x, plant_params)
        travel[k], accel[k], force[k] = out.suspension_travel, out.body_acceleration, plant_params.area * x[4]
        on_stop[k] = out.spool_on_stop
        if abs(out.suspension_travel) > 0.5:
            reason = f"diverged: travel {out.suspension_travel:.3g} m at t={t:.3f} s"
            break
    tail = accel[n - int(0.5 * rate_hz) :]
    peak = float(np.max(np.abs(accel)))
    tail_rms = float(np.sqrt(np.mean(tail**2)))
    max_travel = float(np.max(np.abs(travel)))
    if not reason and max_travel > plant_params.travel_limit:
        reason = f"travel {max_travel * 100:.1f} cm > {plant_params.travel_limit * 100:.0f} cm"
    if not reason and tail_rms > 0.02 * peak:
        reason = f"still oscillating: last 0.5 s RMS x2' {tail_rms:.3g} m/s^2"
    case = f"alpha x{alpha_scale:g}" + (f", thetahat(0) = {theta0_scale:g} theta*" if ctrl.adaptive else "")
    return RunResult(
        law, label or gain_set, rate_hz, delay, case, not reason, reason or "ok", max_travel, peak,
        float(np.max(np.abs(force))), float(np.mean(on_stop)),
    )


HEADER = (
    "| law | gains | rate | extra delay | case | stable | max travel [cm] | peak x2' [m/s^2] "
    "| max force [kN] | spool on stop [%] | note |\n"
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
)


def row(r: RunResult) -> str:
    if r.reason.startswith("diverged"):
        numbers = "- | - | - | -"
    else:
        numbers = (
            f"{r.max_travel * 100:.2f} | {r.peak_accel:.1f} | {r.max_force / 1000:.2f} "
            f"| {r.spool_on_stop * 100:.1f}"
        )
    return (
        f"| {r.law} | {r.gains} | {r.rate_hz / 1000:g} kHz | {r.delay} | {r.case} "
        f"| {'yes' if r.stable else '**no**'} | {numbers} | {r.reason} |"
    )


# --- small-signal analysis ------------------------------------------------------------------


def sampled_loop_jacobian(
    law: str, gain_set: str, dt: float, delay: int, theta_scale: float = 1.0, **overrides: float
) -> np.ndarray:
    """Jacobian at the origin of one sample of the loop: (plant y, xb[, u_{k-1}]) -> next."""
    ctrl = make_controller(law, NOMINAL, gain_set, **overrides)
    theta = theta_scale * NOMINAL.theta

    def step(y: np.ndarray) -> np.ndarray:
        x = from_scaled(tuple(y[:6]), NOMINAL)
        ev = ctrl.evaluate(x, y[6], theta, SCALAR)
        xb, _ = ctrl.advance(x, y[6], theta, ev, dt, SCALAR)
        applied = y[7] if delay else ev.u
        y_next = integrate_hold(tuple(y[:6]), applied, 0.0, 0.0, dt, 10, NOMINAL)
        return np.array([*y_next, xb, *([ev.u] if delay else [])])

    n = 8 if delay else 7
    steps = np.array([1e-6, 1e-5, 1e-6, 1e-5, 1e-6, 1e-7, 1e-6, 1e-7])[:n]  # y5 = mu x5
    jac = np.zeros((n, n))
    for i in range(n):
        d = np.zeros(n)
        d[i] = steps[i]
        jac[:, i] = (step(d) - step(-d)) / (2.0 * steps[i])
    return jac


def decay_rates(
    law: str, gain_set: str, dt: float, delay: int, theta_scale: float = 1.0, **kw: Any
) -> tuple[float, float]:
    """(slowest, slowest fast) decay rate [1/s] of the gain-dependent modes; < 0 is unstable.

    The filter pole (real, near -eps0) is left out. *Fast* modes are those with |rate| >= 150
    1/s (what the hold and the delay threaten); the slowest mode is usually the wheel hop.
    """
    eps0 = make_gains(law, gain_set, **kw).eps0
    lam = np.linalg.eigvals(sampled_loop_jacobian(law, gain_set, dt, delay, theta_scale, **kw))
    lam = lam[np.abs(lam) > 1e-300]
    rates = np.log(lam.astype(complex)) / dt
    filter_pole = (np.abs(rates.imag) < 1e-6) & (np.abs(rates.real + eps0) < 0.3 * eps0)
    rates = rates[~filter_pole]
    fast = rates[np.abs(rates) >= 150.0]
    return float(-rates.real.max()), float(-fast.real.max()) if fast.size else math.inf


# plant alpha x1.05, x1, x0.95 seen by a law that believes the nominal alpha
THETA_SCALES = (1.0 / 1.05, 1.0, 1.0 / 0.95)


def small_signal_table() -> None:
    print("| law | gains | rate | extra delay | slowest mode [1/s] | slowest fast mode [1/s] |")
    print("| --- | --- | --- | --- | --- | --- |")
    for law in ("backstepping", "ii"):
        for gain_set in ("paper", "rig_1khz"):
            for rate, delay in ((10000.0, 0), (1000.0, 0), (1000.0, 1)):
                rates = [decay_rates(law, gain_set, 1.0 / rate, delay, s) for s in THETA_SCALES]
                worst = np.min(rates, axis=0)
                text = " | ".join(f"{r:.1f}" if r > 0 else f"**{r:.1f}**" for r in worst)
                print(f"| {law} | {gain_set} | {rate / 1000:g} kHz | {delay} | {text} |", flush=True)


# --- tables ---------------------------------------------------------------------------------

CONDITIONS = ((10000.0, 0), (1000.0, 0), (1000.0, 1))


def bump_table() -> None:
    print(HEADER)
    for gain_set in ("paper", "rig_1khz"):
        for law in LAWS:
            for rate, delay in CONDITIONS:
                print(row(run(law, gain_set, rate, delay)), flush=True)


def robustness_table() -> None:
    print(HEADER)
    for delay in (0, 1):
        for law in ("backstepping", "ii"):
            for alpha in (0.95, 1.05):
                print(row(run(law, "rig_1khz", 1000.0, delay, alpha_scale=alpha)), flush=True)
        for law in ("adaptive_ii", "adaptive_backstepping"):
            print(row(run(law, "rig_1khz", 1000.0, delay, theta0_scale=0.9)), flush=True)


def passive_table() -> None:
    print(HEADER)
    for gain_set in ("paper", "rig_1khz"):
        for rate, delay in CONDITIONS:
            print(row(run("zero_force", gain_set, rate, delay)), flush=True)


BATTERY_BACKSTEPPING = (
    *(("backstepping", alpha, 1.0) for alpha in (0.95, 1.0, 1.05)),
    *((law, 1.0, theta0) for law in ("adaptive_ii", "adaptive_backstepping") for theta0 in (0.9, 1.1)),
)
BATTERY_II = tuple(("ii", alpha, 1.0) for alpha in (0.95, 1.0, 1.05))


def battery(cases: tuple[tuple[str, float, float], ...], **gains: float) -> str:
    """A candidate on the paper's cases 1-5 at 1 kHz, with and without one sample of delay."""
    runs = [
        run(law, "paper", 1000.0, delay, alpha_scale=alpha, theta0_scale=theta0, **gains)
        for law, alpha, theta0 in cases
        for delay in (0, 1)
    ]
    stable = [r for r in runs if r.stable]
    worst = (
        f"{max(r.max_travel for r in stable) * 100:.1f} | {max(r.peak_accel for r in stable):.0f} "
        f"| {max(r.spool_on_stop for r in stable) * 100:.0f}"
        if stable
        else "- | - | -"
    )
    return f"{len(stable)}/{len(runs)} | {worst}"


def sweep() -> None:
    """The candidate grid; every candidate runs the paper's cases at 1 kHz, delay 0 and 1."""
    print("| law family | eps0 | c1 = c2 | c3 = c4 or p1 = p2 | stable runs | max travel [cm] "
          "| max peak x2' [m/s^2] | max spool on stop [%] |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for eps0 in (1.5, 5.0, 10.0):
        for c12 in (30.0, 50.0, 100.0, 200.0):
            gains = {"eps0": eps0, "c1": c12, "c2": c12, "c3": 200.0, "c4": 200.0}
            result = battery(BATTERY_BACKSTEPPING, **gains)
            print(f"| backstepping, adaptive | {eps0:g} | {c12:g} | 200 | {result} |", flush=True)
    for eps0 in (1.5, 10.0):
        for c12 in (50.0, 200.0):
            for p in (300.0, 400.0, 1200.0):
                gains = {"eps0": eps0, "c1": c12, "c2": c12, "p1": p, "p2": p}
                print(f"| ii | {eps0:g} | {c12:g} | {p:g} | {battery(BATTERY_II, **gains)} |", flush=True)


def literal_study() -> None:
    """How stiff b3 = b4 = 0.01 makes the loop: b h^2 along the b = 0 trajectory, and runs."""
    ctrl = make_controller("backstepping", NOMINAL, "paper")
    literal = make_gains("backstepping", "paper_literal")
    plant = QuarterCarPlant(NOMINAL, substeps=10)
    dt = 1e-4
    x = plant.state
    ctrl.reset(x)
    d3, d4 = [], []
    for k in range(int(T_END / dt)):
        t = k * dt
        # h4 depends on b3 (through alpha3): evaluate the literal law's h3, h4 on the b = 0 run
        bt = backstepping_terms(tuple(x.tolist()), ctrl.internal_state()["xb_next"], NOMINAL.theta,
                                literal, NOMINAL, SCALAR, generated_laws)
        d3.append(literal.b3 * bt.h3**2)
        d4.append(literal.b4 * bt.h4**2)
        x = plant.step(ctrl.step(t, x, dt), dt, *bump(t))
    for name, values in (("b3 h3^2", d3), ("b4 h4^2", d4)):
        v = np.array(values)
        print(f"| {name} [1/s], b = 0.01 | {v.min():.3g} | {np.median(v):.3g} | {v.max():.3g} |")
    print(HEADER)
    for rate in (1000.0, 10000.0, 100000.0):
        for law in ("backstepping", "adaptive_ii", "adaptive_backstepping"):
            print(row(run(law, "paper_literal", rate, 0, label="paper_literal")), flush=True)
            if rate >= 100000.0:
                break


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", action="store_true", help="the candidate gain grid at 1 kHz")
    parser.add_argument("--literal", action="store_true", help="measure b3 = b4 = 0.01")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    if args.sweep:
        sweep()
    elif args.literal:
        literal_study()
    else:
        print("### Bump runs, paper and rig_1khz gains\n")
        bump_table()
        print("\n### rig_1khz robustness at 1 kHz\n")
        robustness_table()
        print("\n### Small-signal decay rates of the sampled loop\n")
        small_signal_table()
        print("\n### Passive (zero-force) law\n")
        passive_table()
    print(f"\n({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
