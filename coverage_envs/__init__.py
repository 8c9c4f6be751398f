"""coverage-envs: Gymnasium / PettingZoo environments for multi-robot coverage path planning.

Maps (:class:`GridMap`, :func:`load_map`, generators), the shared score
(:func:`compute_metrics`) and the environments (``gym.make("GridCoverage-v0")`` and
``coverage_envs.grid_coverage_v0.parallel_env()``).
"""

from __future__ import annotations

from coverage_envs.actions import Action
from coverage_envs.grid_map import GridMap
from coverage_envs.map_generators import generator_from_spec, paper_map
from coverage_envs.map_io import MapFormatError, bundled_map_names, load_map, save_map
from coverage_envs.metrics import compute_metrics, makespan_lower_bound, path_timing
from coverage_envs.starts import resolve_starts

__version__ = "0.1.0"

__all__ = [
    "Action",
    "GridMap",
    "MapFormatError",
    "bundled_map_names",
    "compute_metrics",
    "generator_from_spec",
    "load_map",
    "makespan_lower_bound",
    "paper_map",
    "path_timing",
    "resolve_starts",
    "save_map",
]
