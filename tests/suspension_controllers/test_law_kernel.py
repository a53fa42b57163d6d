"""law_kernel="compiled": the numba law step and the compensator's compiled period equal the Python
law bit for bit (every law; without and with compensation, d = 1 and 2), and the setting's rules."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from quarter_car_plant import compiled_integrator
from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump
from suspension_controllers import law_kernel as law_kernel_module
from suspension_controllers.base import ControllerDivergedError
from suspension_controllers.delay_compensation import DelayCompensator
from suspension_controllers.law_kernel import LAW_IDS
from suspension_controllers.registry import make_controller
from suspension_sim.simulator import SimulationSettings, simulate

pytestmark = pytest.mark.skipif(not compiled_integrator.available(), reason="needs numba")

LAWS = tuple(LAW_IDS)
NOMINAL = PlantParameters()
BUMP = CosineBump(start=0.05, duration=0.1)  # the paper's 8 cm, early and short: a 0.3 s run
GENERATOR = Path(__file__).resolve().parents[2] / "src/suspension_controllers/tools/generate_laws.py"


def run(law: str, kernel: str, **settings):
    controller = make_controller(law, NOMINAL, "paper")
    theta0 = 1.1 * NOMINAL.theta if controller.adaptive else None  # the paper's case 4: the estimate moves
    return simulate(controller, BUMP, NOMINAL.with_alpha_scale(1.05), theta_hat0=theta0, duration=0.3,
                    law_kernel=kernel, **settings)


def assert_same_run(a, b) -> None:
    assert not a.diverged and not b.diverged
    for name in ("states", "u", "theta_hat", "xb"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y), (name, np.max(np.abs(x - y)))
    assert a.metrics.as_dict() == b.metrics.as_dict()


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("rate_hz, substeps", [(1000.0, 10), (10000.0, 1)])
def test_the_compiled_law_equals_the_python_law_bit_for_bit(law, rate_hz, substeps):
    python = run(law, "python", rate_hz=rate_hz, substeps=substeps)
    compiled = run(law, "compiled", rate_hz=rate_hz, substeps=substeps)
    assert np.max(np.abs(python.u)) > 1e-3  # the law worked: equality means something
    assert_same_run(python, compiled)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("compensation", ["none", "predictor", "profile"])
@pytest.mark.parametrize("d", [1, 2])
def test_the_compiled_compensator_equals_the_python_one_bit_for_bit(law, compensation, d):
    python = run(law, "python", delay_steps=d, compensation=compensation)
    compiled = run(law, "compiled", delay_steps=d, compensation=compensation)
    assert np.max(np.abs(python.u)) > 1e-3
    assert_same_run(python, compiled)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("compensation", ["predictor", "profile"])
def test_the_compiled_period_leaves_the_same_state_and_internal_state(law, compensation):
    # step by step on states of a real run, with d = 0 (the measured state itself) and d = 2
    states = run(law, "python").states[::7]
    for d in (0, 2):
        comps = {}
        for kernel in ("python", "compiled"):
            controller = make_controller(law, NOMINAL, "paper")
            controller.law_kernel = kernel
            comps[kernel] = DelayCompensator(controller, compensation, delay_steps=d, substeps=10,
                                             period=1e-3, nominal=NOMINAL)
            comps[kernel].reset(tuple(states[0]), 0.0)
        for k, x in enumerate(states):
            x = tuple(float(v) for v in x)
            u = {kernel: comp.step(k * 1e-3, x, 1e-3) for kernel, comp in comps.items()}
            assert u["python"] == u["compiled"], (d, k)
            assert comps["python"].internal_state() == comps["compiled"].internal_state(), (d, k)
            assert comps["python"].in_flight == comps["compiled"].in_flight
            assert comps["python"].predicted_state == comps["compiled"].predicted_state
            assert comps["python"].law.t == comps["compiled"].law.t
            assert comps["python"].law.internal_state() == comps["compiled"].law.internal_state()


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("gain_set", ["paper", "paper_literal", "rig_1khz"])
def test_one_step_equals_on_random_states_in_the_physical_box(law, gain_set):
    # docs/model.md section 11's box, beyond what a bump run visits: |zeta| past m1 (phi > 0), |P_L| near
    # P_s (small w3: the clamp), both signs of s and x6; paper_literal has b3 = b4 = 0.01
    rng = np.random.default_rng(11)
    diverged = 0
    for _ in range(300):
        x = (rng.uniform(-0.08, 0.08), rng.uniform(-2, 2), rng.uniform(-0.08, 0.08), rng.uniform(-2, 2),
             rng.uniform(-0.999, 0.999) * NOMINAL.p_s, rng.uniform(-0.009, 0.009))
        xb = x[2] + rng.uniform(-0.01, 0.01)
        theta_hat = NOMINAL.theta * rng.uniform(0.8, 1.2)
        results = []
        for kernel in ("python", "compiled"):
            controller = make_controller(law, NOMINAL, gain_set)
            controller.law_kernel = kernel
            controller.reset(x, 0.0, xb=xb, theta_hat=theta_hat)
            try:
                u = [controller.step(k * 1e-4, x, 1e-4) for k in range(2)]  # the advanced state too
            except ControllerDivergedError:
                # paper_literal's nonlinear damping overflows exp() in the tuning-function update on
                # some states: Python raises OverflowError there, the compiled step gets inf; both
                # report divergence and keep their state
                results.append(("diverged", controller.internal_state()))
                continue
            results.append((u, controller.internal_state()))
        assert results[0] == results[1], x
        diverged += results[0][0] == "diverged"
    assert diverged < 300


def test_python_float_pow_is_pythons_power():
    from suspension_controllers.libm_pow import python_float_pow

    rng = np.random.default_rng(3)
    bases = np.concatenate([rng.uniform(-1e3, 1e3, 20000), rng.standard_normal(20000) * 1e-5, [-2.0, 0.5]])
    for n in (2.0, 3.0, -2.0, -3.0, 0.0, 1.0):
        for b in bases.tolist():
            assert python_float_pow(b, n) == b ** int(n), (b, n)


def test_the_compiled_terms_module_is_what_the_generator_writes():
    spec = importlib.util.spec_from_file_location("generate_laws", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for path, text in module.outputs().items():
        assert path.read_text() == text, f"{path.name} is stale: run {GENERATOR}"
    code = module.COMPILED_OUTPUT.read_text().split("import python_float_pow", 1)[1]  # after the doc
    assert "**" not in code and code.count("python_float_pow(") == 9  # the 9 powers of generated_laws


def test_the_setting_is_checked_and_auto_falls_back_without_numba(monkeypatch):
    with pytest.raises(ValueError, match="law_kernel must be one of python, compiled, auto"):
        make_controller("ii").law_kernel = "numba"
    with pytest.raises(ValueError, match="law_kernel"):
        SimulationSettings(law_kernel="fast")
    controller = make_controller("ii")
    assert controller.law_kernel == "python" and controller.compiled_law() is None  # the default
    controller.law_kernel = "auto"
    assert controller.compiled_law() is not None  # numba is installed here
    monkeypatch.setattr(law_kernel_module.compiled_integrator, "available", lambda: False)
    with pytest.raises(ValueError, match="needs numba"):
        make_controller("ii").law_kernel = "compiled"
    fallback = make_controller("ii")
    fallback.law_kernel = "auto"
    assert fallback.compiled_law() is None


def test_laws_without_a_compiled_step_run_their_python_code():
    for name in ("passive", "zero_force"):
        controller = make_controller(name)
        controller.law_kernel = "compiled"
        assert controller.compiled_law() is None
        python = make_controller(name)
        x = (0.01, 0.1, 0.0, 0.0, 1e5, 0.0)
        assert controller.step(0.0, x, 1e-3) == python.step(0.0, x, 1e-3)


@pytest.mark.parametrize("law", LAWS)
def test_a_non_finite_command_is_divergence_on_both_paths(law):
    # a pressure far beyond P_s and a huge spool: the law's terms overflow
    x = (0.07, 1e150, -0.07, -1e150, 1e300, 0.009)
    for kernel in ("python", "compiled"):
        controller = make_controller(law, NOMINAL, "paper")
        controller.law_kernel = kernel
        controller.reset((0.0,) * 6, 0.0)
        before = controller.internal_state()
        with pytest.raises(ControllerDivergedError):
            controller.step(0.0, x, 1e-3)
        # the internal state is left as it was
        assert controller.internal_state() == before
        assert math.isfinite(controller.step(0.0, (0.0,) * 6, 1e-3))


def test_malformed_states_are_rejected_as_on_the_python_path():
    controller = make_controller("ii")
    controller.law_kernel = "compiled"
    with pytest.raises(ValueError, match="x5 is not finite"):
        controller.step(0.0, (0.0, 0.0, 0.0, 0.0, math.nan, 0.0), 1e-3)
    comp = DelayCompensator(controller, "profile", delay_steps=0, substeps=10, period=1e-3)
    comp.reset((0.0,) * 6)
    with pytest.raises(ValueError, match="x1 is not finite"):
        comp.step(0.0, (math.inf, 0.0, 0.0, 0.0, 0.0, 0.0), 1e-3)
    delayed = DelayCompensator(controller, "profile", delay_steps=1, substeps=10, period=1e-3)
    delayed.reset((0.0,) * 6)
    with pytest.raises(ControllerDivergedError, match="predicted state not finite"):
        delayed.step(0.0, (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0), 1e-3)


def test_the_cache_is_dropped_when_a_file_the_kernels_call_into_changes(tmp_path):
    # numba checks only the defining file's timestamp; law_kernel keeps a digest of the others
    class Cache:
        flushed = 0

        def flush(self):
            Cache.flushed += 1

    class Dispatcher:
        _cache = Cache()

    stamp = tmp_path / "numba_law_step.dependencies"
    drop = law_kernel_module.drop_stale_cache
    assert drop([Dispatcher(), Dispatcher()], stamp, "a") and Cache.flushed == 2  # no stamp yet
    assert not drop([Dispatcher()], stamp, "a") and Cache.flushed == 2  # unchanged: cache kept
    assert drop([Dispatcher()], stamp, "b") and Cache.flushed == 3 and stamp.read_text() == "b"
    # and the real module's stamp is the digest of today's files
    module = law_kernel_module.compiled_step_module()
    real_stamp = Path(module.law_step._cache.cache_path) / "numba_law_step.dependencies"
    assert real_stamp.read_text() == law_kernel_module.dependency_digest()
