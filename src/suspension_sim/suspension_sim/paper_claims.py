"""The paper's claims (docs/model.md section 9) as numbers with stated thresholds.

Each claim is evaluated on offline results of the five cases; the CLI writes the verdicts into
the results document and the tests assert them. A claim that does not hold is reported as a
finding, never dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from suspension_sim.simulator import SimulationResult

CaseResults = Mapping[str, Mapping[str, SimulationResult]]  # case key -> controller -> result

II_RMS_TOLERANCE = 0.03  # I&I RMS body acceleration changes by under 3 % for alpha +-5 %
TRAVEL_LIMIT = 0.08  # [m]


@dataclass(frozen=True)
class Claim:
    """One claim of the paper checked on the simulated cases: whether it holds and what was measured."""

    key: str
    statement: str
    holds: bool
    measured: str


def total_variation(result: SimulationResult) -> float:
    """Sum of |x2'(t_k+1) - x2'(t_k)| over the record [m/s^2]: how much the body acceleration
    swings back and forth, the measure of "more oscillatory" used here."""
    a = result.body_acceleration
    return float(np.nansum(np.abs(np.diff(a))))


def estimate_rms_error(result: SimulationResult, start: float = 0.5) -> float:
    """RMS of (theta_hat - theta*)/theta* from ``start`` (the bump: the estimate cannot move
    before the suspension does) to the end."""
    keep = result.t >= start
    err = (result.theta_hat[keep] - float(result.theta_true)) / float(result.theta_true)
    return float(np.sqrt(np.mean(err**2)))


def _rms(r: SimulationResult) -> float:
    return float(r.metrics.rms_body_acceleration)


def evaluate(results: CaseResults) -> list[Claim]:
    """Every claim checked on the five cases' results, in the paper's order."""
    nom, plus, minus = results["case1_nominal"], results["case2_alpha_plus5"], results["case3_alpha_minus5"]
    claims: list[Claim] = []

    ii_changes = [abs(_rms(c["ii"]) / _rms(nom["ii"]) - 1.0) for c in (plus, minus)]
    bs_changes = [abs(_rms(c["backstepping"]) / _rms(nom["backstepping"]) - 1.0) for c in (plus, minus)]
    claims.append(
        Claim(
            "ii_robust_to_alpha",
            f"I&I RMS body acceleration changes by under {II_RMS_TOLERANCE:.0%} for plant alpha +-5 %",
            max(ii_changes) < II_RMS_TOLERANCE,
            f"I&I change +5 %: {ii_changes[0]:.2%}, -5 %: {ii_changes[1]:.2%}",
        )
    )
    claims.append(
        Claim(
            "backstepping_less_robust",
            "backstepping's RMS body acceleration changes more than I&I's for alpha +5 % and for -5 %",
            all(b > i for b, i in zip(bs_changes, ii_changes)),
            f"backstepping change +5 %: {bs_changes[0]:.2%}, -5 %: {bs_changes[1]:.2%}",
        )
    )
    tv = {k: total_variation(c["backstepping"]) for k, c in (("nominal", nom), ("plus", plus))}
    tv_ii = {k: total_variation(c["ii"]) for k, c in (("nominal", nom), ("plus", plus))}
    claims.append(
        Claim(
            "backstepping_oscillates_plus5",
            "with alpha +5 % backstepping's body acceleration is more oscillatory than nominal (larger total "
            "variation of x2'), while I&I's total variation changes by under 5 %",
            tv["plus"] > tv["nominal"] and abs(tv_ii["plus"] / tv_ii["nominal"] - 1.0) < 0.05,
            f"total variation of x2', backstepping nominal {tv['nominal']:.1f}, +5 % {tv['plus']:.1f} m/s^2; "
            f"I&I nominal {tv_ii['nominal']:.1f}, +5 % {tv_ii['plus']:.1f} m/s^2",
        )
    )
    pk_nom = float(nom["backstepping"].metrics.peak_body_acceleration)
    pk_minus = float(minus["backstepping"].metrics.peak_body_acceleration)
    claims.append(
        Claim(
            "backstepping_overshoots_minus5",
            "with alpha -5 % backstepping's peak body acceleration is larger than nominal",
            pk_minus > pk_nom,
            f"peak abs x2' nominal: {pk_nom:.3f} m/s^2, -5 %: {pk_minus:.3f} m/s^2",
        )
    )
    a_ii, a_bs = nom["ii"].body_acceleration, nom["backstepping"].body_acceleration
    claims.append(
        Claim(
            "ii_nominal_overshoot_undershoot",
            "nominal case: I&I has a larger overshoot (max x2') but a smaller undershoot (min x2') "
            "than backstepping",
            bool(np.nanmax(a_ii) > np.nanmax(a_bs) and np.nanmin(a_ii) > np.nanmin(a_bs)),
            f"max x2' I&I {np.nanmax(a_ii):.3f} vs BS {np.nanmax(a_bs):.3f}; "
            f"min x2' I&I {np.nanmin(a_ii):.3f} vs BS {np.nanmin(a_bs):.3f} m/s^2",
        )
    )
    peaks = {
        f"{case}/{name}": float(r.metrics.peak_suspension_travel)
        for case, runs in results.items()
        for name, r in runs.items()
    }
    worst = max(peaks, key=peaks.__getitem__)
    claims.append(
        Claim(
            "travel_within_limits",
            f"suspension travel stays within +-{TRAVEL_LIMIT * 100:.0f} cm in every case",
            all(v <= TRAVEL_LIMIT for v in peaks.values()),
            f"largest abs(x1 - x3): {peaks[worst] * 100:.2f} cm ({worst})",
        )
    )
    for key in ("case4_adaptive_high", "case5_adaptive_low"):
        runs = results[key]
        r_ii = estimate_rms_error(runs["adaptive_ii"])
        r_tf = estimate_rms_error(runs["adaptive_backstepping"])
        claims.append(
            Claim(
                f"{key}_estimate",
                f"{key}: the adaptive I&I estimate stays closer to theta* than the tuning-function estimate "
                "(RMS relative error from the bump on)",
                r_ii < r_tf,
                f"RMS (theta_hat - theta*)/theta* over 0.5-3 s: adaptive I&I {r_ii:.2%}, "
                f"tuning function {r_tf:.2%}",
            )
        )
        e_ii = abs(float(runs["adaptive_ii"].metrics.final_theta_hat_error))
        e_tf = abs(float(runs["adaptive_backstepping"].metrics.final_theta_hat_error))
        claims.append(
            Claim(
                f"{key}_final_estimate",
                f"{key}: the adaptive I&I estimate also ends (t = 3 s) closer to theta* "
                "than the tuning-function one",
                e_ii < e_tf,
                f"final abs(theta_hat - theta*)/theta*: adaptive I&I {e_ii:.2%}, tuning function {e_tf:.2%}",
            )
        )
        p_ii = float(runs["adaptive_ii"].metrics.peak_body_acceleration)
        p_tf = float(runs["adaptive_backstepping"].metrics.peak_body_acceleration)
        claims.append(
            Claim(
                f"{key}_acceleration",
                f"{key}: adaptive I&I has a smaller body-acceleration peak than tuning-function backstepping",
                p_ii < p_tf,
                f"peak abs x2': adaptive I&I {p_ii:.3f}, tuning function {p_tf:.3f} m/s^2",
            )
        )
    return claims
