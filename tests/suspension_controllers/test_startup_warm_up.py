"""The realtime loop compiles nothing after its start: the controller's warm-up (``warm_up_law``)
and the plant's kernel warm-up reach every numba entry point the running loop calls, with the
loop's argument types (a type seen first at step k would compile, 0.5-3 s, there)."""

from __future__ import annotations

import gc
from typing import Any

import numpy as np
import pytest

from quarter_car_plant import compiled_integrator
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from quarter_car_plant.sampled_plant import SampledPlant, sample_time
from road_profile.registry import make_profile

pytestmark = pytest.mark.skipif(not compiled_integrator.available(), reason="needs numba")

RATE_HZ = 1000.0
SUBSTEPS = 10


def _signatures() -> dict[int, tuple[Any, int]]:
    from numba.core.dispatcher import Dispatcher

    return {id(o): (o, len(o.signatures)) for o in gc.get_objects() if isinstance(o, Dispatcher)}


def _realtime_values(controller: str) -> dict[str, Any]:
    # the realtime demo's controller settings on the node's own defaults
    from suspension_controllers.controller_node_parameters import controller_node_specs

    values = {spec.name: spec.default for spec in controller_node_specs("paper")}
    values.update(controller=controller, compensation="profile", law_kernel="compiled", pipeline_steps=1,
                  substeps=SUBSTEPS, rate_hz=RATE_HZ)
    return values


@pytest.mark.parametrize("controller", ["ii", "adaptive_backstepping"])
def test_nothing_is_compiled_after_the_warm_up(controller):
    from suspension_controllers.controller_node import build_law, warm_up_law
    from suspension_controllers.law_kernel import compiled_step_module

    dt = 1.0 / RATE_HZ
    nominal = PlantParameters()
    values = _realtime_values(controller)
    # what the nodes do before step 0: the plant builds (and warms) its kernel, the controller
    # warms a throwaway copy of its law, then builds the one it runs
    plant = QuarterCarPlant(nominal, None, SUBSTEPS, kernel="compiled")
    sampled = SampledPlant(plant, RATE_HZ, 1)
    warm_up_law(build_law(controller, values, nominal, "paper", dt), dt)
    law = build_law(controller, values, nominal, "paper", dt)
    before = _signatures()
    assert compiled_step_module().period_step.signatures, "the warm-up did not reach the compiled period"

    road = make_profile("bump", amplitude=0.04, start=0.05, duration=0.05)
    times = np.arange(300) / RATE_HZ
    heights, rates = road.sample(times)
    theta_hat = values["theta_hat_scale"] * nominal.theta
    for k in range(len(times)):
        t = sample_time(k, RATE_HZ)
        x = plant.state_tuple()  # floats, as the controller reads them from PlantState
        if k == 0:
            law.reset(x, t, theta_hat=theta_hat if law.adaptive else None)
        u = law.step(t, x, dt)
        law.internal_state()
        assert isinstance(u, tuple) and len(u) == SUBSTEPS  # a profile, as the plant gets it
        sampled.advance(tuple(float(v) for v in u), float(heights[k]), float(rates[k]))

    after = _signatures()
    compiled_late = {getattr(d, "__name__", repr(d)): (before.get(key, (d, 0))[1], n)
                     for key, (d, n) in after.items() if n != before.get(key, (d, 0))[1]}
    assert compiled_late == {}, f"compiled after step 0: {compiled_late}"
    assert abs(plant.state_tuple()[0]) > 0.0  # the loop ran (the bump moved the body)
