"""The compiled single plant (numba_rk4_kernel.single_hold_interval): the Python plant's states, bit for bit.

Every comparison is np.array_equal / exact tuple equality: the compiled hold interval must do
the scalar plant's floating-point operations in its order (re-associating one product in the
kernel fails these tests), so bags still equal the offline simulator exactly.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from quarter_car_plant import compiled_integrator, plant
from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.model import to_scaled
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant, integrate_hold, integrate_profile, resolve_plant_kernel
from quarter_car_plant.sampled_plant import SampledPlant
from road_profile.profiles import CosineBump
from suspension_controllers.registry import make_controller
from suspension_sim.simulator import simulate

NOMINAL = PlantParameters()
# every field the kernel reads (travel_limit is only reported, never integrated)
KERNEL_FIELDS = [f.name for f in dataclasses.fields(PlantParameters) if f.name != "travel_limit"]


def random_cases(rng: np.random.Generator, p: PlantParameters, n: int) -> list[tuple]:
    """(scaled state, u, r0, r_rate) tuples: random, plus the spool's stop and |P_L| > P_s."""
    lim = p.spool_limit
    cases = []
    for _ in range(n):
        x = [*rng.uniform(-0.05, 0.05, 2), *rng.uniform(-0.05, 0.05, 2),
             rng.uniform(-1.3, 1.3) * p.p_s,  # beyond +-P_s too: reversed flow, w3 switches branch
             rng.uniform(-1.0, 1.0) * lim]
        cases.append((to_scaled(x, p), rng.uniform(-1.5, 1.5) * lim, rng.uniform(-0.05, 0.05),
                      rng.uniform(-2.0, 2.0)))
    # spool pushed onto its stop, sitting on it pushed outward, released from it, leaving it,
    # arriving from just inside, at zero with |P_L| > P_s (sgn(0) = 0), all with a moving road
    stop_cases = [
        (0.99 * lim, 2.0 * lim, 0.5 * p.p_s), (lim, 1.5 * lim, 0.2 * p.p_s), (-lim, -1.2 * lim, -1.1 * p.p_s),
        (lim, 0.0, 1.2 * p.p_s), (-lim, lim, 0.0), (lim * (1 - 1e-12), 3.0 * lim, -0.3 * p.p_s),
        (-0.995 * lim, -3.0 * lim, 1.05 * p.p_s), (0.0, 0.5 * lim, 1.3 * p.p_s), (0.0, 0.0, -1.3 * p.p_s),
    ]
    for x6, u, p_l in stop_cases:
        x = [0.01, -0.2, 0.002, 0.3, p_l, x6]
        cases.append((to_scaled(x, p), u, 0.01, -0.7))
    return cases


def compiled_hold(p: PlantParameters):
    """The compiled hold interval as integrate_hold's signature (tuple in, tuple out)."""
    hold = compiled_integrator.single_plant_hold()
    vector = compiled_integrator.single_plant_parameters(p)

    def run(y, u, r0, r_rate, dt, substeps):
        return hold(*y, u, r0, r_rate, dt, substeps, vector)

    return run


def compiled_profile(p: PlantParameters):
    """The compiled profile interval as integrate_profile's signature."""
    profile = compiled_integrator.single_plant_profile()
    vector = compiled_integrator.single_plant_parameters(p)

    def run(y, commands, r0, r_rate, dt):
        return profile(*y, np.array(commands, dtype=float), r0, r_rate, dt, vector)

    return run


@pytest.mark.parametrize("field", KERNEL_FIELDS)
def test_each_parameter_varied_alone_gives_the_python_interval_bit_for_bit(field):
    rng = np.random.default_rng(abs(hash(field)) % 2**32)
    for scale in (0.8, 1.25):
        p = NOMINAL.replace(**{field: getattr(NOMINAL, field) * scale})
        run, run_profile = compiled_hold(p), compiled_profile(p)
        lim = p.spool_limit
        for y, u, r0, r_rate in random_cases(rng, p, 40):
            for dt, substeps in ((1e-3, 10), (5e-5, 1), (2e-3, 3)):
                expected = integrate_hold(y, u, r0, r_rate, dt, substeps, p)
                got = run(y, u, r0, r_rate, dt, substeps)
                assert np.array_equal(np.array(got), np.array(expected)), (field, scale, y, u, dt, substeps)
                # a profile around u: sub-commands onto, along and off the stop
                commands = tuple(u + v for v in rng.uniform(-1.0, 1.0, substeps) * lim)
                expected = integrate_profile(y, commands, r0, r_rate, dt, p)
                got = run_profile(y, commands, r0, r_rate, dt)
                assert np.array_equal(np.array(got), np.array(expected)), (field, scale, y, commands, dt)


