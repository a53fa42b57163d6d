"""A Gymnasium environment over the offline simulator's plant, road, timeline and delay.

``SuspensionEnv`` steps the same ``QuarterCarPlant`` through the same ``SampledPlant`` as
``simulator.simulate`` (the rig timeline of docs/architecture.md: the command of step k is
computed from x_k, applied d = ``delay_steps`` periods later, clipped to the amplifier's limit,
held over the period with the road held first-order), so a rollout with a given command
sequence gives the simulator's states bit for bit.

- observation: the measured state x_k = (x1, x2, x3, x4, x5, x6), float64, SI: body and wheel
  positions [m] in [-1, 1], their velocities [m/s] in [-50, 50], load pressure P_L [Pa] in
  [-20 P_s, 20 P_s] (the plant's validity limits, ``quarter_car_plant.validity``; the locked
  piston reaches 5.7 P_s on the paper's bump), spool position [m] in [-spool_limit, spool_limit]
  (the hard stop). A state outside these bounds ends the episode (``terminated``,
  info["reason"] = "diverged").
- action: the valve command u_k [V], shape (1,), in [-command_limit, command_limit] (1 V).
- reward per step: -(a_b^2 / a_ref^2 + (x1 - x3)^2 / travel_limit^2) dt with a_b the body
  acceleration of the new state and a_ref = 1 m/s^2 (``reward_weights`` scales the two terms);
  passing the 8 cm travel limit ends the episode with ``travel_penalty`` (terminated,
  info["reason"] = "travel_limit") unless ``terminate_on_travel=False``.
- an episode is the simulator's run: N = duration * rate_hz steps (truncated after the last).
- ``reset(seed=...)``: with ``randomise=True`` the road is an ISO 8608 road (class A-E, 5-30 m/s,
  its phase seed drawn) and the plant spread (alpha +-20 %, payload 0-60 kg), the ranges of the
  ``rig score`` robustness set; otherwise the given road (default the paper's bump) and plant.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from quarter_car_plant.model import outputs
from quarter_car_plant.parameters import PlantParameters
from quarter_car_plant.plant import QuarterCarPlant
from quarter_car_plant.sampled_plant import SampledPlant
from quarter_car_plant.validity import POSITION_LIMIT, PRESSURE_LIMIT_FACTOR
from road_profile.iso8608 import ISO8608Road
from road_profile.profiles import CosineBump, RoadProfile
from suspension_sim.simulator import SimulationSettings

ACCELERATION_REFERENCE = 1.0  # [m/s^2] a_ref of the reward
VELOCITY_BOUND = 50.0  # [m/s] of the observation space (the plant has no velocity limit of its own)


class SuspensionEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """The quarter car on the rig timeline, one control period per step (module doc)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        road: RoadProfile | None = None,
        plant_params: PlantParameters | None = None,
        *,
        settings: SimulationSettings | None = None,
        plant_alpha_scale: float = 1.0,
        randomise: bool = False,
        reward_weights: tuple[float, float] = (1.0, 1.0),
        travel_penalty: float = 100.0,
        terminate_on_travel: bool = True,
    ) -> None:
        self.settings = settings or SimulationSettings(duration=3.0, rate_hz=1000.0, substeps=10,
                                                       delay_steps=1)
        if self.settings.compensation != "none":
            raise ValueError("the environment has no delay compensation (the agent is the law)")
        self.base_road = road if road is not None else CosineBump()
        self.base_params = (plant_params or PlantParameters()).with_alpha_scale(plant_alpha_scale)
        self.randomise = bool(randomise)
        self.reward_weights = tuple(float(w) for w in reward_weights)
        self.travel_penalty = float(travel_penalty)
        self.terminate_on_travel = bool(terminate_on_travel)
        p = self.base_params
        # the plant's own validity limits (quarter_car_plant.validity) where it has them
        high = np.array([POSITION_LIMIT, VELOCITY_BOUND, POSITION_LIMIT, VELOCITY_BOUND,
                         PRESSURE_LIMIT_FACTOR * p.p_s, p.spool_limit])
        self._high = high
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        limit = self.settings.command_limit
        self.action_space = spaces.Box(-limit, limit, shape=(1,), dtype=np.float64)
        self._plant: QuarterCarPlant | None = None

    def _draw(self) -> tuple[RoadProfile, PlantParameters]:
        if not self.randomise:
            return self.base_road, self.base_params
        rng = self.np_random
        road = ISO8608Road(road_class=str(rng.choice(list("ABCDE"))), speed=float(rng.uniform(5.0, 30.0)),
                           seed=int(rng.integers(0, 2**31 - 1)))
        params = self.base_params.replace(m_b=self.base_params.m_b + float(rng.uniform(0.0, 60.0)))
        return road, params.with_alpha_scale(float(rng.uniform(0.8, 1.2)))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a new road and plant, put the plant at rest at t = 0; (observation x1..x6, info)."""
        super().reset(seed=seed)
        s = self.settings
        self.road, self.params = self._draw()
        times = s.sample_times()
        heights, rates = self.road.sample(times)
        self._t = times.tolist()
        self._r = np.asarray(heights, dtype=float).tolist()
        self._rd = np.asarray(rates, dtype=float).tolist()
        self._plant = QuarterCarPlant(self.params, [0.0] * 6, s.substeps, kernel=s.plant_kernel)
        self._sampled = SampledPlant(self._plant, s.rate_hz, s.delay_steps, s.initial_command,
                                     s.command_limit)
        self._k = 0
        return self._observation(), {"t": 0.0, "road": self.road}

    def _observation(self) -> np.ndarray:
        assert self._plant is not None
        return np.array(self._plant.state_tuple(), dtype=np.float64)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply the valve command ``action`` [V] for one period; (observation, reward, terminated,
        truncated, info) as Gymnasium defines them."""
        if self._plant is None:
            raise RuntimeError("step() before reset()")
        u = float(np.asarray(action, dtype=float).reshape(-1)[0])
        k = self._k
        applied = self._sampled.next_applied_command(u)
        info: dict[str, Any] = {"t": self._t[k + 1], "applied_command": applied}
        try:
            self._sampled.advance(u, self._r[k], self._rd[k])
        except (FloatingPointError, ValueError) as exc:
            info["reason"] = f"diverged: {exc}"
            return np.zeros(6), -self.travel_penalty, True, False, info
        self._k = k + 1
        obs = self._observation()
        out = outputs(tuple(obs), self.params)
        w_acc, w_travel = self.reward_weights
        dt = self.settings.dt
        reward = -(w_acc * (out.body_acceleration / ACCELERATION_REFERENCE) ** 2
                   + w_travel * (out.suspension_travel / self.params.travel_limit) ** 2) * dt
        terminated = False
        if not (np.all(np.isfinite(obs)) and self.observation_space.contains(obs)):
            info["reason"] = "diverged"
            obs = np.clip(np.nan_to_num(obs), -self._high, self._high)
            terminated, reward = True, -self.travel_penalty
        elif self.terminate_on_travel and abs(out.suspension_travel) > self.params.travel_limit:
            info["reason"] = "travel_limit"
            terminated, reward = True, reward - self.travel_penalty
        truncated = not terminated and self._k >= self.settings.n_steps
        reward = float(reward) if math.isfinite(reward) else -self.travel_penalty
        return obs, reward, terminated, truncated, info
