"""What a run's true plant and road are, in the few numbers a bag does not carry.

The comparison reads them from a bag's ``custom_data`` (graph_report, realtime_report annotate
each bag with them) and the live view draws them as reference lines (``run_plan.view_parameters``).
Pure: no rclpy.
"""

from __future__ import annotations

from quarter_car_plant.parameters import PlantParameters
from suspension_rig.scenario import PLANT_NODE, ROAD_NODE, Scenario


def plant_facts(scenario: Scenario) -> dict[str, str]:
    """scenario, theta_true, settle_reference, travel_limit, spool_limit (as repr strings)."""
    from road_profile.registry import make_profile
    from road_profile.road_node_parameters import profile_values
    from suspension_sim.simulator import disturbance_end

    plant = scenario.effective(PLANT_NODE)
    model = {k.split(".", 1)[1]: v for k, v in plant.items() if k.startswith("model.")}
    params = PlantParameters(**model).with_alpha_scale(float(plant["alpha_scale"]))
    road_values = scenario.effective(ROAD_NODE)
    road = make_profile(road_values["profile"], **profile_values(road_values, road_values["profile"]))
    return {
        "scenario": scenario.name,
        "theta_true": repr(float(params.theta)),
        "settle_reference": repr(disturbance_end(road)),
        "travel_limit": repr(float(params.travel_limit)),
        "spool_limit": repr(float(params.spool_limit)),
    }
