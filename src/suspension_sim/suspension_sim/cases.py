"""The paper's five comparison cases (docs/model.md section 9, figures 2-6), run offline.

The ROS scenario files ``ros2_ws/scenarios/paper_case*.yaml`` describe the same cases for the
node graph; a test keeps them in agreement with ``PAPER_CASES``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from quarter_car_plant.parameters import PlantParameters
from road_profile.profiles import CosineBump
from suspension_controllers.registry import controller_class, make_controller
from suspension_controllers.road_estimate import DEFAULT_ROAD_ESTIMATE
from suspension_sim.figures import PanelSeries
from suspension_sim.simulator import SimulationResult, simulate

CONTINUOUS_RATE_HZ = 20000.0  # the offline stand-in for the paper's continuous time


@dataclass(frozen=True)
class PaperCase:
    """One of the paper's five simulation cases: the true plant, the laws compared, the figure."""

    key: str
    figure: int
    title: str
    plant_alpha_scale: float  # true plant alpha / nominal alpha; controllers keep the nominal
    controllers: tuple[str, ...]
    emphasise: str  # the thick line of the paper's figure
    theta_hat0_scale: float | None = None  # thetahat(0) / theta* for the adaptive laws

    def theta_hat0(self, controller: str, nominal: PlantParameters) -> float | None:
        """theta_hat(0) [N/m^3] of ``controller`` in this case (None for a law without an estimate)."""
        if self.theta_hat0_scale is None or not controller_class(controller).adaptive:
            return None
        return self.theta_hat0_scale * nominal.theta


PAPER_CASES: tuple[PaperCase, ...] = (
    PaperCase("case1_nominal", 2, "Fig. 2: nominal plant", 1.0, ("ii", "backstepping"), "ii"),
    PaperCase("case2_alpha_plus5", 3, "Fig. 3: plant alpha +5 %", 1.05, ("ii", "backstepping"), "ii"),
    PaperCase("case3_alpha_minus5", 4, "Fig. 4: plant alpha -5 %", 0.95, ("ii", "backstepping"), "ii"),
    PaperCase(
        "case4_adaptive_high",
        5,
        "Fig. 5: adaptive, θ̂(0) = 1.1 θ*",
        1.0,
        ("adaptive_ii", "adaptive_backstepping", "backstepping"),
        "backstepping",
        1.1,
    ),
    PaperCase(
        "case5_adaptive_low",
        6,
        "Fig. 6: adaptive, θ̂(0) = 0.9 θ*",
        1.0,
        ("adaptive_ii", "adaptive_backstepping", "backstepping"),
        "backstepping",
        0.9,
    ),
)


def case_by_key(key: str) -> PaperCase:
    """The case with ``key``, or the case numbered ``key`` ("1" to "5"); ``KeyError`` otherwise."""
    for case in PAPER_CASES:
        if key in (case.key, str(PAPER_CASES.index(case) + 1)):
            return case
    raise ValueError(f"unknown paper case {key!r}; known: {', '.join(c.key for c in PAPER_CASES)} (or 1-5)")


def run_case(
    case: PaperCase,
    *,
    rate_hz: float = CONTINUOUS_RATE_HZ,
    substeps: int = 1,
    delay_steps: int = 0,
    gain_set: str = "paper",
    duration: float = 3.0,
    progress: Callable[[str], None] | None = None,
    compensation: str = "none",
    road_estimate: str = DEFAULT_ROAD_ESTIMATE,
    law_kernel: str | None = None,
) -> dict[str, SimulationResult]:
    """Every controller of ``case`` on the paper's bump; controller name -> result.

    ``compensation``, ``road_estimate``, ``law_kernel``: the laws' delay compensation, what it
    assumes of the road, and how the law runs (``SimulationSettings``)."""
    nominal = PlantParameters()
    results: dict[str, SimulationResult] = {}
    for name in case.controllers:
        if progress:
            how = f", delay {delay_steps}, compensation {compensation}"
            how = how if delay_steps or compensation != "none" else ""
            progress(f"{case.key}: {name} at {rate_hz:g} Hz{how}")
        results[name] = simulate(
            make_controller(name, nominal, gain_set),
            CosineBump(),
            nominal,
            plant_alpha_scale=case.plant_alpha_scale,
            theta_hat0=case.theta_hat0(name, nominal),
            duration=duration,
            rate_hz=rate_hz,
            substeps=substeps,
            delay_steps=delay_steps,
            compensation=compensation,
            road_estimate=road_estimate,
            law_kernel=law_kernel,
            on_divergence="stop",
        )
    return results


def panel_series(result: SimulationResult, adaptive_case: bool) -> PanelSeries:
    """A simulation result as the paper's panel quantities."""
    theta_hat = result.theta_hat if adaptive_case else None
    return PanelSeries(
        controller=result.controller_name,
        t=result.t,
        body_acceleration=result.body_acceleration,
        body_travel=result.body_position,
        suspension_travel=result.suspension_travel,
        wheel_travel=result.wheel_position,
        road=result.road,
        theta_hat=theta_hat,
        theta_true=float(result.theta_true) if adaptive_case else None,
        command=result.u_applied,  # what the valve got (clipped, held), as a bag records it
        spool=result.spool,
        load_pressure=result.load_pressure,
    )
