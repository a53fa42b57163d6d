"""RK4 over one hold interval for a batch of quarter-cars, on a (6, N) block.

The batch plant's inner loop. At N ~ 256 a numpy call costs ~0.35 us whatever it computes, so
the time goes into the number of calls, not the arithmetic. This is ``scaled_vector_field``
inside ``rk4_hold_scalar6``, written for that:

- every result goes into a buffer allocated once, its row views made once (slicing costs a third
  of an operation), ufuncs called with positional outputs;
- constants are arrays: a Python float operand costs numpy ~40 % more than an array;
- operations share a call only where the rows are contiguous blocks (zeta and s; the stage
  updates of all six components): strided or broadcast operands fall off numpy's fast loop and
  cost more than the calls they save;
- the spool's hard stop is decided once per interval, not at every stage (``_spool_plan``).

Each member sees exactly the floating-point operations of the scalar plant, in the same order,
so member i equals ``QuarterCarPlant(params[i])`` bit for bit (tests/quarter_car_plant/test_plant.py,
tests/quarter_car_plant/test_integrator.py).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from quarter_car_plant.numeric_types import FloatArray, Real
from quarter_car_plant.parameters import StackedParameters

StageField = Callable[[FloatArray, bool], None]
"""field(r, check_stop): one RK4 stage's dy/dt into its buffer, the road heights r [m] of the stage."""

# Stage values are computed in floating point, so bounds on them hold up to a few ulps: the
# stop test is skipped only with this margin.
_STOP_MARGIN = 1.0 - 1e-9


