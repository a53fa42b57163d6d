"""The Gymnasium environment: the checker passes, and it is the offline simulator bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from quarter_car_plant.parameters import PlantParameters  # noqa: E402
from road_profile.iso8608 import ISO8608Road  # noqa: E402
from road_profile.profiles import CosineBump  # noqa: E402
from suspension_controllers.policy_law import policy_law  # noqa: E402
from suspension_controllers.registry import make_controller  # noqa: E402
from suspension_sim.gym_env import SuspensionEnv  # noqa: E402
from suspension_sim.simulator import SimulationSettings, simulate  # noqa: E402

SETTINGS = SimulationSettings(duration=1.0, rate_hz=1000.0, substeps=10, delay_steps=1)


class Replay:
    """A 'controller' for simulate() that sends a given command sequence."""

    name = "replay"

    def __init__(self, commands: np.ndarray) -> None:
        self.commands = commands
        self.k = 0

    def reset(self, x: Any, t: float = 0.0, xb: Any = None, theta_hat: Any = None) -> None:
        self.k = 0

    def step(self, t: float, x: Any, dt: float) -> float:
        u = float(self.commands[min(self.k, len(self.commands) - 1)])
        self.k += 1
        return u

    def internal_state(self) -> dict[str, Any]:
        return {}


def test_check_env_passes() -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(SuspensionEnv(settings=SETTINGS), skip_render_check=True)
    check_env(SuspensionEnv(settings=SETTINGS, randomise=True), skip_render_check=True)


@pytest.mark.parametrize("road", [CosineBump(), ISO8608Road(road_class="D", seed=3)])
def test_a_rollout_is_the_offline_simulator_bit_for_bit(road: Any) -> None:
    rng = np.random.default_rng(5)
    n = SETTINGS.n_steps
    # commands beyond the amplifier's 1 V too: both clip them the same way
    commands = np.concatenate([rng.uniform(-0.005, 0.005, n - 5), [3.0, -3.0, 0.5, -0.5, 0.0]])
    plant = PlantParameters().with_alpha_scale(1.05)
    # random commands may well pass the travel limit: the episode goes on (the simulator's does)
    env = SuspensionEnv(road, plant, settings=SETTINGS, terminate_on_travel=False)
    obs, _ = env.reset(seed=1)
    states = [obs]
    for k in range(n):
        obs, _, terminated, truncated, _ = env.step(np.array([commands[k]]))
        states.append(obs)
        assert not terminated
    assert truncated
    reference = simulate(Replay(commands), road, plant, settings=SETTINGS)
    assert np.array_equal(np.array(states), reference.states)
    assert np.max(np.abs(reference.states[:, 0])) > 1e-4  # the car moved


def test_a_policy_trained_in_the_env_runs_as_a_law_with_the_same_states() -> None:
    law_cls = policy_law("skyhook_like_policy", lambda obs: -0.002 * obs[1])
    result = simulate(law_cls(), CosineBump(), settings=SETTINGS)
    env = SuspensionEnv(settings=SETTINGS)
    obs, _ = env.reset(seed=0)
    states = [obs]
    for _ in range(SETTINGS.n_steps):
        obs, *_ = env.step(np.array([-0.002 * obs[1]]))
        states.append(obs)
    assert np.array_equal(np.array(states), result.states)
    assert not np.array_equal(result.states, simulate(make_controller("passive"), settings=SETTINGS).states)


def test_reward_and_travel_termination() -> None:
    env = SuspensionEnv(settings=SETTINGS)
    env.reset(seed=0)
    obs, reward, *_ = env.step(np.array([0.0]))
    assert reward <= 0.0
    # a command held at the amplifier's limit drives the piston to the 8 cm travel limit: terminated
    env.reset(seed=0)
    for _ in range(SETTINGS.n_steps):
        obs, reward, terminated, truncated, info = env.step(np.array([1.0]))
        if terminated or truncated:
            break
    assert terminated and info["reason"] in ("travel_limit", "diverged") and reward < -50.0


def test_seeds_repeat_the_randomised_roads_and_plants() -> None:
    env = SuspensionEnv(settings=SETTINGS, randomise=True)
    env.reset(seed=11)
    first = (env.road, env.params)
    env.reset(seed=12)
    assert (env.road, env.params) != first
    env.reset(seed=11)
    assert (env.road, env.params) == first
