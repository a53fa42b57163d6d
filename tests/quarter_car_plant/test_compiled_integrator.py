"""The compiled batch kernel (numba): the numpy kernel's and the scalar plant's numbers, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from quarter_car_plant import compiled_integrator, plant
from quarter_car_plant.batch_integrator import StackedHoldIntegrator
from quarter_car_plant.compiled_integrator import CompiledHoldIntegrator
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import BatchQuarterCarPlant, StackedParameters, integrate_hold, resolve_kernel
from road_profile.profiles import CosineBump
from suspension_controllers.registry import make_controller
from suspension_sim.batch import simulate_batch


def varied_parameters(rng: np.random.Generator, n: int) -> list[PlantParameters]:
    """Every per-member parameter the kernel reads, each scaled on its own."""
    nominal = PlantParameters()
    names = ("m_b", "m_us", "k_a", "c_a", "k_t", "area", "gamma", "beta", "alpha", "tau")
    return [nominal.replace(**{name: getattr(nominal, name) * rng.uniform(0.8, 1.25) for name in names})
            for _ in range(n)]


def random_block(rng: np.random.Generator, params: StackedParameters) -> tuple[np.ndarray, np.ndarray]:
    n, lim = params.size, params.spool_limit
    y = np.empty((6, n))
    y[:4] = rng.uniform(-0.05, 0.05, (4, n))
    y[4] = rng.uniform(-1.2, 1.2, n) * params.p_s * params.mu  # also |P_L| > P_s: reversed flow
    y[5] = rng.uniform(-1.0, 1.0, n) * lim
    u = rng.uniform(-1.5, 1.5, n) * lim
    # on a stop and pushed outward, on it and released, arriving at one, leaving one, at zero
    y[5, :7] = [lim, -lim, lim, 0.99 * lim, -0.995 * lim, lim * (1 - 1e-12), 0.0]
    u[:7] = [1.5 * lim, -1.2 * lim, 0.0, 2.0 * lim, -3.0 * lim, -lim, 0.5 * lim]
    return y, u


def test_compiled_kernel_gives_the_numpy_kernel_and_the_scalar_plant_bit_for_bit():
    rng = np.random.default_rng(5)
    members = varied_parameters(rng, 96)
    params = StackedParameters(members)
    compiled, numpy_kernel = CompiledHoldIntegrator(params, 10), StackedHoldIntegrator(params, 10)
    for _ in range(4):
        y, u = random_block(rng, params)
        r0, r_rate = rng.uniform(-0.05, 0.05, params.size), rng.uniform(-1.0, 1.0, params.size)
        with np.errstate(all="ignore"):
            got = compiled.integrate(y, u, r0, r_rate, 1e-3)
            np.testing.assert_array_equal(got, numpy_kernel.integrate(y, u, r0, r_rate, 1e-3))
        for i in (0, 1, 3, 4, 50):
            alone = integrate_hold(tuple(y[:, i]), u[i], r0[i], r_rate[i], 1e-3, 10, members[i])
            # integrate_hold also clips the spool onto the stop; the batch plant does that after
            np.testing.assert_array_equal(got[:5, i], alone[:5])
    assert got[5, 0] == params.spool_limit  # the stop really held a pushed spool


def test_compiled_kernel_leaves_its_input_alone_and_takes_scalars_or_arrays():
    params = StackedParameters([PlantParameters()] * 3)
    y = np.zeros((6, 3))
    y[4] = 1e6 * params.mu
    before = y.copy()
    kernel = CompiledHoldIntegrator(params, 4)
    a = kernel.integrate(y, 0.001, 0.01, 0.2, 1e-3)
    b = kernel.integrate(y, np.full(3, 0.001), np.full(3, 0.01), np.full(3, 0.2), 1e-3)
    np.testing.assert_array_equal(y, before)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, before)


@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_each_kernel_flags_a_diverging_member_without_raising(kernel):
    batch = BatchQuarterCarPlant([PlantParameters()] * 3, allow_divergence=True, kernel=kernel)
    batch.step(np.array([0.0, 1e308, 0.0]), 1e-3)  # x6' overflows: inf, then inf - inf in the field
    assert batch.diverged.tolist() == [False, True, False]
    assert np.all(np.isfinite(batch.state))


def test_simulate_batch_gives_the_same_run_with_either_kernel():
    members = varied_parameters(np.random.default_rng(8), 6)
    runs = [simulate_batch(make_controller("adaptive_ii"), CosineBump(start=0.02, duration=0.1),
                           members, duration=0.15, kernel=kernel) for kernel in ("numpy", "compiled")]
    for name in ("states", "u", "body_acceleration", "theta_hat"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name), err_msg=name)
    assert np.max(np.abs(runs[0].states[:, :, 5])) > 0.0  # the valve moved: a run worth comparing


def test_kernel_choice_is_validated_and_auto_prefers_the_compiled_one():
    assert resolve_kernel("auto") == "compiled"  # numba is in requirements.txt
    assert BatchQuarterCarPlant([PlantParameters()]).kernel == "compiled"
    assert BatchQuarterCarPlant([PlantParameters()], kernel="numpy").kernel == "numpy"
    with pytest.raises(ValueError, match=r"batch kernel must be one of auto, numpy, compiled, got 'fast'"):
        BatchQuarterCarPlant([PlantParameters()], kernel="fast")


def test_without_numba_auto_falls_back_and_compiled_says_what_is_missing(monkeypatch):
    monkeypatch.setattr(compiled_integrator, "available", lambda: False)
    assert plant.resolve_kernel("auto") == "numpy"
    assert BatchQuarterCarPlant([PlantParameters()]).kernel == "numpy"
    with pytest.raises(RuntimeError, match=r"needs numba \(pip install numba\)"):
        BatchQuarterCarPlant([PlantParameters()], kernel="compiled")
