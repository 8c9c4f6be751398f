"""The paper's method: A*-DARP area division and UF-STC coverage walks.

Huang, Li and Zhao, "A Multi-robot Coverage Path Planning Algorithm Based on Improved DARP
Algorithm", on DARP (Kapoutsis et al., J. Intell. Robot. Syst. 86, 2017) and STC (Gabriely
and Rimon, AMAI 31, 2001). Read the modules in this order:

* :mod:`~planners.paper.distances`: Euclidean and geodesic (A*, breadth-first) distance maps
  (:func:`astar`, :func:`geodesic_distance_maps`, :func:`euclidean_distance_maps`).
* :mod:`~planners.paper.mega_grid`: the 2 x 2 mega-cell grid and its small cells (:class:`MegaGrid`).
* :mod:`~planners.paper.regions`: connected territories: growth and repair (:func:`grow`,
  :func:`repair`, :func:`territories_valid`).
* :mod:`~planners.paper.territories`: what DARP divides, its seeds and weights
  (:func:`prepare_division`), and the fine territories of its division (:func:`territories`).
* :mod:`~planners.paper.darp`: DARP's iterative division of the mega cells (:func:`darp`).
* :mod:`~planners.paper.spanning_tree`: a spanning tree of each territory's mega cells
  (:func:`spanning_tree`).
* :mod:`~planners.paper.stc_path`: the STC circumnavigation of that tree (:func:`circumnavigation`).
* :mod:`~planners.paper.uf_compensation`: the small cells the STC loop misses, taken by UF
  spikes (:func:`territory_walk`).
"""

from planners.paper.darp import DarpOptions, DarpResult, darp
from planners.paper.distances import astar, euclidean_distance_maps, geodesic_distance_maps
from planners.paper.mega_grid import MegaGrid
from planners.paper.regions import grow, repair, territories_valid
from planners.paper.spanning_tree import spanning_tree
from planners.paper.stc_path import circumnavigation
from planners.paper.territories import DivisionSetup, prepare_division, territories
from planners.paper.uf_compensation import territory_walk

__all__ = [
    "DarpOptions",
    "DarpResult",
    "DivisionSetup",
    "MegaGrid",
    "astar",
    "circumnavigation",
    "darp",
    "euclidean_distance_maps",
    "geodesic_distance_maps",
    "grow",
    "prepare_division",
    "repair",
    "spanning_tree",
    "territories",
    "territories_valid",
    "territory_walk",
]