def test_the_stop_cases_really_reach_every_branch():
    """Guards the cases above: the stop holds, releases, and |P_L| > P_s reverses the flow."""
    p = NOMINAL
    lim = p.spool_limit
    pushed = integrate_hold(to_scaled([0, 0, 0, 0, 0.2 * p.p_s, lim], p), 1.5 * lim, 0.0, 0.0, 1e-3, 10, p)
    released = integrate_hold(to_scaled([0, 0, 0, 0, 0.2 * p.p_s, lim], p), 0.0, 0.0, 0.0, 1e-3, 10, p)
    arriving = integrate_hold(to_scaled([0, 0, 0, 0, 0.0, 0.99 * lim], p), 3.0 * lim, 0.0, 0.0, 1e-3, 10, p)
    assert pushed[5] == lim and released[5] < lim and arriving[5] == lim
    # reversed flow: with x6 > 0 and P_L > P_s the pressure falls (w3 < 0), below P_s it rises
    above = integrate_hold(to_scaled([0, 0, 0, 0, 1.2 * p.p_s, 0.5 * lim], p), 0.5 * lim, 0, 0, 1e-4, 1, p)
    below = integrate_hold(to_scaled([0, 0, 0, 0, 0.8 * p.p_s, 0.5 * lim], p), 0.5 * lim, 0, 0, 1e-4, 1, p)
    assert above[4] / p.mu < 1.2 * p.p_s and below[4] / p.mu > 0.8 * p.p_s


