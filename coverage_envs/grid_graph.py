"""The 4-connected graph of a grid's free cells as a scipy sparse matrix (for csgraph searches)."""

from __future__ import annotations

import numpy as np
from scipy import sparse


def grid_graph(free: np.ndarray) -> sparse.csr_matrix:
    """Unit-weight adjacency of the free cells of ``free`` (``(rows, cols)`` bool).

    Node ``k`` is the ``k``-th free cell in row-major order, i.e. ``np.flatnonzero(free)[k]``.
    Built with array operations (no loop over cells); symmetric.
    """
    free = np.asarray(free, dtype=bool)
    node = np.full(free.shape, -1, dtype=np.int64)
    node[free] = np.arange(int(free.sum()))
    right = free[:, :-1] & free[:, 1:]
    down = free[:-1, :] & free[1:, :]
    src = np.concatenate([node[:, :-1][right], node[:-1, :][down]])
    dst = np.concatenate([node[:, 1:][right], node[1:, :][down]])
    n = int(free.sum())
    weights = np.ones(2 * src.size, dtype=np.float64)
    return sparse.csr_matrix(
        (weights, (np.concatenate([src, dst]), np.concatenate([dst, src]))), shape=(n, n)
    )
