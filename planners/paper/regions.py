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

import heapq
from array import array
from collections import deque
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


def repair(
    labels: np.ndarray, allowed: np.ndarray, seeds: Sequence[Cell | None], cost: np.ndarray | None = None
) -> np.ndarray:
    """Keep each robot's component containing its seed, drop its other parts, regrow.

    Robots whose seed is ``None`` keep nothing (their cells are regrown to the others). The
    dropped cells go to the geodesically nearest territory, or given ``cost`` (per cell) first
    to the least-loaded adjacent one (:func:`grow_balanced`), which keeps the shares level.
    """
    labels = np.array(labels, dtype=np.int64, copy=True)
    kept = np.full(labels.shape, -1, dtype=np.int64)
    for robot, seed in enumerate(seeds):
        if seed is None:
            continue
        labels[seed] = robot
        kept[seed_component(labels == robot, seed)] = robot
    if cost is not None:
        kept = grow_balanced(kept, np.asarray(allowed, dtype=bool), cost)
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

    The loop runs on flat :mod:`array` buffers (no numpy scalar per cell), so its cost per
    cell is a few heap and deque operations.
    """
    labels = np.array(labels, dtype=np.int64, copy=True)
    allowed = np.asarray(allowed, dtype=bool)
    rows, cols = labels.shape
    n = int(labels.max()) + 1 if (labels >= 0).any() else 0
    loads = np.bincount(labels[labels >= 0], weights=cost[labels >= 0], minlength=n)
    frontiers = _initial_frontiers(labels, allowed & (labels < 0), n)
    flat = array("q", labels.ravel().tobytes())
    passable = allowed.ravel().tobytes()
    costs = array("d", np.asarray(cost, dtype=float).ravel().tobytes())
    last_row = (rows - 1) * cols
    heap = [(float(loads[i]), i) for i in range(n) if frontiers[i]]
    heapq.heapify(heap)
    while heap:
        load, robot = heapq.heappop(heap)
        frontier = frontiers[robot]
        append, popleft = frontier.append, frontier.popleft
        # The robot keeps taking cells while it stays the least loaded (what popping it again
        # from the heap would give), so the heap is touched once per run of cells.
        while True:
            while frontier and flat[frontier[0]] >= 0:
                popleft()
            if not frontier:
                break
            k = popleft()
            flat[k] = robot
            load += costs[k]
            c = k % cols
            # Up, left, down, right (the order of NEIGHBOURS).
            if k >= cols and passable[k - cols] and flat[k - cols] < 0:
                append(k - cols)
            if c > 0 and passable[k - 1] and flat[k - 1] < 0:
                append(k - 1)
            if k < last_row and passable[k + cols] and flat[k + cols] < 0:
                append(k + cols)
            if c < cols - 1 and passable[k + 1] and flat[k + 1] < 0:
                append(k + 1)
            if heap and (load, robot) > heap[0]:
                heapq.heappush(heap, (load, robot))
                break
    return np.frombuffer(flat, dtype=np.int64).reshape(rows, cols).copy()


def _initial_frontiers(labels: np.ndarray, open_cells: np.ndarray, n: int) -> list[deque[int]]:
    """Per territory, the flat indices of the ``open_cells`` next to it: for each direction (up,
    left, down, right) in turn, the cells whose neighbour that way is in it, in row-major order."""
    rows, cols = labels.shape
    frontiers: list[deque[int]] = [deque() for _ in range(n)]
    for dr, dc in ((-1, 0), (0, -1), (1, 0), (0, 1)):
        shifted = np.full_like(labels, -1)
        src = labels[max(0, dr) : rows + min(0, dr), max(0, dc) : cols + min(0, dc)]
        shifted[max(0, -dr) : rows + min(0, -dr), max(0, -dc) : cols + min(0, -dc)] = src
        cells = np.flatnonzero(open_cells & (shifted >= 0))
        owners = shifted.ravel()[cells]
        order = np.argsort(owners, kind="stable")
        bounds = np.searchsorted(owners[order], np.arange(n + 1))
        for robot in range(n):
            frontiers[robot].extend(cells[order[bounds[robot] : bounds[robot + 1]]].tolist())
    return frontiers
