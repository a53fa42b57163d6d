"""The zero-force baseline: the actuator holds zero force, so only K_a and C_a act.

The ``passive`` law (u = 0, a closed valve) is not a passive spring-damper suspension: it locks
the piston behind a hydraulic spring of stiffness A^2 alpha ~ 5e6 N/m. This law instead drives
the load pressure to zero, with steps 3-4 of the backstepping design for F_d = 0 (no filter, no steps 1-2):

    z3 = mu x5,   alpha3 = ((beta - c3) x5 + theta s)/gamma,   z4 = q - alpha3
    alpha4 = -c4 z4 - mu gamma z3 + q/tau + |x6| w2/(2|w3c|) + L(alpha3),   u = tau alpha4 / w3c
    L(alpha3) = [(beta - c3) w2 + theta (x2' - x4')]/gamma   (known field, r = 0)

Closed loop: z3' = -c3 z3 + mu gamma z4,  z4' = -c4 z4 - mu gamma z3 + h4 r,
h4 = (theta/gamma)(K_t/M_us). The law has no filter: it reports xb = x3.
"""

from __future__ import annotations

from typing import Sequence

from quarter_car_plant.elementwise import Ops
from quarter_car_plant.servovalve import clamped_flow_factor, flow_factor
from suspension_controllers.base import FilterlessController, LawEvaluation
from suspension_controllers.gains import ZeroForceGains
from suspension_controllers.values import Value


class ZeroForce(FilterlessController):
    """Zero actuator force (P_L -> 0): close to the passive spring-damper suspension."""

    name = "zero_force"
    error_names = ("z3", "z4")
    gains_type = ZeroForceGains
    gains: ZeroForceGains

    def evaluate(self, x: Sequence[Value], xb: Value, estimator: Value, ops: Ops) -> LawEvaluation:
        p, g = self.params, self.gains
        x1, x2, x3, x4, x5, x6 = x
        theta = estimator
        s = x2 - x4
        zeta = x1 - x3
        w3 = flow_factor(x5, x6, p.p_s, ops)
        w3c = clamped_flow_factor(w3, ops)
        q = x6 * w3
        w2 = -p.beta * x5 - theta * s + p.gamma * q
        z3 = p.mu * x5
        alpha3 = ((p.beta - g.c3) * x5 + theta * s) / p.gamma
        z4 = q - alpha3
        spring_damper = p.k_a * zeta + p.c_a * s
        force = p.area * x5
        s_dot = (force - spring_damper) / p.m_b - (spring_damper - p.k_t * x3 - force) / p.m_us
        lie_alpha3 = ((p.beta - g.c3) * w2 + theta * s_dot) / p.gamma
        alpha4 = (
            -g.c4 * z4
            - p.mu * p.gamma * z3
            + q / p.tau
            + ops.fabs(x6) * w2 / (2.0 * ops.fabs(w3c))
            + lie_alpha3
        )
        return LawEvaluation(p.tau * alpha4 / w3c, (z3, z4), theta, None)
