"""The growth division: territories grown straight on the fine grid from the starts.

On maps with few free mega cells DARP divides little; this candidate grows every territory
from its robot's start, the least-loaded territory taking the next cell of its frontier
(:func:`planners.paper.regions.grow_balanced`, cells weighted by
:meth:`planners.paper.territories.DivisionSetup.cell_cost`).
"""

from __future__ import annotations

import numpy as np

from coverage_envs.grid_map import Cell
from planners.paper.regions import grow, grow_balanced, territories_valid


def growth_division(reachable: np.ndarray, starts: list[Cell], cost: np.ndarray) -> np.ndarray | None:
    """Territories grown from ``starts`` over ``reachable`` by walk cost ``cost`` (``-1`` off
    them), or ``None`` when some territory would not be connected or miss its start."""
    seeds = np.full(reachable.shape, -1, dtype=np.int64)
    for i, s in enumerate(starts):
        seeds[s] = i
    grown = grow(grow_balanced(seeds, reachable, cost), reachable)
    if not territories_valid(grown, starts):
        return None
    grown[~reachable] = -1
    return grown
