"""The servovalve: w3 sign logic, the denominator clamp at its edges, the spool hard stop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quarter_car_plant.elementwise import SCALAR, VECTOR
from quarter_car_plant.model import scaled_vector_field, to_scaled
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from quarter_car_plant.servovalve import W3_CLAMP, clamped_flow_factor, flow_factor, on_stop, spool_rate

P = PlantParameters()
PS = P.p_s

# (x5, x6, expected w3) from w3 = sgn(P_s - sgn(x6) x5) sqrt|P_s - sgn(x6) x5|
W3_CASES = [
    (0.3 * PS, 0.004, math.sqrt(0.7 * PS)),  # opening, pressure below supply
    (1.5 * PS, 0.004, -math.sqrt(0.5 * PS)),  # x5 > P_s: flow reverses
    (PS, 0.004, 0.0),  # x5 = P_s exactly: no flow
    (0.3 * PS, -0.004, math.sqrt(1.3 * PS)),  # x6 < 0 uses P_s + x5
    (-1.5 * PS, -0.004, -math.sqrt(0.5 * PS)),  # x6 < 0 and x5 < -P_s: reverses
    (-PS, -0.004, 0.0),
    (5.0 * PS, 0.0, math.sqrt(PS)),  # x6 = 0: sgn(0) = 0, the pressure drops out even beyond P_s
    (-5.0 * PS, 0.0, math.sqrt(PS)),
    (-0.5 * PS, 0.004, math.sqrt(1.5 * PS)),
]


@pytest.mark.parametrize("x5, x6, expected", W3_CASES)
def test_flow_factor_sign_logic(x5, x6, expected):
    assert flow_factor(x5, x6, PS, SCALAR) == pytest.approx(expected, rel=1e-15, abs=0.0)


def test_flow_factor_arrays_match_floats():
    x5 = np.array([c[0] for c in W3_CASES])
    x6 = np.array([c[1] for c in W3_CASES])
    vector = flow_factor(x5, x6, PS, VECTOR)
    scalar = [flow_factor(a, b, PS, SCALAR) for a, b in zip(x5.tolist(), x6.tolist())]
    assert vector.tolist() == scalar


# (w3, clamped) at and around the edges 0 and +-0.5
CLAMP_CASES = [
    (0.0, W3_CLAMP),
    (-0.0, W3_CLAMP),  # 0 <= w3 <= 0.5 includes zero of either sign
    (1e-12, W3_CLAMP),
    (0.25, W3_CLAMP),
    (0.5, W3_CLAMP),
    (math.nextafter(0.5, 1.0), math.nextafter(0.5, 1.0)),
    (-1e-12, -W3_CLAMP),
    (-0.5, -W3_CLAMP),
    (math.nextafter(-0.5, -1.0), math.nextafter(-0.5, -1.0)),
    (3000.0, 3000.0),
    (-3000.0, -3000.0),
]


@pytest.mark.parametrize("w3, expected", CLAMP_CASES)
def test_clamped_flow_factor_edges(w3, expected):
    assert clamped_flow_factor(w3, SCALAR) == expected


def test_clamped_flow_factor_arrays_match_floats():
    w3 = np.array([c[0] for c in CLAMP_CASES])
    assert clamped_flow_factor(w3, VECTOR).tolist() == [c[1] for c in CLAMP_CASES]
    assert np.all(np.abs(clamped_flow_factor(w3, VECTOR)) >= W3_CLAMP)


@pytest.mark.parametrize("ops", [SCALAR, VECTOR], ids=["scalar", "vector"])
def test_spool_rate_is_zero_only_when_pushing_into_the_stop(ops):
    lim, tau = P.spool_limit, P.tau
    cases = [
        (lim, 0.02, 0.0),  # on the upper stop, pushed outward: pinned
        (lim, 0.0, (0.0 - lim) / tau),  # on the stop, pulled back: leaves
        (-lim, -0.02, 0.0),
        (-lim, 0.0, lim / tau),
        (lim * 1.0001, 0.02, 0.0),  # an RK stage a hair past the stop is pinned as well
        (0.5 * lim, 0.02, (0.02 - 0.5 * lim) / tau),  # inside: first-order lag
        (0.0, -0.003, -0.003 / tau),
    ]
    for x6, u, expected in cases:
        if ops is VECTOR:
            got = float(spool_rate(np.array([x6]), np.array([u]), tau, lim, ops)[0])
        else:
            got = spool_rate(x6, u, tau, lim, ops)
        assert got == pytest.approx(expected, rel=1e-15, abs=0.0), (x6, u)


def test_spool_reaches_the_hard_stop_and_stays_on_it():
    plant = QuarterCarPlant(P, [0.0, 0.0, 0.0, 0.0, 0.0, 0.009], substeps=10)
    spool = []
    for _ in range(200):
        spool.append(plant.step(0.05, 1e-3)[5])
    assert max(spool) == P.spool_limit  # exactly on the stop, never beyond
    assert spool[-1] == P.spool_limit
    assert plant.outputs().spool_on_stop
    # pulled back, it leaves the stop along the lag
    x6 = plant.step(0.0, 1e-3)[5]
    assert 0.0 < x6 < P.spool_limit
    assert not plant.outputs().spool_on_stop


def test_spool_lower_stop():
    plant = QuarterCarPlant(P, [0.0] * 6, substeps=10)
    lowest = min(plant.step(-0.03, 1e-3)[5] for _ in range(300))
    assert lowest == -P.spool_limit
    assert on_stop(plant.state[5], P.spool_limit)


def test_vector_field_is_finite_on_the_discontinuities():
    """x6 = 0 and |x5| > P_s make the field discontinuous; it must stay finite there."""
    for x5 in (-3 * PS, -PS, 0.0, PS, 3 * PS):
        for x6 in (-P.spool_limit, -1e-12, 0.0, 1e-12, P.spool_limit):
            for u in (-0.02, 0.0, 0.02):
                dy = scaled_vector_field(to_scaled((0.01, 0.1, 0.0, -0.1, x5, x6), P), u, 0.0, P, SCALAR)
                assert all(math.isfinite(v) for v in dy), (x5, x6, u)


def test_chattering_command_across_x6_zero_never_gives_nan():
    plant = QuarterCarPlant(P, [0.0, 0.5, 0.0, -0.5, 1.2 * PS, 0.0], substeps=10)
    for k in range(2000):
        x = plant.step(1e-4 if k % 2 else -1e-4, 1e-3, 0.0, 0.0)
        assert np.all(np.isfinite(x))
