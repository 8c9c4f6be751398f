"""Territory bookkeeping shared by the division steps: connectivity tests, repair and growth.

A division is an int array of robot indices (``-1`` = unassigned or not to be assigned).
Growth assigns every unassigned allowed cell to the territory nearest to it along the grid
(one multi-source Dijkstra, :func:`scipy.sparse.csgraph.dijkstra` with ``min_only``); since
each cell inherits the source of its shortest-path predecessor, every grown territory stays
4-connected. This is the "geodesic Voronoi split repaired for connectivity" used as DARP's
fallback (Kapoutsis et al., DARP, J. Intell. Robot. Syst. 86, 2017, Section 4 requires each
robot's region to be connected and to contain its start).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from coverage_envs.grid_map import FOUR_CONNECTED, Cell
from planners.distances import distance_to_set


def seed_component(mask: np.ndarray, seed: Cell) -> np.ndarray:
    """The 4-connected component of ``mask`` that contains ``seed`` (empty if seed not in mask)."""
    if not mask[seed]:
        return np.zeros_like(mask, dtype=bool)
    labels, _ = ndimage.label(mask, structure=FOUR_CONNECTED)
    return labels == labels[seed]


def is_connected(mask: np.ndarray) -> bool:
    """True when the True cells of ``mask`` form one 4-connected component (or none)."""
    _, count = ndimage.label(mask, structure=FOUR_CONNECTED)
    return bool(count <= 1)


def grow(labels: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """Assign each unassigned ``allowed`` cell to the geodesically nearest territory.

    Args:
        labels: ``(rows, cols)`` int array, robot index or ``-1``.
        allowed: Cells that may be assigned (and walked through); labelled cells count as allowed.

    Returns:
        A new label array; allowed cells not connected to any territory stay ``-1``.
    """
    labels = np.array(labels, dtype=np.int64, copy=True)
    allowed = np.asarray(allowed, dtype=bool) | (labels >= 0)
    todo = allowed & (labels < 0)
    if not todo.any() or not (labels >= 0).any():
        return labels
    _, source = distance_to_set(allowed, labels >= 0)
    reached = todo & (source >= 0)
    labels[reached] = labels.ravel()[source[reached]]
    return labels


def repair(labels: np.ndarray, allowed: np.ndarray, seeds: Sequence[Cell | None]) -> np.ndarray:
    """Keep each robot's component containing its seed, drop its other parts, regrow.

    Robots whose seed is ``None`` keep nothing (their cells are regrown to the others).
    """
    labels = np.array(labels, dtype=np.int64, copy=True)
    kept = np.full(labels.shape, -1, dtype=np.int64)
    for robot, seed in enumerate(seeds):
        if seed is None:
            continue
        labels[seed] = robot
        kept[seed_component(labels == robot, seed)] = robot
    return grow(kept, allowed)


def territories_valid(labels: np.ndarray, seeds: Sequence[Cell]) -> bool:
    """Every robot's territory is 4-connected and contains its seed."""
    return all(
        labels[seed] == robot and is_connected(labels == robot) for robot, seed in enumerate(seeds)
    )
