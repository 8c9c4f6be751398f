"""The geodesic distance to a set of cells (:func:`planners.paper.distances.set_distance`), compiled.

A multi-source breadth-first search on the 4-neighbour grid: the same distances as scipy's
unweighted Dijkstra from every cell of the set (whole numbers of steps, ``inf`` where the set
cannot be reached), without building or walking a sparse graph.
"""

from __future__ import annotations

import numpy as np

from planners.kernels.jit import kernel


@kernel
def bfs_distance(free: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` steps from each cell of ``free`` to the nearest cell of ``mask & free``
    through ``free`` (``inf`` where there is none, and on blocked cells)."""
    rows, cols = free.shape
    dist = np.full((rows, cols), np.inf)
    queue = np.empty(rows * cols, dtype=np.int64)
    tail = 0
    for r in range(rows):
        for c in range(cols):
            if free[r, c] and mask[r, c]:
                dist[r, c] = 0.0
                queue[tail] = r * cols + c
                tail += 1
    head = 0
    while head < tail:
        x = queue[head]
        head += 1
        r, c = x // cols, x % cols
        d = dist[r, c] + 1.0
        if r > 0 and free[r - 1, c] and dist[r - 1, c] == np.inf:
            dist[r - 1, c] = d
            queue[tail] = x - cols
            tail += 1
        if c > 0 and free[r, c - 1] and dist[r, c - 1] == np.inf:
            dist[r, c - 1] = d
            queue[tail] = x - 1
            tail += 1
        if r + 1 < rows and free[r + 1, c] and dist[r + 1, c] == np.inf:
            dist[r + 1, c] = d
            queue[tail] = x + cols
            tail += 1
        if c + 1 < cols and free[r, c + 1] and dist[r, c + 1] == np.inf:
            dist[r, c + 1] = d
            queue[tail] = x + 1
            tail += 1
    return dist
