"""coverage-envs: Gymnasium / PettingZoo environments for multi-robot coverage path planning.

Maps (:class:`GridMap`, :func:`load_map`, generators), the shared score
(:func:`compute_metrics`) and the environments (``gym.make("GridCoverage-v0")`` and
``coverage_envs.grid_coverage_v0.parallel_env()``).
"""

from __future__ import annotations

import gymnasium
import pettingzoo

from coverage_envs.actions import Action
from coverage_envs.env_config import EnvConfig
from coverage_envs.grid_map import GridMap
from coverage_envs.lower_bounds import rank_cover_size, relaxation_lower_bound, turn_lower_bound
from coverage_envs.map_generators import generator_from_spec, paper_map
from coverage_envs.map_io import MapFormatError, bundled_map_names, load_map, save_map
from coverage_envs.metrics import compute_metrics, makespan_lower_bound, path_timing
from coverage_envs.starts import resolve_starts

__version__ = "0.1.0"

#: Gymnasium id of the single-env (centralised) version, registered on import.
GYM_ENV_ID = "GridCoverage-v0"
#: PettingZoo registry id of the multi-agent version (``pettingzoo.make("parallel", ...)``).
PETTINGZOO_ENV_ID = "coverage_envs/grid_coverage_v0"


def _register() -> None:
    """Register the environments with Gymnasium and PettingZoo (once per process)."""
    if GYM_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=GYM_ENV_ID, entry_point="coverage_envs.gym_env:GridCoverageGymEnv")
    # PettingZoo has a registry from 1.27 on; older releases (which AgileRL pins) run the env
    # as well, they just have no ``pettingzoo.make`` to register with.
    register = getattr(pettingzoo, "register", None)
    if register is None:
        return
    normalised = PETTINGZOO_ENV_ID.replace("_v0", "-v0")
    if normalised not in pettingzoo.parallel_registry:
        register("parallel", PETTINGZOO_ENV_ID, entry_point="coverage_envs.grid_coverage_v0:parallel_env")
    if normalised not in pettingzoo.aec_registry:
        register("aec", PETTINGZOO_ENV_ID, entry_point="coverage_envs.grid_coverage_v0:env")


_register()

__all__ = [
    "GYM_ENV_ID",
    "PETTINGZOO_ENV_ID",
    "Action",
    "EnvConfig",
    "GridMap",
    "MapFormatError",
    "bundled_map_names",
    "compute_metrics",
    "generator_from_spec",
    "load_map",
    "makespan_lower_bound",
    "paper_map",
    "path_timing",
    "rank_cover_size",
    "relaxation_lower_bound",
    "resolve_starts",
    "save_map",
    "turn_lower_bound",
]
