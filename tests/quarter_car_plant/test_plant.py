"""The steppable plant: parameter validation, command and divergence errors, batch, sampled timeline."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from quarter_car_plant.errors import PlantDivergedError
from quarter_car_plant.model import STATE_NAMES, to_scaled
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import BatchQuarterCarPlant, QuarterCarPlant, integrate_hold
from quarter_car_plant.sampled_plant import SampledPlant, sample_time

# --- parameters -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name, value",
    [("m_b", -290.0), ("m_us", 0.0), ("tau", -0.01), ("tau", 0.0), ("k_t", -1.0), ("p_s", 0.0),
     ("area", -3e-4), ("spool_limit", 0.0), ("c_a", -1.0), ("beta", -0.5), ("alpha", math.nan),
     ("gamma", math.inf)],
)
def test_invalid_parameter_names_the_field(name, value):
    with pytest.raises(ValueError, match=rf"PlantParameters\.{name}\b"):
        PlantParameters(**{name: value})


def test_non_numeric_parameter_names_the_field():
    with pytest.raises(TypeError, match=r"PlantParameters\.m_b"):
        PlantParameters(m_b="heavy")  # type: ignore[arg-type]


def test_damping_and_leakage_may_be_zero_and_ints_become_floats():
    p = PlantParameters(c_a=0, beta=0, m_b=300)
    assert p.c_a == 0.0 and isinstance(p.m_b, float)


def test_replace_rejects_unknown_names_and_validates():
    p = PlantParameters()
    with pytest.raises(ValueError, match="unknown plant parameter.*mass"):
        p.replace(mass=1.0)
    with pytest.raises(ValueError, match="tau"):
        p.replace(tau=-1.0)
    assert p.with_alpha_scale(1.05).alpha == pytest.approx(1.05 * p.alpha)
    assert p.with_alpha_scale(1.05).theta == pytest.approx(1.05 * p.alpha * p.area)


# --- commands and divergence ------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_is_rejected_before_integrating(bad):
    plant = QuarterCarPlant(x0=[0.01, 0, 0, 0, 0, 0])
    before = plant.state.copy()
    with pytest.raises(ValueError, match="command must be finite"):
        plant.step(bad, 1e-3)
    np.testing.assert_array_equal(plant.state, before)
    assert plant.t == 0.0


def test_non_finite_road_and_bad_dt_are_rejected():
    plant = QuarterCarPlant()
    with pytest.raises(ValueError, match="road"):
        plant.step(0.0, 1e-3, math.nan, 0.0)
    with pytest.raises(ValueError, match="dt"):
        plant.step(0.0, 0.0)
    with pytest.raises(ValueError, match="substeps"):
        QuarterCarPlant(substeps=0)
    with pytest.raises(ValueError, match="initial state"):
        QuarterCarPlant(x0=[0.0] * 5)


def test_divergence_raises_and_names_the_first_bad_state():
    # a finite but absurd command overflows the pressure within one step
    p = PlantParameters()
    plant = QuarterCarPlant(p)
    with pytest.raises(PlantDivergedError) as info:
        plant.step(1e308, 1e-3)
    y = integrate_hold(to_scaled([0.0] * 6, p), 1e308, 0.0, 0.0, 1e-3, 10, p)
    first_bad = next(name for name, v in zip(STATE_NAMES, y) if not math.isfinite(v))
    assert re.search(rf"plant state {first_bad} became (nan|inf|-inf)", str(info.value))
    assert plant.t == 0.0  # the bad state was not taken


@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_batch_divergence_raises_naming_member_and_state(kernel):
    batch = BatchQuarterCarPlant([PlantParameters()] * 3, kernel=kernel)
    with pytest.raises(PlantDivergedError, match=r"batch members \[1\].*member 1: plant state x\d"):
        batch.step(np.array([0.0, 1e308, 0.0]), 1e-3)


@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_batch_with_allow_divergence_freezes_only_the_bad_member(kernel):
    params = [PlantParameters(), PlantParameters().with_alpha_scale(1.05), PlantParameters()]
    batch = BatchQuarterCarPlant(params, allow_divergence=True, kernel=kernel)
    singles = [QuarterCarPlant(p) for p in params]
    commands = [0.002, 1e308, -0.001]
    for k in range(5):
        u = np.array([commands[0], commands[1] if k == 2 else 0.001, commands[2]])
        x = batch.step(u, 1e-3, 0.01, 0.1)
        for i in (0, 2):
            np.testing.assert_array_equal(x[i], singles[i].step(u[i], 1e-3, 0.01, 0.1))
        if k < 2:
            singles[1].step(u[1], 1e-3, 0.01, 0.1)
    assert batch.diverged.tolist() == [False, True, False]
    assert batch.diverged_at[1] == pytest.approx(3e-3)
    np.testing.assert_array_equal(batch.state[1], singles[1].state)  # frozen at the last finite state


def test_batch_non_finite_command_is_rejected_or_masked():
    batch = BatchQuarterCarPlant([PlantParameters()] * 2)
    with pytest.raises(ValueError, match="members \\[1\\]"):
        batch.step(np.array([0.0, math.nan]), 1e-3)
    masked = BatchQuarterCarPlant([PlantParameters()] * 2, allow_divergence=True)
    masked.step(np.array([0.0, math.nan]), 1e-3)
    assert masked.diverged.tolist() == [False, True]
    assert masked.diverged_at[1] == 0.0  # the sample whose command was bad


@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_batch_member_reproduces_the_scalar_plant_bit_for_bit(kernel):
    params = [PlantParameters().with_alpha_scale(s).replace(m_b=290.0 * s) for s in (0.9, 1.0, 1.1)]
    batch = BatchQuarterCarPlant(params, substeps=7, kernel=kernel)
    x0 = np.array([[0.01, 0.0, 0.0, 0.1, 1e6, 0.001]] * 3)
    batch.reset(x0)
    singles = [QuarterCarPlant(p, x0[0], substeps=7) for p in params]
    rng = np.random.default_rng(3)
    for _ in range(50):
        u = rng.uniform(-0.012, 0.012, 3)  # also drives the spool onto its stops
        r, rd = rng.uniform(-0.05, 0.05), rng.uniform(-1, 1)
        xb = batch.step(u, 1e-3, r, rd)
        for i, s in enumerate(singles):
            np.testing.assert_array_equal(xb[i], s.step(u[i], 1e-3, r, rd))


def test_batch_rejects_mixed_shared_parameters():
    with pytest.raises(ValueError, match="spool_limit"):
        BatchQuarterCarPlant([PlantParameters(), PlantParameters(spool_limit=0.02)])


# --- the sampled timeline ---------------------------------------------------------------------


def test_sample_time_is_computed_from_the_index():
    assert sample_time(3000, 1000.0) == 3.0
    t = 0.0
    for _ in range(3000):
        t += 1e-3
    assert t != 3.0  # accumulating drifts; the index does not


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_sampled_plant_applies_the_command_delayed_by_d_samples(delay):
    commands = [0.001 * (k % 5) - 0.002 for k in range(12)]
    road = [(0.001 * k, 0.5) for k in range(12)]
    sampled = SampledPlant(QuarterCarPlant(), 1000.0, delay_steps=delay, initial_command=0.0005)
    manual = QuarterCarPlant()
    expected_applied = [0.0005] * delay + commands
    for k, u in enumerate(commands):
        assert sampled.next_applied_command(u) == expected_applied[k]
        x = sampled.advance(u, *road[k])
        assert sampled.applied_command == expected_applied[k]
        np.testing.assert_array_equal(x, manual.step(expected_applied[k], 1e-3, *road[k]))
        assert sampled.k == k + 1
        assert sampled.t == (k + 1) / 1000.0


def test_sampled_plant_rejects_a_bad_command_immediately_even_when_delayed():
    sampled = SampledPlant(QuarterCarPlant(), 1000.0, delay_steps=2)
    with pytest.raises(ValueError, match="finite"):
        sampled.advance(math.nan, 0.0, 0.0)
    with pytest.raises(ValueError, match="delay_steps"):
        SampledPlant(QuarterCarPlant(), 1000.0, delay_steps=-1)
    with pytest.raises(ValueError, match="rate_hz"):
        SampledPlant(QuarterCarPlant(), 0.0)
