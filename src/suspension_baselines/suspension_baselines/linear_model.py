"""The plant linearised about rest: x = 0, u = 0, r = 0 (spec section 2), for linear designs.

    x' = A x + B u + E r,   u the valve command [V] (unit valve gain: 1 m of spool per V)

At rest the servovalve's square-root flow law q = x6 sqrt(P_s - sgn(x6) x5) has the slope
dq/dx6 = sqrt(P_s) and dq/dx5 = 0 (x6 = 0 multiplies it): the rest point sits on the seam of
the law's two branches, but both give the same first-order terms there, so the linear model
holds on both sides of it for small x5 (|x5| << P_s) and small x6. What it leaves out:

- the flow gain sqrt(P_s - sgn(x6) x5) falls as the load pressure rises against the flow
  (by 29 % at |x5| = P_s / 2, to 0 at P_s), and the two branches differ once x5 != 0;
- the spool stop |x6| <= spool_limit (1 cm) and the amplifier's 1 V limit (saturations);
- nothing else: the mechanics (springs, dampers, tyre) and the pressure dynamics are linear.
"""

from __future__ import annotations

import math

import numpy as np

from quarter_car_plant.parameters import PlantParameters


def rest_linearisation(p: PlantParameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A (6, 6), B (6,), E (6,)) of the plant at rest, SI units, x5 in Pa."""
    theta = p.alpha * p.area
    a = np.zeros((6, 6))
    a[0, 1] = 1.0
    a[1] = [-p.k_a / p.m_b, -p.c_a / p.m_b, p.k_a / p.m_b, p.c_a / p.m_b, p.area / p.m_b, 0.0]
    a[2, 3] = 1.0
    a[3] = [p.k_a / p.m_us, p.c_a / p.m_us, -(p.k_a + p.k_t) / p.m_us, -p.c_a / p.m_us, -p.area / p.m_us, 0.0]
    a[4] = [0.0, -theta, 0.0, theta, -p.beta, p.gamma * math.sqrt(p.p_s)]
    a[5, 5] = -1.0 / p.tau
    b = np.zeros(6)
    b[5] = 1.0 / p.tau
    e = np.zeros(6)
    e[3] = p.k_t / p.m_us
    return a, b, e
