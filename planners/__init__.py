"""Multi-robot coverage path planning: A*-DARP area division + UF-STC coverage paths.

Implements Huang, Li and Zhao, "A Multi-robot Coverage Path Planning Algorithm Based on Improved
DARP Algorithm", on DARP (Kapoutsis et al., J. Intell. Robot. Syst. 86, 2017) and STC
(Gabriely and Rimon, AMAI 31, 2001). Pure functions over numpy arrays.

Example:
    >>> from coverage_envs.map_io import load_map
    >>> from planners import plan
    >>> result = plan(load_map("empty-16-16"), [(0, 0), (15, 15)], method="expert")
    >>> result.metrics["coverage_rate"]
    1.0
"""

from planners.darp import DarpOptions, DarpResult, darp
from planners.distances import astar, euclidean_distance_maps, geodesic_distance_maps
from planners.mega_grid import MegaGrid
from planners.plan import PRESETS, Plan, RobotPlan, plan
from planners.spanning_tree import spanning_tree
from planners.stc_path import circumnavigation
from planners.uf_compensation import territory_walk

__all__ = [
    "PRESETS",
    "DarpOptions",
    "DarpResult",
    "MegaGrid",
    "Plan",
    "RobotPlan",
    "astar",
    "circumnavigation",
    "darp",
    "euclidean_distance_maps",
    "geodesic_distance_maps",
    "plan",
    "spanning_tree",
    "territory_walk",
]
