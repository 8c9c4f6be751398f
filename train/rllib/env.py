"""The coverage env as an RLlib multi-agent env, with the action mask in the observation.

:class:`MaskedCoverageEnv` is RLlib's own ``ParallelPettingZooEnv`` around
:class:`~coverage_envs.grid_coverage.GridCoverageEnv`, with each agent's observation turned
into the ``Dict`` that RLlib's action-masking modules expect::

    {"observations": Box(0, 1, (C, 2r + 1, 2r + 1)), "action_mask": Box(0, 1, (5,))}

(the mask is the env's ``info[agent]["action_mask"]`` as float32: 1 where the move stays on
the map and off obstacles). Rewards, terminations, truncations and infos are the env's.

The env is registered with Ray Tune's registry under :data:`ENV_NAME` by
:func:`register`, with the module-level creator :func:`make_env`: the registry travels to
every env runner of the cluster (remote runners import ``train.rllib.env`` and find the
creator), which a bare ``gym.make`` id registered only in the driver does not.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

from coverage_envs.grid_coverage import GridCoverageEnv

#: Name of the env in Ray's registry (``PPOConfig().environment(ENV_NAME, env_config=...)``).
ENV_NAME = "coverage_envs/grid_coverage_masked"

#: Keys of each agent's observation dict.
OBS_KEY = "observations"
MASK_KEY = "action_mask"


def masked_space(observation_space: spaces.Box, n_actions: int) -> spaces.Dict:
    """The ``Dict`` space of one agent: its observation ``Box`` and the float32 action mask."""
    return spaces.Dict({OBS_KEY: observation_space, MASK_KEY: spaces.Box(0.0, 1.0, (n_actions,), np.float32)})


class MaskedCoverageEnv(ParallelPettingZooEnv):  # type: ignore[misc]
    """``ParallelPettingZooEnv(GridCoverageEnv(**config))`` with ``Dict`` observations.

    Args:
        config: Keyword arguments of :class:`GridCoverageEnv` (an RLlib ``EnvContext`` is
            a dict of them plus the runner's indices, which are not passed on).
    """

    def __init__(self, config: dict[str, Any] | None = None) -> None:
        super().__init__(GridCoverageEnv(**dict(config or {})))
        env = self.par_env
        self.possible_agents: list[Any] = list(env.possible_agents)
        self.agents = list(env.agents)
        self._agent_ids = set(self.possible_agents)
        self.observation_spaces: dict[Any, spaces.Space[Any]] = {
            agent: masked_space(env.observation_space(agent), int(env.action_space(agent).n))
            for agent in self.possible_agents
        }
        self.action_spaces: dict[Any, spaces.Space[Any]] = {
            agent: env.action_space(agent) for agent in self.possible_agents
        }
        self.observation_space = spaces.Dict(self.observation_spaces)
        self.action_space = spaces.Dict(self.action_spaces)

    @staticmethod
    def with_masks(observations: dict[str, Any], infos: dict[str, dict[str, Any]]) -> dict[str, Any]:
        """Each agent's observation and its info's action mask as one ``Dict`` observation."""
        return {
            agent: {OBS_KEY: obs, MASK_KEY: np.asarray(infos[agent][MASK_KEY], dtype=np.float32)}
            for agent, obs in observations.items()
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[Any, Any], dict[Any, Any]]:
        observations, infos = super().reset(seed=seed, options=options)
        self.agents = list(self.par_env.agents)
        return self.with_masks(observations, infos), infos

    def step(self, action_dict: dict[Any, Any]) -> tuple[Any, Any, Any, Any, Any]:
        observations, rewards, terminateds, truncateds, infos = super().step(action_dict)
        self.agents = list(self.par_env.agents)
        return self.with_masks(observations, infos), rewards, terminateds, truncateds, infos


def make_env(config: dict[str, Any] | None = None) -> MaskedCoverageEnv:
    """The env creator registered under :data:`ENV_NAME` (module level, so runners import it)."""
    return MaskedCoverageEnv(config)


def register() -> str:
    """Register :func:`make_env` with Ray Tune's registry (needs a connected Ray); returns the name."""
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_env)
    return ENV_NAME
