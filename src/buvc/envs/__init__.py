"""Learning environments over the BUVC safety layer (extra ``buvc[learn]``).

:func:`parallel_env` is the PettingZoo ``ParallelEnv`` (one agent per robot);
importing this package registers the Gymnasium environment ``"buvc/Coverage-v0"``
(the whole team as one agent). Both step the system of ``buvc run`` with the
controller replaced by the policy: every action goes through the same safe step, so
no policy can make two robots, or a robot and a wall, touch (docs/learning.md).

Examples
--------
>>> from buvc.envs import parallel_env
>>> env = parallel_env("paper-6", overrides=["grid.resolution=0.05"])
>>> env.possible_agents[:2], env.action_space("robot_0").shape
(['robot_0', 'robot_1'], (2,))
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium

from buvc.config.scenario import Scenario
from buvc.envs.gym import ENV_ID, CoverageEnv
from buvc.envs.parallel import CoverageParallelEnv

__all__ = ["ENV_ID", "CoverageEnv", "CoverageParallelEnv", "parallel_env"]


def parallel_env(
    scenario: str | Scenario,
    overrides: Sequence[str] | None = None,
    **options,
) -> CoverageParallelEnv:
    """The PettingZoo environment of ``scenario`` (options: ``neighbors``, ``reward``,
    ``start``; see :class:`~buvc.envs.parallel.CoverageParallelEnv`)."""
    return CoverageParallelEnv(scenario, overrides, **options)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="buvc.envs.gym:CoverageEnv")
