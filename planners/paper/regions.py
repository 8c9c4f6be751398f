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
from planners.paper.distances import distance_to_set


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


def grow_balanced(labels: np.ndarray, allowed: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Assign unassigned ``allowed`` cells one at a time to the least-loaded adjacent territory.

    Each territory's load starts at the ``cost`` of its cells; the territory with the lowest
    load takes the oldest unassigned cell on its frontier (breadth-first within a territory),
    so territories stay 4-connected while their estimated walk times stay level. Cells no
    territory can reach stay ``-1``.
    """
    import heapq
    from collections import deque

    labels = np.array(labels, dtype=np.int64, copy=True)
    allowed = np.asarray(allowed, dtype=bool)
    rows, cols = labels.shape
    n = int(labels.max()) + 1 if (labels >= 0).any() else 0
    loads = np.bincount(labels[labels >= 0], weights=cost[labels >= 0], minlength=n)
    open_cells = allowed & (labels < 0)
    frontiers: list[deque[tuple[int, int]]] = [deque() for _ in range(n)]
    # Seed each frontier with the unassigned neighbours of the territory, in row-major order.
    for dr, dc in ((-1, 0), (0, -1), (1, 0), (0, 1)):
        shifted = np.full_like(labels, -1)
        src = labels[max(0, dr) : rows + min(0, dr), max(0, dc) : cols + min(0, dc)]
        shifted[max(0, -dr) : rows + min(0, -dr), max(0, -dc) : cols + min(0, -dc)] = src
        for r, c in np.argwhere(open_cells & (shifted >= 0)):
            frontiers[int(shifted[r, c])].append((int(r), int(c)))
    heap = [(float(loads[i]), i) for i in range(n) if frontiers[i]]
    heapq.heapify(heap)
    while heap:
        load, robot = heapq.heappop(heap)
        frontier = frontiers[robot]
        while frontier and labels[frontier[0]] >= 0:
            frontier.popleft()
        if not frontier:
            continue
        cell = frontier.popleft()
        labels[cell] = robot
        load += float(cost[cell])
        r, c = cell
        for nb in ((r - 1, c), (r, c - 1), (r + 1, c), (r, c + 1)):
            if 0 <= nb[0] < rows and 0 <= nb[1] < cols and allowed[nb] and labels[nb] < 0:
                frontier.append(nb)
        heapq.heappush(heap, (load, robot))
    return labels
