"""The team as one Gymnasium agent: ``gymnasium.make("buvc/Coverage-v0", scenario=...)``.

The joint action is ``(n, 2)`` (each row a robot's desired velocity as a fraction of
``max_speed``, ``Box(-1, 1)``), the observation ``(n, D)`` (each row
:mod:`buvc.envs.observe`'s), the reward the team's (the mean of the per-robot rewards:
for the shared rewards, the shared value). ``info`` holds ``(n, ...)`` arrays of the
PettingZoo infos (``position``, ``estimate``, ``radius``, ``centroid``, ``target``,
``clipped``) and the scalar ``cost``.

Examples
--------
>>> import gymnasium, buvc.envs
>>> env = gymnasium.make("buvc/Coverage-v0", scenario="paper-2",
...                      overrides=["grid.resolution=0.05"])
>>> obs, info = env.reset(seed=1)
>>> obs.shape, info["position"].shape
((9, 26), (9, 2))
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> bool(info["clipped"].dtype == bool), terminated or truncated
(True, False)
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium
import numpy as np
from gymnasium import spaces

from buvc.config.scenario import Scenario
from buvc.envs import core, observe
from buvc.envs.parallel import scenario_of

ENV_ID = "buvc/Coverage-v0"


def info_of(model: core.Model, state: core.EnvState) -> dict:
    """The joint info: per-robot arrays and the cells' cost."""
    return {
        "position": state.positions.copy(),
        "estimate": state.estimates,
        "radius": np.array(model.scenario.robots.radii, float),
        "centroid": state.partition.centroids.copy(),
        "target": state.targets.copy(),
        "clipped": state.clipped.copy(),
        "cost": float(state.partition.cost),
        "iteration": int(state.iteration),
    }


class CoverageEnv(gymnasium.Env):
    """The Gymnasium environment (parameters as :class:`buvc.envs.parallel.CoverageParallelEnv`)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: str | Scenario = "paper-6",
        overrides: Sequence[str] | None = None,
        neighbors: int = 6,
        reward: str = "cost",
        start: str = "scenario",
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError("buvc's environments have no render mode (see buvc.live)")
        self.render_mode = render_mode
        self.model = core.Model.of(scenario_of(scenario, overrides), neighbors, reward, start)
        n = self.model.n
        low, high = self._limits = observe.bounds(self.model)
        self.observation_space = spaces.Box(
            np.tile(low, (n, 1)), np.tile(high, (n, 1)), dtype=np.float32
        )
        self.action_space = spaces.Box(-1.0, 1.0, (n, 2), dtype=np.float32)
        self._state: core.EnvState | None = None
        self._noise: np.random.Generator | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Iteration 0 (seeding as :meth:`CoverageParallelEnv.reset`; random starts draw
        from ``self.np_random``)."""
        super().reset(seed=seed)
        if seed is not None:
            self._noise = None
        self._state = core.reset_state(self.model, self.np_random, seed, self._noise)
        self._noise = self._state.noise
        obs = observe.observations(self.model, self._state, self._limits)
        return obs, info_of(self.model, self._state)

    def step(self, action):
        """The joint action through the safe step."""
        if self._state is None:
            raise RuntimeError("call reset() first")
        before = self._state
        after = core.step_state(self.model, before, action)
        self._state = after
        obs = observe.observations(self.model, after, self._limits)
        reward = float(core.rewards(self.model, before, after).mean())
        return obs, reward, after.terminated, after.truncated, info_of(self.model, after)
