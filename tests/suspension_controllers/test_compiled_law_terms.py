"""The compiled batch law terms (numba): the generated terms' values, for every law in a batch run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quarter_car_plant import compiled_integrator
from quarter_car_plant.elementwise import SCALAR, VECTOR
from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump
from suspension_controllers import compiled_law_terms, generated_laws
from suspension_controllers.compiled_law_terms import law_terms
from suspension_controllers.gains import (
    AdaptiveBacksteppingGains,
    BacksteppingGains,
    ImmersionInvarianceGains,
)
from suspension_controllers.registry import make_controller
from suspension_sim.batch import alpha_variations, simulate_batch

NOMINAL = PlantParameters()


def random_arguments(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """x1..x5, xb, w2, theta, phi0..phi3 over the ranges a bump run visits (and beyond)."""
    return [
        rng.uniform(-0.1, 0.1, n), rng.uniform(-1.0, 1.0, n), rng.uniform(-0.1, 0.1, n),
        rng.uniform(-1.0, 1.0, n), rng.uniform(-1e7, 1e7, n), rng.uniform(-0.1, 0.1, n),
        rng.uniform(-1e9, 1e9, n), NOMINAL.theta * rng.uniform(0.5, 1.5, n), rng.uniform(0.0, 2.0, n),
        rng.uniform(-50.0, 50.0, n), rng.uniform(-1e3, 1e3, n), rng.uniform(-1e5, 1e5, n),
    ]


def assert_close_to_scale(got, expected, rtol: float, what: str) -> None:
    """Each output against its own largest magnitude: the terms are sums that cancel."""
    for i, (a, b) in enumerate(zip(got, expected)):
        scale = np.max(np.abs(b))
        assert scale > 0.0, (what, i)
        assert np.max(np.abs(a - b)) <= rtol * scale, (what, i, np.max(np.abs(a - b)) / scale)


@pytest.mark.parametrize(
    "name, gains",
    [("backstepping_terms", BacksteppingGains(b3=0.01, b4=0.01)),
     ("backstepping_terms", AdaptiveBacksteppingGains(kappa1=0.0)),
     ("immersion_invariance_terms", ImmersionInvarianceGains())],
)
def test_compiled_terms_equal_the_generated_ones_on_arrays(name, gains):
    args = random_arguments(np.random.default_rng(2), 400)
    expected = getattr(generated_laws, name)(*args, NOMINAL, gains)
    got = getattr(law_terms(VECTOR, "compiled"), name)(*args, NOMINAL, gains)
    assert len(got) == len(expected)
    assert_close_to_scale(got, expected, 1e-12, name)
    # a scalar theta (the nominal laws pass one) is broadcast to the members
    theta_scalar = [*args[:7], NOMINAL.theta, *args[8:]]
    assert_close_to_scale(getattr(law_terms(VECTOR, "compiled"), name)(*theta_scalar, NOMINAL, gains),
                          getattr(generated_laws, name)(*theta_scalar, NOMINAL, gains), 1e-12, name)


@pytest.mark.parametrize("law", ["backstepping", "ii", "adaptive_ii", "adaptive_backstepping"])
def test_a_batch_run_is_the_same_with_compiled_or_numpy_law_terms(law):
    params = alpha_variations(np.linspace(0.9, 1.1, 5))
    bump = CosineBump(start=0.02, duration=0.1)
    runs = {kernel: simulate_batch(make_controller(law, NOMINAL), bump, params, duration=0.15, kernel=kernel)
            for kernel in ("numpy", "compiled")}
    for name in ("states", "u", "theta_hat"):
        a, b = getattr(runs["compiled"], name), getattr(runs["numpy"], name)
        scale = np.max(np.abs(b), axis=1, keepdims=True)  # per member (and per state component)
        assert np.all(np.abs(a - b) <= 1e-9 * scale), (law, name)
    assert np.max(np.abs(runs["numpy"].u)) > 0.0


def test_the_path_is_chosen_by_ops_and_kernel():
    name = "backstepping_terms"
    assert getattr(law_terms(SCALAR), name) is generated_laws.backstepping_terms  # floats: always Python
    assert getattr(law_terms(SCALAR, "compiled"), name) is generated_laws.backstepping_terms
    assert getattr(law_terms(VECTOR, "numpy"), name) is generated_laws.backstepping_terms
    assert getattr(law_terms(VECTOR), name) is getattr(law_terms(VECTOR, "compiled"), name)
    assert getattr(law_terms(VECTOR), name) is not generated_laws.backstepping_terms
    with pytest.raises(ValueError, match="batch kernel must be one of auto, numpy, compiled"):
        getattr(law_terms(VECTOR, "gpu"), name)


def test_a_batch_restores_the_controllers_kernel_and_mask():
    ctrl = make_controller("backstepping", NOMINAL)
    simulate_batch(ctrl, CosineBump(), [NOMINAL] * 2, duration=0.01, kernel="numpy")
    assert (ctrl.batch_kernel, ctrl.mask_divergence) == ("auto", False)


def test_gains_a_law_lacks_are_nan_in_the_compiled_tuple():
    g = ImmersionInvarianceGains()
    as_tuple = compiled_law_terms._gains_tuple(g)
    assert as_tuple.c1 == g.c1 and as_tuple.p1 == g.p1
    assert math.isnan(as_tuple.c3) and math.isnan(as_tuple.b3)  # backstepping's, not I&I's


def test_without_numba_the_batch_law_runs_on_numpy(monkeypatch):
    monkeypatch.setattr(compiled_integrator, "available", lambda: False)
    compiled_law_terms._compiled_terms.cache_clear()
    compiled_law_terms._compiled_term_sets.cache_clear()
    try:
        assert law_terms(VECTOR).immersion_invariance_terms is generated_laws.immersion_invariance_terms
        with pytest.raises(RuntimeError, match=r"need numba \(pip install numba\)"):
            law_terms(VECTOR, "compiled")
    finally:
        compiled_law_terms._compiled_terms.cache_clear()
        compiled_law_terms._compiled_term_sets.cache_clear()