def test_many_random_steps_of_the_plant_are_equal_with_either_kernel():
    rng = np.random.default_rng(11)
    params = NOMINAL.with_alpha_scale(1.05).replace(tau=0.03, beta=2.0)
    plants = [QuarterCarPlant(params, [0.0, 0.1, 0.0, -0.1, 3e6, 0.002], 10, kernel=k)
              for k in ("python", "compiled")]
    assert [pl.kernel for pl in plants] == ["python", "compiled"]
    lim = params.spool_limit
    on_stop = 0
    for k in range(1500):
        # long pushes onto the stop, releases and random commands; a bumpy road with its rate
        u = [2.0 * lim, -2.0 * lim, rng.uniform(-1.5, 1.5) * lim][(k // 50) % 3]
        r0, r_rate = 0.03 * math.sin(k * 0.02), 0.6 * math.cos(k * 0.02)
        a, b = (pl.step(u, 1e-3, r0, r_rate) for pl in plants)
        assert np.array_equal(a, b), k
        on_stop += abs(a[5]) == lim
    assert plants[0].state_tuple() == plants[1].state_tuple()
    assert plants[0].t == plants[1].t
    assert on_stop > 100  # the run sat on the stop


def test_profile_steps_are_equal_with_either_kernel_and_a_constant_profile_is_a_held_command():
    rng = np.random.default_rng(12)
    lim = NOMINAL.spool_limit
    x0 = [0.0, 0.1, 0.0, -0.1, 9e6, 0.0]
    plants = [QuarterCarPlant(NOMINAL, x0, 10, kernel=k) for k in ("python", "compiled")]
    held = QuarterCarPlant(NOMINAL, x0, 10, kernel="python")
    for k in range(600):
        profile = tuple(rng.uniform(-2.0, 2.0, 10) * lim) if k % 3 else (0.6 * lim,) * 10
        r0, r_rate = 0.03 * math.sin(k * 0.02), 0.6 * math.cos(k * 0.02)
        a, b = (pl.step_profile(profile, 1e-3, r0, r_rate) for pl in plants)
        assert np.array_equal(a, b), k
        if k == 0:  # constant profile from the same state: the held command's state
            assert np.array_equal(a, held.step(0.6 * lim, 1e-3, r0, r_rate))
    with pytest.raises(ValueError, match="one sub-command per substep"):
        plants[1].step_profile((0.0,) * 9, 1e-3)


def test_the_simulator_and_the_sampled_plant_give_the_same_run_with_either_kernel():
    runs = {k: simulate(make_controller("backstepping", NOMINAL, "rig_1khz"), CosineBump(start=0.05), NOMINAL,
                        plant_alpha_scale=1.05, duration=0.4, delay_steps=1, plant_kernel=k)
            for k in ("python", "compiled")}
    for name in ("states", "u", "u_applied", "body_acceleration", "xb"):
        assert np.array_equal(getattr(runs["python"], name), getattr(runs["compiled"], name)), name
    assert runs["compiled"].settings.plant_kernel == "compiled"
    assert np.max(np.abs(runs["python"].states[:, 5])) > 1e-4  # the valve moved: a run worth comparing
    sampled = [SampledPlant(QuarterCarPlant(NOMINAL, kernel=k), 1000.0, 2) for k in ("python", "compiled")]
    for k in range(200):
        a, b = (s.advance(0.003 * math.sin(k / 7), 0.01, 0.2) for s in sampled)
        assert np.array_equal(a, b)


def test_divergence_is_reported_the_same_way_by_either_kernel():
    messages = []
    for kernel in ("python", "compiled"):
        pl = QuarterCarPlant(NOMINAL, kernel=kernel)
        with pytest.raises(PlantDivergedError) as info:
            pl.step(1e308, 1e-3)  # x6' overflows within the step
        messages.append(str(info.value))
        assert pl.t == 0.0
    assert messages[0] == messages[1]
    assert "became" in messages[0]


def test_parameters_replaced_after_construction_are_used():
    a, b = QuarterCarPlant(NOMINAL, kernel="python"), QuarterCarPlant(NOMINAL, kernel="compiled")
    b.step(0.001, 1e-3)
    a.step(0.001, 1e-3)
    a.params = b.params = NOMINAL.with_alpha_scale(0.9)
    for _ in range(20):
        assert np.array_equal(a.step(0.002, 1e-3, 0.01, 0.1), b.step(0.002, 1e-3, 0.01, 0.1))
    c = QuarterCarPlant(NOMINAL, kernel="python")
    c.step(0.001, 1e-3)
    for _ in range(20):
        c.step(0.002, 1e-3, 0.01, 0.1)
    assert not np.array_equal(c.state, a.state)  # the replaced parameters made a difference


def test_kernel_choice_is_validated_and_auto_prefers_the_compiled_one(monkeypatch):
    assert resolve_plant_kernel("auto") == "compiled"  # numba is in requirements.txt
    assert QuarterCarPlant().kernel == "compiled"
    assert QuarterCarPlant(kernel="python").kernel == "python"
    with pytest.raises(ValueError, match=r"plant kernel must be one of auto, python, compiled, got 'numpy'"):
        QuarterCarPlant(kernel="numpy")
    monkeypatch.setattr(compiled_integrator, "available", lambda: False)
    assert plant.resolve_plant_kernel("auto") == "python"
    assert QuarterCarPlant().kernel == "python"
    with pytest.raises(ValueError, match=r"compiled plant kernel needs numba \(pip install numba\)"):
        QuarterCarPlant(kernel="compiled")


FRESH_PROCESS = """
import json, time
t0 = time.perf_counter()
from quarter_car_plant.plant import QuarterCarPlant
from quarter_car_plant import numba_rk4_kernel
t1 = time.perf_counter()
p = QuarterCarPlant(kernel="compiled")
t2 = time.perf_counter()
p.step(0.001, 1e-3, 0.01, 0.2)
t3 = time.perf_counter()
p.step_profile((0.001,) * 10, 1e-3, 0.01, 0.2)
t4 = time.perf_counter()
kernels = (numba_rk4_kernel.single_hold_interval, numba_rk4_kernel.single_profile_interval)
print(json.dumps({"hits": [sum(k.stats.cache_hits.values()) for k in kernels],
                  "misses": [sum(k.stats.cache_misses.values()) for k in kernels],
                  "signatures": [len(k.signatures) for k in kernels],
                  "import": t1 - t0, "warm_up": t2 - t1, "first_step": t3 - t2, "first_profile": t4 - t3}))
"""


def test_a_new_process_loads_the_compiled_step_from_numba_cache():
    env = {**os.environ, "NUMBA_DISABLE_JIT": "0"}
    runs = []
    for _ in range(2):  # the first may compile (a new source version); the second must load
        out = subprocess.run([sys.executable, "-c", FRESH_PROCESS], capture_output=True, text=True,
                             env=env, timeout=60, check=True)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    second = runs[1]
    assert min(second["hits"]) >= 1 and second["misses"] == [0, 0], runs
    # one specialisation each, made by the constructor's warm-up: the steps compiled nothing new
    assert second["signatures"] == [1, 1], runs
    assert second["first_step"] < 0.01 and second["first_profile"] < 0.01, runs
