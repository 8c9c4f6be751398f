"""``grid_coverage_v0``: the versioned entry points of the PettingZoo coverage environment.

* ``parallel_env(**kwargs)``: the native :class:`~coverage_envs.grid_coverage.GridCoverageEnv`.
* ``env(**kwargs)``: the AEC version (``parallel_to_aec``, with PettingZoo's order checks).
* ``raw_env(**kwargs)``: the AEC version without the order-enforcing wrapper.

``import coverage_envs`` also registers it with PettingZoo's registry:
``pettingzoo.make("parallel", "coverage_envs/grid_coverage_v0", n_robots=4)``.
Keyword arguments are the fields of :class:`coverage_envs.env_config.EnvConfig`.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from coverage_envs.grid_coverage import GridCoverageEnv

#: Registry id (PettingZoo normalises ``_v0`` to ``-v0``).
ENV_ID = "coverage_envs/grid_coverage_v0"


def parallel_env(**kwargs: Any) -> GridCoverageEnv:
    """The parallel environment (see :mod:`coverage_envs.grid_coverage` for the arguments)."""
    return GridCoverageEnv(**kwargs)


def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC environment without wrappers."""
    return parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs: Any) -> AECEnv:
    """The AEC environment, wrapped in PettingZoo's ``OrderEnforcingWrapper``."""
    return parallel_to_aec(parallel_env(**kwargs))


__all__ = ["ENV_ID", "GridCoverageEnv", "env", "parallel_env", "raw_env"]
