"""Distances on the 4-connected grid: Euclidean matrices, geodesic BFS maps and A*.

DARP (Kapoutsis, Chatzichristofis, Kosmatopoulos, "DARP: Divide Areas Algorithm for Optimal
Multi-Robot Coverage Path Planning", J. Intell. Robot. Syst. 86, 2017, eq. 5) starts from the
Euclidean distance of every cell to each robot. Huang, Li and Zhao ("A Multi-robot Coverage Path
Planning Algorithm Based on Improved DARP Algorithm", Section 2.3, eqs. 15-16) replace it with
the A* path length under the Manhattan heuristic. One breadth-first search per robot gives the
whole row of such lengths at once (on a unit-cost 4-grid A* with an admissible, consistent
heuristic returns a shortest path, so both agree); here that search is
:func:`scipy.sparse.csgraph.dijkstra` on a grid graph built once with numpy.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from coverage_envs.grid_map import Cell, GridMap

#: UF priority order of the paper (Section 3.2): up, left, down, right, as (d_row, d_col).
NEIGHBOURS: tuple[Cell, ...] = ((-1, 0), (0, -1), (1, 0), (0, 1))


def _free_array(grid: GridMap | np.ndarray, free: bool = False) -> np.ndarray:
    """The free mask of a GridMap, or of an obstacle (``free=False``) / free array."""
    if isinstance(grid, GridMap):
        return np.asarray(grid.free)
    array = np.asarray(grid, dtype=bool)
    return array if free else ~array


def grid_graph(free: np.ndarray) -> csr_matrix:
    """Unit-weight undirected 4-neighbour graph over all cells (edges only between free cells).

    Node ``k`` is the cell ``divmod(k, cols)``; blocked cells are isolated nodes.
    """
    rows, cols = free.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    horizontal = free[:, :-1] & free[:, 1:]
    vertical = free[:-1, :] & free[1:, :]
    src = np.concatenate([index[:, :-1][horizontal], index[:-1, :][vertical]])
    dst = np.concatenate([index[:, 1:][horizontal], index[1:, :][vertical]])
    data = np.ones(2 * src.size)
    graph = coo_matrix(
        (data, (np.concatenate([src, dst]), np.concatenate([dst, src]))), shape=(rows * cols, rows * cols)
    )
    return graph.tocsr()


def geodesic_distance_maps(free: np.ndarray, sources: Sequence[Cell], graph: csr_matrix | None = None) -> np.ndarray:
    """Shortest 4-neighbour path length from each source to every cell.

    Args:
        free: ``(rows, cols)`` boolean mask of passable cells.
        sources: ``(row, col)`` cells (free).
        graph: A precomputed :func:`grid_graph` of ``free`` (built when omitted).

    Returns:
        ``(len(sources), rows, cols)`` float array; ``inf`` where a cell is blocked or not
        connected to the source.
    """
    free = np.asarray(free, dtype=bool)
    rows, cols = free.shape
    if len(sources) == 0:
        return np.zeros((0, rows, cols))
    graph = grid_graph(free) if graph is None else graph
    indices = [int(r) * cols + int(c) for r, c in sources]
    # The grid graph is symmetric, so the directed search is the undirected one without
    # scipy's per-call transpose.
    dist = dijkstra(graph, directed=True, indices=indices, unweighted=True)
    return np.asarray(dist).reshape(len(sources), rows, cols)


def distance_to_set(
    free: np.ndarray, mask: np.ndarray, graph: csr_matrix | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic distance of every cell to the nearest cell of ``mask``, and which cell that is.

    Returns:
        ``(dist, source)``: ``(rows, cols)`` float distances (``inf`` if unreachable) and the
        flat index of the nearest ``mask`` cell (``-1`` if unreachable).
    """
    free = np.asarray(free, dtype=bool)
    rows, cols = free.shape
    targets = np.flatnonzero(np.asarray(mask, dtype=bool) & free)
    if targets.size == 0:
        return np.full((rows, cols), np.inf), np.full((rows, cols), -1, dtype=np.int64)
    graph = grid_graph(free) if graph is None else graph
    dist, _, source = dijkstra(
        graph, directed=True, indices=targets, unweighted=True, min_only=True, return_predecessors=True
    )
    return np.asarray(dist).reshape(rows, cols), np.asarray(source, dtype=np.int64).reshape(rows, cols)


def euclidean_distance_maps(shape: tuple[int, int], sources: Sequence[Cell]) -> np.ndarray:
    """Euclidean distance from each source to every cell, ``(len(sources), rows, cols)`` (DARP eq. 5)."""
    rows, cols = shape
    rr, cc = np.mgrid[0:rows, 0:cols]
    points = np.asarray(sources, dtype=float).reshape(-1, 2)
    return np.sqrt((rr[None] - points[:, 0, None, None]) ** 2 + (cc[None] - points[:, 1, None, None]) ** 2)


def manhattan(a: Cell, b: Cell) -> int:
    """``|row_a - row_b| + |col_a - col_b|``, the A* heuristic of the paper (eq. 15)."""
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


def astar(grid: GridMap | np.ndarray, start: Sequence[int], goal: Sequence[int]) -> list[Cell] | None:
    """Shortest 4-neighbour path by A* with a binary heap and the Manhattan heuristic (paper Table 1).

    Args:
        grid: A :class:`GridMap` or a boolean obstacle array ``(rows, cols)``.
        start: ``(row, col)`` start cell.
        goal: ``(row, col)`` goal cell.

    Returns:
        The cells from ``start`` to ``goal`` inclusive, or ``None`` when the goal cannot be
        reached.

    Raises:
        ValueError: when ``start`` or ``goal`` is off the map or blocked.
    """
    free = _free_array(grid)
    rows, cols = free.shape
    s: Cell = (int(start[0]), int(start[1]))
    g: Cell = (int(goal[0]), int(goal[1]))
    for name, cell in (("start", s), ("goal", g)):
        if not (0 <= cell[0] < rows and 0 <= cell[1] < cols):
            raise ValueError(f"{name} (row={cell[0]}, col={cell[1]}) is off the map of {rows} x {cols}")
        if not free[cell]:
            raise ValueError(f"{name} (row={cell[0]}, col={cell[1]}) is on an obstacle")
    best = {s: 0}
    parent: dict[Cell, Cell] = {}
    counter = 0
    heap: list[tuple[int, int, int, Cell]] = [(manhattan(s, g), 0, counter, s)]
    closed: set[Cell] = set()
    while heap:
        _, cost, _, cell = heapq.heappop(heap)
        if cell in closed:
            continue
        if cell == g:
            path = [cell]
            while cell in parent:
                cell = parent[cell]
                path.append(cell)
            return path[::-1]
        closed.add(cell)
        for dr, dc in NEIGHBOURS:
            nxt = (cell[0] + dr, cell[1] + dc)
            if not (0 <= nxt[0] < rows and 0 <= nxt[1] < cols) or not free[nxt] or nxt in closed:
                continue
            new_cost = cost + 1
            if new_cost < best.get(nxt, 1 << 62):
                best[nxt] = new_cost
                parent[nxt] = cell
                counter += 1
                heapq.heappush(heap, (new_cost + manhattan(nxt, g), new_cost, counter, nxt))
    return None
