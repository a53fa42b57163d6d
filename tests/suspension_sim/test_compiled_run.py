"""simulate's compiled loop (suspension_sim.compiled_run): the same run as the Python loop, bit for
bit, for every law with a compiled step, with delay, at two rates, and when the run diverges."""

from __future__ import annotations

import numpy as np
import pytest

from quarter_car_plant import compiled_integrator
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from road_profile.profiles import CosineBump
from suspension_controllers.law_kernel import LAW_IDS
from suspension_controllers.registry import make_controller
from suspension_sim.compiled_run import compiled_loop_law
from suspension_sim.simulator import simulate

pytestmark = pytest.mark.skipif(not compiled_integrator.available(), reason="needs numba")

NOMINAL = PlantParameters()
BUMP = CosineBump(start=0.05, duration=0.1)


def assert_same_run(a, b) -> None:
    for name in ("states", "u", "u_applied", "theta_hat", "xb"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y, equal_nan=True), (name, np.nanmax(np.abs(x - y)))
    assert list(a.controller_state) == list(b.controller_state)
    for key, values in a.controller_state.items():
        assert np.array_equal(values, b.controller_state[key], equal_nan=True), key
    assert a.diverged == b.diverged
    assert np.array_equal(a.diverged_at, b.diverged_at, equal_nan=True)
    metrics_a, metrics_b = a.metrics.as_dict(), b.metrics.as_dict()
    assert list(metrics_a) == list(metrics_b)
    for key, value in metrics_a.items():  # NaN (e.g. the final estimate of a diverged run) equals NaN
        assert value == metrics_b[key] or (value != value and metrics_b[key] != metrics_b[key]), key


def run_both(law: str, gains: str = "paper", alpha_scale: float = 1.05, duration: float = 0.3,
             road: CosineBump = BUMP, **settings):
    runs, controllers = {}, {}
    for kernel in ("python", None):  # None: the compiled loop, where it can run
        controller = make_controller(law, NOMINAL, gains)
        theta0 = 1.1 * NOMINAL.theta if controller.adaptive else None
        runs[kernel] = simulate(controller, road, NOMINAL.with_alpha_scale(alpha_scale), theta_hat0=theta0,
                                duration=duration, law_kernel=kernel, plant_kernel="compiled", **settings)
        controllers[kernel] = controller
    return runs["python"], runs[None], controllers["python"], controllers[None]


@pytest.mark.parametrize("law", tuple(LAW_IDS))
@pytest.mark.parametrize("settings", [{}, {"delay_steps": 2, "initial_command": 0.3},
                                      {"rate_hz": 10000.0, "substeps": 1}])
def test_the_compiled_loop_equals_the_python_loop_bit_for_bit(law, settings):
    python, compiled, python_law, compiled_law = run_both(law, **settings)
    assert np.max(np.abs(python.u)) > 1e-3 and not python.diverged  # the law worked
    assert_same_run(python, compiled)
    # the controller is left as the Python loop leaves it: the next step is the same
    assert python_law.internal_state() == compiled_law.internal_state()
    assert python_law.t == compiled_law.t


def test_a_diverging_run_stops_and_raises_where_the_python_loop_does():
    # paper_literal's nonlinear damping overflows the tuning-function update late in a 1 s bump
    python, compiled, _, _ = run_both("adaptive_backstepping", "paper_literal", 1.0, 1.0, CosineBump(),
                                      on_divergence="stop")
    assert python.diverged and 0.0 < python.diverged_at < 1.0
    assert_same_run(python, compiled)
    with pytest.raises(FloatingPointError, match="adaptive_backstepping: command or internal state not"):
        simulate(make_controller("adaptive_backstepping", NOMINAL, "paper_literal"), CosineBump(), NOMINAL,
                 duration=1.0, plant_kernel="compiled")


def test_only_the_compiled_plant_and_a_compiled_law_take_the_compiled_loop():
    compiled_plant = QuarterCarPlant(NOMINAL, kernel="compiled")
    assert compiled_loop_law(make_controller("ii"), compiled_plant, None) is not None
    assert compiled_loop_law(make_controller("ii"), compiled_plant, "python") is None
    assert compiled_loop_law(make_controller("ii"), QuarterCarPlant(NOMINAL, kernel="python"), None) is None
    assert compiled_loop_law(make_controller("passive"), compiled_plant, None) is None  # no compiled step

    class Tweaked(type(make_controller("ii"))):
        pass  # a subclass may change the law: it keeps its own Python code

    assert compiled_loop_law(Tweaked(NOMINAL), compiled_plant, None) is None
