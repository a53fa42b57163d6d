"""The paper's claims (docs/model.md section 9) checked as numbers on the five cases, offline, in the
continuous stand-in (controller at 20 kHz, plant RK4 step 50 us).

A claim the simulation does not reproduce is listed in FINDINGS with the reason; the test then
asserts that it still does not hold, so a change that alters a finding is noticed and the docs
(docs/results.md) are revisited instead of the threshold being loosened.
"""

from __future__ import annotations

import numpy as np
import pytest

from suspension_sim import paper_claims
from suspension_sim.cases import PAPER_CASES, run_case

# claim key -> why it does not hold here (docs/results.md, "Findings")
FINDINGS = {
    "case4_adaptive_high_final_estimate": "the tuning-function estimate settles slightly closer at t = 3 s "
    "(0.13 % vs 0.32 %), although it swings far more during the bump",
    "case5_adaptive_low_final_estimate": "as case 4: 0.20 % vs 0.32 % at t = 3 s",
}


@pytest.fixture(scope="module")
def case_results():
    return {case.key: run_case(case) for case in PAPER_CASES}


@pytest.fixture(scope="module")
def claims(case_results):
    return {c.key: c for c in paper_claims.evaluate(case_results)}


def test_every_case_ran_without_divergence(case_results):
    for case, runs in case_results.items():
        for name, result in runs.items():
            assert not result.diverged, f"{case}/{name} diverged at {result.diverged_at}"
            assert np.all(np.isfinite(result.states))


@pytest.mark.parametrize(
    "key",
    [
        "ii_robust_to_alpha",
        "backstepping_less_robust",
        "backstepping_oscillates_plus5",
        "backstepping_overshoots_minus5",
        "ii_nominal_overshoot_undershoot",
        "travel_within_limits",
        "case4_adaptive_high_estimate",
        "case4_adaptive_high_acceleration",
        "case5_adaptive_low_estimate",
        "case5_adaptive_low_acceleration",
        "case4_adaptive_high_final_estimate",
        "case5_adaptive_low_final_estimate",
    ],
)
def test_claim(claims, key):
    claim = claims[key]
    if key in FINDINGS:
        assert not claim.holds, (
            f"finding changed, revisit docs: {claim.statement} now holds ({claim.measured})"
        )
    else:
        assert claim.holds, f"{claim.statement}: {claim.measured}"


def test_ii_rms_change_is_numeric_and_small(case_results):
    # the headline robustness number, asserted directly on the arrays
    def rms(r):
        return float(np.sqrt(np.mean(r.body_acceleration**2)))

    nominal = rms(case_results["case1_nominal"]["ii"])
    for key in ("case2_alpha_plus5", "case3_alpha_minus5"):
        assert abs(rms(case_results[key]["ii"]) / nominal - 1.0) < 0.03


def test_every_claim_is_checked(claims):
    assert set(claims) == set(test_claim.pytestmark[0].args[1])
