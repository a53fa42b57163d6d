"""Small local controllers for the simulator, batch and metrics tests (no tests here).

They follow the Controller contract of docs/architecture.md (reset, step, internal_state) and
work on floats and on batch arrays, so the simulator can be tested independently of the real
laws in suspension_controllers.
"""

from __future__ import annotations

from typing import Any


class ZeroCommand:
    """u = 0: the valve stays closed."""

    name = "zero_command"

    def reset(self, x: Any, t: float = 0.0, xb: Any = None, theta_hat: Any = None) -> None:
        self.xb = x[2] if xb is None else xb
        self.theta_hat = 1.5e10 if theta_hat is None else theta_hat

    def step(self, t: float, x: Any, dt: float) -> Any:
        return 0.0 * x[0]

    def internal_state(self) -> dict[str, Any]:
        return {"xb": self.xb, "theta_hat": self.theta_hat}


class LinearFeedback:
    """u = -K x with a first-order filter state xb' = -(xb - x3) so internal state is exercised.

    The gains damp the body and the pressure; they are not a good suspension, only a stable,
    deterministic law for timeline tests.
    """

    name = "linear_feedback"
    gains = (0.0, 0.02, 0.0, -0.02, 2e-10, 0.0)

    def __init__(self, filter_rate: float = 5.0) -> None:
        self.filter_rate = filter_rate

    def reset(self, x: Any, t: float = 0.0, xb: Any = None, theta_hat: Any = None) -> None:
        self.xb = x[2] if xb is None else xb
        self.theta_hat = 1.5e10 if theta_hat is None else theta_hat
        self.last_u: Any = 0.0

    def step(self, t: float, x: Any, dt: float) -> Any:
        g = self.gains
        u = -(g[1] * x[1] + g[3] * x[3] + g[4] * x[4]) + 1e-3 * (self.xb - x[2])
        self.xb = self.xb - self.filter_rate * (self.xb - x[2]) * dt
        self.last_u = u
        return u

    def internal_state(self) -> dict[str, Any]:
        return {"xb": self.xb, "theta_hat": self.theta_hat, "u": self.last_u}


class Recording(LinearFeedback):
    """LinearFeedback that remembers every (t, x, dt) it was asked about."""

    name = "recording"

    def reset(self, x: Any, t: float = 0.0, xb: Any = None, theta_hat: Any = None) -> None:
        super().reset(x, t, xb, theta_hat)
        self.calls: list[tuple[float, tuple[float, ...], float]] = []

    def step(self, t: float, x: Any, dt: float) -> Any:
        self.calls.append((t, tuple(x), dt))
        return super().step(t, x, dt)


class BlowsUpAt:
    """Returns a NaN command from time ``t_bad`` on (a controller that diverged)."""

    name = "blows_up"

    def __init__(self, t_bad: float) -> None:
        self.t_bad = t_bad

    def reset(self, x: Any, t: float = 0.0, xb: Any = None, theta_hat: Any = None) -> None:
        self.xb = x[2]

    def step(self, t: float, x: Any, dt: float) -> Any:
        return float("nan") if t >= self.t_bad - 1e-12 else 0.001

    def internal_state(self) -> dict[str, Any]:
        return {"xb": self.xb, "theta_hat": 0.0}
