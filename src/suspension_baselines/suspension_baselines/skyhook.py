"""Skyhook: a damper between the body and the sky, made by the hydraulic actuator.

The force wanted is the classic skyhook force F_d = -c_sky x2 (body velocity against an inertial
"sky"), beside the passive K_a, C_a the car keeps. The actuator makes a force A x5 (x5 = P_L), so
the law turns F_d into a valve command by inverting the actuator model one stage at a time,
outside in (each stage assumes the next one tracks):

1. pressure: P_d = F_d / A. The load pressure obeys x5' = -beta x5 - theta s + gamma q
   (s = x2 - x4, q = x6 w3), so the flow that makes x5' = P_d' - c_p (x5 - P_d) is
       q_d = [beta x5 + theta s + P_d' - c_p (x5 - P_d)] / gamma,
   with P_d' = -c_sky a_b / A and a_b = (A x5 - K_a zeta - C_a s) / M_b the body acceleration
   the model gives without the road (the law does not measure r);
2. flow: the servovalve's square-root law q = x6 w3(x5, x6), w3 = sqrt(P_s - sgn(x6) x5), is
   inverted on the branch of the flow wanted: x6_d = q_d / w3c with w3c the clamped
   w3(x5, sgn(q_d)) (``servovalve.clamped_flow_factor``, never below 0.5 Pa^0.5);
3. spool: x6' = (u - x6) / tau, so u = x6 + tau c_v (x6_d - x6) makes x6 approach x6_d at c_v.

The command is not limited here: the servo amplifier (1 V) and the spool stop (1 cm) of the
plant clip it, and near the stop the stages no longer track (the force then falls short of F_d).
Uses the nominal plant (the law's ``params``) and no estimate: theta is the nominal alpha A.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from quarter_car_plant.elementwise import Ops
from quarter_car_plant.servovalve import clamped_flow_factor, flow_factor
from suspension_controllers.base import FilterlessController, LawEvaluation
from suspension_controllers.gains import POSITIVE, ControllerGains, gain

# [N s/m] at 1e6 N s/m a body velocity of 1 cm/s already asks for three times the largest force
# the actuator makes (A P_s, about 3.5 kN): a larger damping only saturates sooner
DAMPING_MAX = 1.0e6
DAMPING_BOUND = "at 1e6 N s/m, 1 cm/s of body velocity asks for 3 times the actuator's largest force A P_s"


@dataclass(frozen=True)
class SkyhookGains(ControllerGains):
    """Skyhook damping and the two inner loops that make its force (one set for every gain set
    name: chosen on the paper's bump at 1 kHz with one period of delay, where c_p = 1000 or
    c_v = 1500 already oscillate, and kept at 20 kHz, where they cost 15 % of RMS acceleration)."""

    c_sky: float = gain(1500.0, "N s/m", "skyhook damping: the force wanted is -c_sky x2", POSITIVE,
                        DAMPING_MAX, DAMPING_BOUND)
    c_p: float = gain(300.0, "1/s", "pressure loop: x5 approaches F_d / A at rate c_p")
    c_v: float = gain(500.0, "1/s", "spool loop: x6 approaches the spool the flow wants at rate c_v")


class Skyhook(FilterlessController):
    """Skyhook damping force turned into a valve command through the actuator model."""

    name = "skyhook"
    # e_force: pressure error x5 - F_d / A [Pa]; e_spool: x6 - x6_d [m]
    error_names = ("e_pressure", "e_spool")
    gains_type = SkyhookGains
    gains: SkyhookGains

    def evaluate(self, x: Sequence[Any], xb: Any, estimator: Any, ops: Ops) -> LawEvaluation:
        p, g = self.params, self.gains
        x1, x2, x3, x4, x5, x6 = x
        theta = estimator
        s = x2 - x4
        zeta = x1 - x3
        body_acceleration = (p.area * x5 - p.k_a * zeta - p.c_a * s) / p.m_b
        pressure = -g.c_sky * x2 / p.area
        pressure_rate = -g.c_sky * body_acceleration / p.area
        flow = (p.beta * x5 + theta * s + pressure_rate - g.c_p * (x5 - pressure)) / p.gamma
        # the square-root law on the branch the flow wants (sgn(x6) = sgn(q) at steady state)
        w3c = clamped_flow_factor(flow_factor(x5, flow, p.p_s, ops), ops)
        spool = flow / w3c
        u = x6 + p.tau * g.c_v * (spool - x6)
        return LawEvaluation(u, (x5 - pressure, x6 - spool), theta, None)