class StackedHoldIntegrator:
    """Integrates N members' scaled states (6, N) over [0, dt] with u held and r = r0 + r' s.

    ``params`` is a ``StackedParameters`` (arrays of shape (N,), shared mu, p_s, spool_limit).
    """

    def __init__(self, params: StackedParameters, substeps: int) -> None:
        n = params.size
        self.size = n
        self.substeps = int(substeps)
        self.spool_limit = float(params.spool_limit)
        f = np.float64
        self._tau_min = float(np.min(params.tau))
        self._mu = np.array(params.mu, dtype=f)
        self._p_s = np.array(params.p_s, dtype=f)
        self._k_c = np.stack([params.k_a, params.c_a]).astype(f)  # rows zeta, s
        self._area = np.array(params.area, dtype=f)
        self._gamma = np.array(params.gamma, dtype=f)
        self._beta = np.array(params.beta, dtype=f)
        # the scalar field evaluates p.alpha * p.area * s left to right: (alpha * area) first
        self._theta = np.array(params.alpha * params.area, dtype=f)
        self._m_b = np.array(params.m_b, dtype=f)
        self._m_us = np.array(params.m_us, dtype=f)
        self._k_t = np.array(params.k_t, dtype=f)
        self._tau = np.array(params.tau, dtype=f)
        self._zero = np.array(0.0)
        self._two = np.array(2.0)
        self._u = np.zeros(n)  # the command the spool sees over the interval (see _spool_plan)
        self._threshold = np.full(n, np.inf)  # |x6| at which a stage tests the stop (_spool_plan)
        self._y = np.empty((6, n))
        self._stage = np.empty((6, n))
        self._k = np.empty((4, 6, n))  # k1..k4; k2, k3 adjacent so 2 k2, 2 k3 is one operation
        self._twice = np.empty((2, 6, n))
        self._acc = np.empty((6, n))
        self._zs = np.empty((2, n))  # zeta, s
        self._spring = np.empty((2, n))  # k_a zeta, c_a s
        self._x5, self._sd, self._force, self._w3, self._a, self._b, self._d = np.empty((7, n))
        y_views = (*self._y, self._y[0:2], self._y[2:4])
        stage_views = (*self._stage, self._stage[0:2], self._stage[2:4])
        # the four stages: k1 at y, k2..k4 at the stage values
        self._fields = [self._make_field(iv, tuple(k)) for iv, k in zip(
            (y_views, stage_views, stage_views, stage_views), self._k
        )]

    def _make_field(self, iv: tuple[FloatArray, ...], kv: tuple[FloatArray, ...]) -> StageField:
        """field(r, check_stop): kv = dy/dt at iv, the operations of ``model.scaled_vector_field``
        in its order. A closure: its buffers and constants are cell variables, quicker to load
        than attributes (a third of the field's own time at N = 256 was lookups)."""
        add, sub, mul, div = np.add, np.subtract, np.multiply, np.divide
        sign, absolute, sqrt, copysign, positive, copyto = (
            np.sign, np.absolute, np.sqrt, np.copysign, np.positive, np.copyto
        )
        x1, x2, x3, x4, y5, x6, x12, x34 = iv
        k1, k2, k3, k4, k5, k6 = kv
        x5, zs, spring, sd, force, w3, a, b, d = (
            self._x5, self._zs, self._spring, self._sd, self._force, self._w3, self._a, self._b, self._d
        )
        spring_a, spring_c, s = spring[0], spring[1], zs[1]
        mu, p_s, k_c, area, gamma, beta, theta = (
            self._mu, self._p_s, self._k_c, self._area, self._gamma, self._beta, self._theta
        )
        m_b, m_us, k_t, tau, u, zero, threshold = (
            self._m_b, self._m_us, self._k_t, self._tau, self._u, self._zero, self._threshold
        )

        def field(r: FloatArray, check_stop: bool) -> None:
            div(y5, mu, x5)
            sub(x12, x34, zs)
            mul(k_c, zs, spring)
            add(spring_a, spring_c, sd)
            mul(area, x5, force)
            # w3 = copysign(sqrt(|d|), d), d = p_s - sgn(x6) x5   (servovalve.flow_factor)
            sign(x6, a)
            mul(a, x5, a)
            sub(p_s, a, d)
            absolute(d, a)
            sqrt(a, a)
            copysign(a, d, w3)
            # mu * (gamma x6 w3 - beta x5 - alpha A s)
            mul(gamma, x6, a)
            mul(a, w3, a)
            mul(beta, x5, b)
            sub(a, b, a)
            mul(theta, s, b)
            sub(a, b, a)
            mul(mu, a, k5)
            # (force - spring_damper) / m_b and (spring_damper - k_t (x3 - r) - force) / m_us
            sub(force, sd, k2)
            div(k2, m_b, k2)
            sub(x3, r, b)
            mul(k_t, b, b)
            sub(sd, b, b)
            sub(b, force, k4)
            div(k4, m_us, k4)
            positive(x2, k1)  # x1' = x2, x3' = x4 (a copy, faster than copyto)
            positive(x4, k3)
            # (u - x6) / tau, zero on the stop when pushed outward   (servovalve.spool_rate)
            sub(u, x6, k6)
            div(k6, tau, k6)
            if check_stop:
                # |x6| - (limit for a member that may reach a stop in this interval, else inf)
                absolute(x6, a)
                sub(a, threshold, a)
                if a.max() >= 0.0:
                    copyto(k6, zero, where=(a >= 0.0) & (x6 * k6 > 0.0))

        return field

    def _spool_plan(self, x6: FloatArray, u: FloatArray, dt: float, h: float) -> bool:
        """Set the command the spool sees and who tests the stop; return whether any stage must.

        The spool obeys x6' = (u - x6)/tau alone, no other state enters. For h <= tau:
        - a spool on its stop and pushed outward has its rate zeroed at the first stage, so it
          stays exactly where it is and every later stage zeroes it again: the same as holding
          u = x6, whose rate (x6 - x6)/tau is that +0.0. Those members get u = x6.
        - every other spool moves toward u, each stage value within (dt/tau)|u - x6| of the
          start; a member for which that cannot reach a stop never has a true stop test.
        The rest (a spool arriving at or leaving a stop within the interval) test at every stage:
        their threshold is the limit, everyone else's is inf. With h > tau all test.
        """
        lim = self.spool_limit
        np.copyto(self._u, u)
        if h > self._tau_min:
            self._threshold.fill(lim)
            return True
        pushing = np.abs(x6) >= lim
        if pushing.any():
            pushing &= x6 * ((u - x6) / self._tau) > 0.0  # spool_rate's test, at the first stage
            np.copyto(self._u, x6, where=pushing)
        risky = (np.abs(x6) + (dt / self._tau) * np.abs(u - x6) >= lim * _STOP_MARGIN) & ~pushing
        if not risky.any():
            return False
        self._threshold.fill(np.inf)
        self._threshold[risky] = lim
        return True

    def integrate(self, y: FloatArray, u: FloatArray, r0: Real, r_rate: Real, dt: float) -> FloatArray:
        """The scaled state after dt, a new (6, N) array (y is not modified)."""
        add, mul = np.add, np.multiply
        substeps = self.substeps
        h = dt / substeps
        hh = 0.5 * h
        h6 = h / 6.0
        h_a, hh_a, h6_a, two = np.array(h), np.array(hh), np.array(h6), self._two
        # the stage times and road values of rk4_hold_scalar6: r0 + r_rate * s, s in float maths
        times = []
        for i in range(substeps):
            ti = 0.0 + i * h
            times += [ti, ti + hh, ti + h]
        road = np.add(r0, np.multiply(r_rate, np.array(times)[:, None]))
        road = np.broadcast_to(road, (3 * substeps, self.size))
        check_stop = self._spool_plan(y[5], u, dt, h)
        field1, field2, field3, field4 = self._fields
        y_now, stage = self._y, self._stage
        k_all, twice, acc = self._k, self._twice, self._acc
        k1, k2, k3, k4 = k_all
        np.copyto(y_now, y)
        for i in range(substeps):
            field1(road[3 * i], check_stop)
            mul(hh_a, k1, stage)
            add(y_now, stage, stage)
            field2(road[3 * i + 1], check_stop)
            mul(hh_a, k2, stage)
            add(y_now, stage, stage)
            field3(road[3 * i + 1], check_stop)
            mul(h_a, k3, stage)
            add(y_now, stage, stage)
            field4(road[3 * i + 2], check_stop)
            # y + h6 * (k1 + 2 k2 + 2 k3 + k4), summed left to right as in the scalar form
            mul(two, k_all[1:3], twice)
            add(k1, twice[0], acc)
            add(acc, twice[1], acc)
            add(acc, k4, acc)
            mul(h6_a, acc, acc)
            add(y_now, acc, y_now)
        return y_now.copy()
