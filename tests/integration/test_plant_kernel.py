"""plant_node's plant_kernel: the parameter reaches the node, and either kernel gives the offline run.

The default (auto = compiled here) is checked against the offline simulator by
test_graph_integration; this file runs the lockstep graph on the pure-Python plant (real
processes, real DDS) and compares it with the offline simulator on the compiled one: bit for bit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("suspension_interfaces.msg")

from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from graph_observer import (  # noqa: E402
    BUMP,
    RATE_HZ,
    GraphThread,
    Observer,
    graph_overrides,
    run_observed,
)
from quarter_car_plant.parameters import PlantParameters  # noqa: E402
from road_profile.registry import make_profile  # noqa: E402
from suspension_controllers.registry import make_controller  # noqa: E402
from suspension_rig import scenario as sc  # noqa: E402
from suspension_sim.simulator import simulate  # noqa: E402


def test_a_bad_plant_kernel_is_refused_before_any_node_starts() -> None:
    with pytest.raises(sc.ScenarioError, match="plant_kernel must be one of auto, python, compiled"):
        sc.resolve("paper_case1_nominal").with_overrides(["plant_node.plant_kernel=numpy"])


def test_lockstep_on_the_python_plant_equals_the_offline_run_on_the_compiled_one(
    rclpy_context: Any, ros_domain_id: int, tmp_path: Path
) -> None:
    seen: dict[str, Any] = {}

    def read_plant_kernel(observer: Observer, _graph: GraphThread) -> None:
        client = observer.node.create_client(GetParameters, "/plant_node/get_parameters")
        observer.spin_until(client.service_is_ready, 60.0, "the plant's parameter service")
        future = client.call_async(GetParameters.Request(names=["plant_kernel"]))
        observer.spin_until(future.done, 10.0, "the plant's parameters")
        value = future.result().values[0]
        seen["plant_kernel"] = Parameter.from_parameter_msg(
            ParameterMsg(name="plant_kernel", value=value)).value

    overrides = graph_overrides(**{"controller_node.controller": "backstepping",
                                   "plant_node.alpha_scale": 1.05, "plant_node.plant_kernel": "python"})
    observer, graph = run_observed(rclpy_context, ros_domain_id, tmp_path, overrides,
                                   during=read_plant_kernel)
    try:
        assert graph.error is None, graph.error
        assert seen["plant_kernel"] == "python"
        states = observer.state_array()
        nominal = PlantParameters()
        reference = simulate(make_controller("backstepping", nominal, "paper"), make_profile("bump", **BUMP),
                             plant_alpha_scale=1.05, rate_hz=RATE_HZ, duration=0.2, substeps=10,
                             plant_kernel="compiled")
        assert states.shape == reference.states.shape
        assert np.array_equal(states, reference.states)
        assert np.max(np.abs(states[:, 5])) > 1e-4  # the valve moved: a run worth comparing
    finally:
        observer.close()
