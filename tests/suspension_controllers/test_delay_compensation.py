"""Delay compensation and command profiles (suspension_controllers.delay_compensation, offline).

- ``none`` is the bare law bit for bit;
- with an exact nominal model and a flat road, ``predictor`` reproduces the undelayed loop
  shifted by d samples (d = 1, 2): bit for bit when the plant's pressure scaling mu is a power of
  two, to rounding with the default mu = 1e-7 (the module doc says why);
- the plant applies a profile substep by substep, a constant profile equals the held command bit
  for bit, SampledPlant clips and delays profiles and records their first sub-command;
- ``profile`` at 1 kHz with one period of delay is pinned at the fidelity it reaches on the
  paper's bump for every law, against the 20 kHz offline run (docs/controllers.md).
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from quarter_car_plant.model import from_scaled, to_scaled
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import BatchQuarterCarPlant, QuarterCarPlant, integrate_hold, integrate_profile
from quarter_car_plant.sampled_plant import SampledPlant
from road_profile.profiles import CosineBump, FlatRoad
from suspension_controllers.delay_compensation import DelayCompensator
from suspension_controllers.registry import make_controller
from suspension_rig import cli
from suspension_rig.cli.offline import METRIC_COLUMNS
from suspension_sim.batch import simulate_batch
from suspension_sim.cases import case_by_key
from suspension_sim.simulator import SimulationSettings, simulate
from suspension_sim.studies import compensated_run

X0 = [0.03, 0.0, 0.01, 0.0, 0.0, 0.0]  # body 3 cm up, wheel 1 cm: the loop has work to do
RATE = 1000.0


def _run(law: str, params: PlantParameters, **kw):
    kw.setdefault("plant_kernel", "python")
    return simulate(make_controller(law, params, "rig_1khz"), FlatRoad(), params, x0=X0, rate_hz=RATE,
                    substeps=10, **kw)


# --- none -------------------------------------------------------------------------------------


def test_none_is_the_bare_law_bit_for_bit() -> None:
    p = PlantParameters()
    bare = _run("adaptive_backstepping", p, duration=0.2, delay_steps=1)
    law = make_controller("adaptive_backstepping", p, "rig_1khz")
    wrapped = simulate(DelayCompensator(law, "none", delay_steps=1, substeps=10, period=1 / RATE),
                       FlatRoad(), p, x0=X0, rate_hz=RATE, substeps=10, duration=0.2, delay_steps=1,
                       plant_kernel="python")
    assert np.array_equal(wrapped.states, bare.states)
    assert np.array_equal(wrapped.u, bare.u)
    assert np.array_equal(wrapped.theta_hat, bare.theta_hat)


# --- predictor: the exact claim ---------------------------------------------------------------


@pytest.mark.parametrize("delay", [1, 2])
@pytest.mark.parametrize("law", ["backstepping", "adaptive_ii"])
def test_predictor_with_exact_model_reproduces_the_undelayed_loop(law: str, delay: int) -> None:
    # mu = 2**-23 (close to the default 1e-7): y5 = mu x5 and x5 = y5 / mu are exact, so the
    # controller's measured state carries the plant's integration state without rounding
    p = PlantParameters().replace(mu=2.0**-23)
    duration = 0.25
    comp = _run(law, p, duration=duration, delay_steps=delay, compensation="predictor")
    # the first d steps run open loop on the initial command: x_1..x_d do not depend on the law
    open_loop = QuarterCarPlant(p, X0, 10, kernel="python")
    for k in range(1, delay + 1):
        assert np.array_equal(open_loop.step(0.0, 1 / RATE), comp.states[k])
    # the undelayed loop started from x_d at sample 0 is the compensated run shifted by d
    ref = simulate(make_controller(law, p, "rig_1khz"), FlatRoad(), p, x0=comp.states[delay], rate_hz=RATE,
                   substeps=10, duration=duration - delay / RATE, plant_kernel="python")
    assert np.array_equal(comp.states[delay:], ref.states)
    assert np.array_equal(comp.u[:-delay], ref.u)
    assert np.array_equal(comp.u_applied[delay:], ref.u_applied)
    # and it is not the uncompensated delayed loop (the claim could fail)
    bare = _run(law, p, duration=duration, delay_steps=delay)
    assert np.max(np.abs(bare.states[delay:] - ref.states)) > 1e-6


@pytest.mark.parametrize("delay", [1, 2])
def test_predictor_with_the_default_scaling_agrees_to_rounding(delay: int) -> None:
    # mu = 1e-7: the prediction starts from mu (y5 / mu), which can differ from the plant's y5 in
    # the last bit, so the two loops agree to rounding, not bit for bit
    p = PlantParameters()
    comp = _run("ii", p, duration=0.25, delay_steps=delay, compensation="predictor")
    ref = simulate(make_controller("ii", p, "rig_1khz"), FlatRoad(), p, x0=comp.states[delay], rate_hz=RATE,
                   substeps=10, duration=0.25 - delay / RATE, plant_kernel="python")
    scale = np.max(np.abs(ref.states), axis=0)
    assert np.all(np.abs(comp.states[delay:] - ref.states) <= 1e-12 * scale)
    assert np.max(np.abs(comp.u[:-delay] - ref.u)) <= 1e-12 * np.max(np.abs(ref.u))


def test_in_flight_and_prediction_follow_the_plant() -> None:
    p = PlantParameters()
    law = make_controller("backstepping", p, "rig_1khz")
    comp = DelayCompensator(law, "predictor", delay_steps=2, substeps=10, period=1 / RATE,
                            initial_command=0.002, command_limit=0.01)
    plant = QuarterCarPlant(p, X0, 10, kernel="python")
    sampled = SampledPlant(plant, RATE, 2, initial_command=0.002, command_limit=0.01)
    comp.reset(plant.state_tuple())
    assert comp.in_flight == (0.002, 0.002)
    predictions = []
    for k in range(30):
        u = comp.step(k / RATE, plant.state_tuple(), 1 / RATE)
        predictions.append(comp.predicted_state)
        assert comp.in_flight[-1] == max(-0.01, min(0.01, u))  # clipped as the plant clips
        sampled.advance(u, 0.0, 0.0)
        # the plant is at x_(k+1) now: what sample k - 1 predicted (same model, flat road)
        if k >= 1:
            assert np.allclose(predictions[k - 1], plant.state_tuple(), rtol=1e-13, atol=1e-18)
    with pytest.raises(ValueError, match="one step per period"):
        comp.step(0.0, plant.state_tuple(), 2 / RATE)


def test_settings_reject_an_unknown_compensation() -> None:
    with pytest.raises(ValueError, match="compensation must be one of none, predictor, profile"):
        SimulationSettings(compensation="smith")
    with pytest.raises(ValueError, match="simulate_batch has no delay compensation"):
        simulate_batch(make_controller("ii"), FlatRoad(), [PlantParameters()], duration=0.01,
                       compensation="predictor")


# --- the plant applies profiles ---------------------------------------------------------------


def test_constant_profile_equals_the_held_command_bit_for_bit() -> None:
    p = PlantParameters()
    road = CosineBump()
    held = QuarterCarPlant(p, X0, 10, kernel="python")
    prof = QuarterCarPlant(p, X0, 10, kernel="python")
    # on the bump (road rate non-zero) and with a command that drives the spool onto its stop
    on_stop = False
    for k in range(500, 560):
        r, rd = (float(v) for v in road.sample(k / RATE))
        u = 0.02 if k < 530 else -0.0007 * (k - 530)
        a = held.step(u, 1 / RATE, r, rd)
        b = prof.step_profile((u,) * 10, 1 / RATE, r, rd)
        assert np.array_equal(a, b)
        on_stop = on_stop or abs(a[5]) == p.spool_limit
    assert on_stop
    with pytest.raises(ValueError, match="one sub-command per substep"):
        prof.step_profile((0.0,) * 9, 1 / RATE)


def test_profile_holds_each_sub_command_over_its_substep() -> None:
    p = PlantParameters()
    y = to_scaled(X0, p)
    profile = (0.001, -0.002, 0.0005, 0.003)
    h = 1e-3 / 4
    # flat road: one RK4 substep at a time with each sub-command is the same arithmetic
    manual = y
    for c in profile:
        manual = integrate_hold(manual, c, 0.0, 0.0, h, 1, p)
    assert integrate_profile(y, profile, 0.0, 0.0, 1e-3, p) == manual
    # order matters: a reversed profile is another trajectory
    assert integrate_profile(y, profile[::-1], 0.0, 0.0, 1e-3, p) != manual
    # on a moving road the substep's road continues first-order across the period: equal to rounding
    manual = y
    for m, c in enumerate(profile):
        manual = integrate_hold(manual, c, 0.01 + 0.5 * (m * h), 0.5, h, 1, p)
    got = integrate_profile(y, profile, 0.01, 0.5, 1e-3, p)
    assert np.allclose(from_scaled(got, p), from_scaled(manual, p), rtol=1e-12, atol=1e-15)


def test_sampled_plant_clips_delays_and_records_profiles() -> None:
    p = PlantParameters()
    plant = QuarterCarPlant(p, X0, 4, kernel="python")
    sampled = SampledPlant(plant, RATE, 1, initial_command=0.0, command_limit=0.01)
    first = (0.02, 0.005, -0.03, 0.001)
    assert sampled.next_applied_command(first) == 0.0  # the initial command is in the plant
    sampled.advance(first, 0.0, 0.0)
    assert sampled.last_clipped and sampled.clipped_steps == 1
    assert sampled.next_applied_command((0.0,) * 4) == 0.01  # the clipped first sub-command
    reference = QuarterCarPlant(p, plant.state_tuple(), 4, kernel="python")
    sampled.advance((0.0,) * 4, 0.0, 0.0)
    assert sampled.applied_command == 0.01
    assert sampled.applied_profile == (0.01, 0.005, -0.01, 0.001)
    assert np.array_equal(plant.state, reference.step_profile((0.01, 0.005, -0.01, 0.001), 1 / RATE))
    with pytest.raises(ValueError, match="must be finite"):
        sampled.advance((0.0, math.nan, 0.0, 0.0), 0.0, 0.0)
    batch = SampledPlant(BatchQuarterCarPlant([p, p], 4), RATE)
    with pytest.raises(ValueError, match="not a command profile"):
        batch.advance((0.0,) * 4, 0.0, 0.0)


# --- profile: the law at M x rate along the prediction ---------------------------------------


def test_profile_with_exact_model_is_the_fast_loop() -> None:
    # exact model (mu a power of two, as above), flat road, d = 1: profile at 1 kHz x 10 runs the law
    # at 10 kHz along the predicted (= true) trajectory, so it is the undelayed 10 kHz loop with one
    # RK4 substep per period, sampled every 10th step: bit for bit here (h = 1e-3 / 10 is 1 / 1e4 in
    # floating point), as long as the spool stays off its stop, which the plant applies once per
    # period of a profile (as for a held command) and the 10 kHz loop once per substep.
    p = PlantParameters().replace(mu=2.0**-23)
    x0 = [0.004, 0.0, 0.001, 0.0, 0.0, 0.0]
    comp = simulate(make_controller("ii", p, "rig_1khz"), FlatRoad(), p, x0=x0, rate_hz=RATE, substeps=10,
                    duration=0.2, delay_steps=1, compensation="profile", plant_kernel="python")
    fast = simulate(make_controller("ii", p, "rig_1khz"), FlatRoad(), p, x0=comp.states[1], rate_hz=10 * RATE,
                    substeps=1, duration=0.199, plant_kernel="python")
    assert np.max(np.abs(comp.spool)) < 0.5 * p.spool_limit
    assert np.array_equal(comp.states[1:], fast.states[::10])
    assert np.array_equal(comp.u[:-1], fast.u[::10])  # u records the profile's first sub-command
    bare = simulate(make_controller("ii", p, "rig_1khz"), FlatRoad(), p, x0=x0, rate_hz=RATE, substeps=10,
                    duration=0.2, delay_steps=1, plant_kernel="python")
    assert np.max(np.abs(bare.states[1:, 0] - fast.states[::10, 0])) > 1e-7


# The fidelity `profile` reaches at 1 kHz, d = 1, 10 substeps on the paper's bump (0-1.2 s), each law
# in its paper setup (ii, backstepping: case 1; the adaptive laws: case 4, thetahat(0) = 1.1 theta*),
# against the same law at 20 kHz without delay: measured (rms_change, peak_change) and the margin,
# with the road estimated from the wheel (the default road_estimate). The fidelity target is
# |rms| <= 5 %, |peak| <= 10 %: every law here is within 1 %. With the road assumed flat (r = 0)
# the peak misses it for three of the four (backstepping +15 %, adaptive I&I -34 %): also pinned.
PINNED = {
    "backstepping": ("1", +0.0054, +0.0059),
    "ii": ("1", -0.0001, -0.0066),
    "adaptive_ii": ("4", +0.0035, +0.0038),
    "adaptive_backstepping": ("4", +0.0081, +0.0058),
}
PINNED_FLAT_ROAD = {
    "backstepping": (-0.0260, +0.1541),
    "ii": (-0.0254, -0.0824),
    "adaptive_ii": (+0.0461, -0.3414),
    "adaptive_backstepping": (-0.0462, -0.1767),
}
MARGIN = 0.01


@pytest.fixture(scope="module")
def references() -> dict[str, object]:
    p = PlantParameters()
    out = {}
    for law, (case_key, _, _) in PINNED.items():
        case = case_by_key(case_key)
        out[law] = simulate(make_controller(law, p), CosineBump(), p, theta_hat0=case.theta_hat0(law, p),
                            duration=1.2, rate_hz=20000, substeps=1, on_divergence="stop").metrics
    return out


@pytest.mark.parametrize("law", list(PINNED))
def test_profile_fidelity_on_the_bump_is_pinned(law: str, references: dict[str, object]) -> None:
    case_key, rms_pin, peak_pin = PINNED[law]
    ref = references[law]
    case = case_by_key(case_key)
    m = compensated_run(law, case, "profile", rate_hz=RATE, delay_steps=1, substeps=10, duration=1.2).metrics
    rms = m.rms_body_acceleration / ref.rms_body_acceleration - 1
    peak = m.peak_body_acceleration / ref.peak_body_acceleration - 1
    assert not m.diverged
    assert abs(rms - rms_pin) <= MARGIN, rms
    assert abs(peak - peak_pin) <= MARGIN, peak
    assert m.peak_suspension_travel <= 0.08
    flat = compensated_run(law, case, "profile, r = 0", rate_hz=RATE, delay_steps=1, substeps=10,
                           duration=1.2).metrics
    flat_pin = PINNED_FLAT_ROAD[law]
    assert abs(flat.rms_body_acceleration / ref.rms_body_acceleration - 1 - flat_pin[0]) <= MARGIN
    assert abs(flat.peak_body_acceleration / ref.peak_body_acceleration - 1 - flat_pin[1]) <= MARGIN
    # and far better than the same link without compensation
    bare = compensated_run(law, case, "none", rate_hz=RATE, delay_steps=1, substeps=10, duration=1.2).metrics
    assert abs(bare.rms_body_acceleration / ref.rms_body_acceleration - 1) > abs(rms) + 0.5


def test_paper_verb_with_compensation_writes_todays_metrics(tmp_path) -> None:
    # the compiled law (the same commands bit for bit, tests/suspension_controllers/test_law_kernel.py):
    # the verb's --law-kernel reaches the laws and the rerun line
    out = tmp_path / "paper"
    code = cli.main(["paper", "--rate-hz", "1000", "--delay-steps", "1", "--compensation", "profile",
                     "--substeps", "5", "--case", "1", "--law-kernel", "compiled", "--out", str(out)])
    assert code == 0
    with open(out / "paper_metrics.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["case", "controller", "diverged", *METRIC_COLUMNS]
    assert [r["controller"] for r in rows] == ["ii", "backstepping"]
    assert all(r["diverged"] == "False" for r in rows)
    text = (out / "paper_cases.md").read_text(encoding="utf-8")
    assert "--delay-steps 1 --compensation profile" in text and "--law-kernel compiled" in text


# --- the compiled prediction --------------------------------------------------------------------


@pytest.mark.parametrize("compensation, delay",
                         [("predictor", 1), ("predictor", 2), ("profile", 1), ("profile", 2)])
def test_the_compiled_prediction_gives_the_python_commands_bit_for_bit(compensation: str, delay: int) -> None:
    # the node's compensator runs the compiled plant kernels; the reference is the Python plant.
    # A road preview (a study's oracle) makes the road terms of every substep non-zero.
    p = PlantParameters()
    bump = CosineBump(amplitude=0.04, start=0.0, duration=0.25)

    def preview(t: float) -> tuple[float, float]:
        r, r_rate = bump.sample(t)
        return float(r), float(r_rate)

    commands = {}
    for kernel in ("python", "compiled"):
        comp = DelayCompensator(make_controller("adaptive_ii", p, "paper"), compensation,
                                delay_steps=delay, substeps=10, period=1.0 / RATE, nominal=p,
                                road_preview=preview, kernel=kernel)
        assert comp.kernel == kernel
        plant = QuarterCarPlant(p, X0, substeps=10, kernel="python")
        out = []
        for k in range(120):
            t = k / RATE
            u = comp.step(t, plant.state_tuple(), 1.0 / RATE)
            out.append(u)
            applied = comp.in_flight[0] if delay else u
            if isinstance(applied, tuple):
                plant.step_profile(applied, 1.0 / RATE, *preview(t))
            else:
                plant.step(applied, 1.0 / RATE, *preview(t))
        commands[kernel] = out
    assert commands["compiled"] == commands["python"]


def test_the_rate_study_has_a_compensation_dimension() -> None:
    from suspension_sim.studies import rate_study, required_rates

    rows = rate_study(controllers=["ii"], rates_hz=[1000.0], delays=[0, 1], duration=1.0,
                      compensations=["none", "profile"])
    keys = [(r.delay_steps, r.compensation) for r in rows]
    assert keys == [(0, "none"), (1, "none"), (1, "profile")]  # no profile without a delay
    by = {k: r for k, r in zip(keys, rows)}
    # the paper's I&I at 1 kHz with one period of delay: far off bare, within bounds with profile
    assert not by[(1, "none")].acceptable and by[(1, "profile")].acceptable
    assert by[(1, "profile")].deviation < 0.2 * by[(1, "none")].deviation
    assert required_rates(rows)[("ii", 1, "profile")] == 1000.0
