"""The team as a PettingZoo ``ParallelEnv``: one agent per robot, every step safe.

Agents ``robot_0 … robot_{n-1}``. Each acts with its desired velocity as a fraction of
``max_speed`` (``Box(-1, 1, (2,))``), which :func:`buvc.envs.core.step_state` passes
through the BUVC safe step of ``buvc run``; each observes what it knows
(:mod:`buvc.envs.observe`); all share the reward (:func:`buvc.envs.core.rewards`).
Every agent is terminated when the stop rule ends the run and truncated at
``stop.max_iterations``; ``env.agents`` is then empty (PettingZoo's convention).

Examples
--------
>>> import numpy as np
>>> from buvc.envs import parallel_env
>>> env = parallel_env("paper-2", overrides=["grid.resolution=0.05"])
>>> obs, infos = env.reset(seed=0)
>>> sorted(infos["robot_0"])
['centroid', 'clipped', 'estimate', 'position', 'radius', 'target']
>>> acts = {a: env.action_space(a).sample() for a in env.agents}
>>> obs, rew, term, trunc, infos = env.step(acts)
>>> len(obs), len(set(rew.values()))
(9, 1)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from buvc.config.scenario import Scenario
from buvc.envs import core, observe


def scenario_of(scenario: str | Scenario, overrides: Sequence[str] | None = None) -> Scenario:
    """A scenario from a built-in name, a YAML path or a :class:`Scenario`, with
    ``--set``-style ``overrides``."""
    from buvc.config.load import load

    if isinstance(scenario, Scenario):
        if overrides:
            raise ValueError("overrides apply to a scenario name or file, not a Scenario")
        return scenario
    return load(scenario, list(overrides or ()))


def infos_of(model: core.Model, state: core.EnvState) -> list[dict[str, Any]]:
    """Each robot's info: its true ``position``, ``estimate``, ``radius``, its cell's
    ``centroid``, its ``target`` and whether its last step was ``clipped``."""
    radii = model.scenario.robots.radii
    cen = state.partition.centroids
    est = state.estimates
    return [
        {
            "position": state.positions[i].copy(),
            "estimate": est[i].copy(),
            "radius": float(radii[i]),
            "centroid": cen[i].copy(),
            "target": state.targets[i].copy(),
            "clipped": bool(state.clipped[i]),
        }
        for i in range(model.n)
    ]


class CoverageParallelEnv(ParallelEnv):
    """The PettingZoo environment (build it with :func:`buvc.envs.parallel_env`).

    Parameters
    ----------
    scenario
        A built-in scenario name, a YAML path, or a :class:`Scenario`.
    overrides
        ``key=value`` settings as for ``buvc run --set``.
    neighbors
        ``K``, the neighbours in each observation (default 6).
    reward
        ``"cost"`` (default), ``"coverage"``, ``"own"`` or ``"negative_cost"``
        (:data:`buvc.envs.core.REWARDS`).
    start
        ``"scenario"`` (default) or ``"random"`` start positions each reset.
    render_mode
        ``None`` (the live view is ``buvc.live``, not ``render``).
    """

    metadata = {"name": "buvc_coverage_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self,
        scenario: str | Scenario,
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
        self.possible_agents = [f"robot_{i}" for i in range(self.model.n)]
        self.agents: list[str] = []
        self._limits = low, high = observe.bounds(self.model)
        self.observation_spaces = {
            a: spaces.Box(low, high, dtype=np.float32) for a in self.possible_agents
        }
        self.action_spaces = {
            a: spaces.Box(-1.0, 1.0, (2,), dtype=np.float32) for a in self.possible_agents
        }
        self._state: core.EnvState | None = None
        self._rng = np.random.default_rng()
        self._noise: np.random.Generator | None = None

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]  # the same object every call (PettingZoo)

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    @property
    def state_now(self) -> core.EnvState:
        """The current :class:`~buvc.envs.core.EnvState` (after :meth:`reset`)."""
        if self._state is None:
            raise RuntimeError("call reset() first")
        return self._state

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Iteration 0. ``seed`` seeds random starts and the localisation noise (the
        noise of ``buvc run --seed`` for the same seed); without it, the first reset
        uses the scenario's seed and later ones continue the streams."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._noise = None
        self._state = core.reset_state(self.model, self._rng, seed, self._noise)
        self._noise = self._state.noise
        self.agents = list(self.possible_agents)
        obs = observe.observations(self.model, self._state, self._limits)
        infos = infos_of(self.model, self._state)
        return (
            {a: obs[i] for i, a in enumerate(self.possible_agents)},
            {a: infos[i] for i, a in enumerate(self.possible_agents)},
        )

    def step(self, actions: dict):
        """Every robot's action through the safe step; robots without one stand still."""
        before = self.state_now
        joint = np.zeros((self.model.n, 2))
        for i, a in enumerate(self.possible_agents):
            if a in actions and actions[a] is not None:
                joint[i] = np.asarray(actions[a], float).reshape(2)
        after = core.step_state(self.model, before, joint)
        self._state = after
        obs = observe.observations(self.model, after, self._limits)
        rew = core.rewards(self.model, before, after)
        infos = infos_of(self.model, after)
        term, trunc = after.terminated, after.truncated
        names = self.agents
        out = (
            {a: obs[i] for i, a in enumerate(self.possible_agents) if a in names},
            {a: float(rew[i]) for i, a in enumerate(self.possible_agents) if a in names},
            {a: term for a in names},
            {a: trunc for a in names},
            {a: infos[i] for i, a in enumerate(self.possible_agents) if a in names},
        )
        if term or trunc:
            self.agents = []
        return out

    def state(self) -> np.ndarray:
        """The global state: every robot's true position, ``(n * 2,)`` (``float32``)."""
        return self.state_now.positions.astype(np.float32).ravel()

    def render(self) -> None:
        return None

    def close(self) -> None:
        self._state = None
