"""Spanning trees on a region's mega cells: Kruskal (the paper) and a turn-aware variant.

Huang, Li and Zhao (Section 3.1) build the coverage tree with Kruskal's algorithm (J. B.
Kruskal, "On the shortest spanning subtree of a graph", Proc. AMS 7, 1956) on the mega cells of
each robot's region; with unit weights any spanning tree is minimal, so the tie order decides
it (here a seeded random order). Their time measure charges every 90-degree turn (Section 4.1),
and a circumnavigation path turns wherever the tree branches or bends. The turn-aware variant
therefore makes edges along one axis cheap, so the tree is a comb of long straight branches
(whose circumnavigation is a boustrophedon), with cross links preferred in one column (row).

Trees are returned as two boolean arrays: ``right[r, c]`` links ``(r, c)`` and ``(r, c + 1)``,
``down[r, c]`` links ``(r, c)`` and ``(r + 1, c)``. The minimum spanning forest is computed by
:func:`scipy.sparse.csgraph.minimum_spanning_tree` (Kruskal's algorithm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree

TREES = ("kruskal", "turn-aware")


@dataclass(frozen=True)
class Tree:
    """A spanning forest of a mega-cell mask.

    Attributes:
        right: ``(R, C)`` bool, edge between ``(r, c)`` and ``(r, c + 1)``.
        down: ``(R, C)`` bool, edge between ``(r, c)`` and ``(r + 1, c)``.
    """

    right: np.ndarray
    down: np.ndarray


def spanning_tree(
    mask: np.ndarray, rng: np.random.Generator, *, mode: str = "kruskal", axis: int = 1
) -> Tree:
    """Minimum spanning forest of the 4-neighbour graph of ``mask``.

    Args:
        mask: ``(R, C)`` boolean mega cells of the region.
        rng: Tie-breaking random generator.
        mode: ``"kruskal"`` (unit weights, random tie order) or ``"turn-aware"``.
        axis: For ``"turn-aware"``: 1 makes horizontal (row-wise) branches, 0 vertical ones.
    """
    if mode not in TREES:
        raise ValueError(f"unknown tree {mode!r}; use one of {TREES}")
    mask = np.asarray(mask, dtype=bool)
    rows, cols = mask.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    horizontal = mask[:, :-1] & mask[:, 1:]
    vertical = mask[:-1, :] & mask[1:, :]
    h_src, h_dst = index[:, :-1][horizontal], index[:, 1:][horizontal]
    v_src, v_dst = index[:-1, :][vertical], index[1:, :][vertical]
    noise_h = rng.random(h_src.size)
    noise_v = rng.random(v_src.size)
    if mode == "kruskal":
        w_h = 1.0 + noise_h
        w_v = 1.0 + noise_v
    else:
        # Along-axis edges cost ~1, cross edges ~3; cross links prefer the lowest column (row).
        h_pos = np.nonzero(horizontal)[0 if axis == 0 else 1].astype(float)
        v_pos = np.nonzero(vertical)[1 if axis == 1 else 0].astype(float)
        scale = 1.0 / (max(rows, cols) + 1)
        if axis == 1:
            w_h = 1.0 + 0.01 * noise_h
            w_v = 3.0 + v_pos * scale + 0.01 * noise_v
        else:
            w_v = 1.0 + 0.01 * noise_v
            w_h = 3.0 + h_pos * scale + 0.01 * noise_h
    right = np.zeros((rows, cols), dtype=bool)
    down = np.zeros((rows, cols), dtype=bool)
    if h_src.size + v_src.size == 0:
        return Tree(right=right, down=down)
    if h_src.size + v_src.size == int(mask.sum()) - 1 and is_tree_region(mask):
        # The region's graph is itself a tree: it is its only spanning tree.
        return Tree(right=horizontal_pad(horizontal, cols), down=vertical_pad(vertical, rows))
    src = np.concatenate([h_src, v_src])
    dst = np.concatenate([h_dst, v_dst])
    weights = np.concatenate([w_h, w_v])
    graph = coo_matrix((weights, (src, dst)), shape=(rows * cols, rows * cols)).tocsr()
    forest = minimum_spanning_tree(graph).tocoo()
    a = np.minimum(forest.row, forest.col)
    b = np.maximum(forest.row, forest.col)
    is_right = (b - a == 1) & (a // cols == b // cols)
    ar, ac = np.divmod(a, cols)
    right[ar[is_right], ac[is_right]] = True
    down[ar[~is_right], ac[~is_right]] = True
    return Tree(right=right, down=down)


def is_tree_region(mask: np.ndarray) -> bool:
    """True when ``mask`` is one 4-connected region whose adjacency graph has no cycle."""
    from scipy import ndimage

    _, count = ndimage.label(mask)
    edges = int((mask[:, :-1] & mask[:, 1:]).sum() + (mask[:-1, :] & mask[1:, :]).sum())
    return bool(count == 1 and edges == int(mask.sum()) - 1)


def horizontal_pad(horizontal: np.ndarray, cols: int) -> np.ndarray:
    """``(R, C - 1)`` edge flags as a ``(R, C)`` ``right`` array."""
    right = np.zeros((horizontal.shape[0], cols), dtype=bool)
    right[:, : cols - 1] = horizontal
    return right


def vertical_pad(vertical: np.ndarray, rows: int) -> np.ndarray:
    """``(R - 1, C)`` edge flags as a ``(R, C)`` ``down`` array."""
    down = np.zeros((rows, vertical.shape[1]), dtype=bool)
    down[: rows - 1, :] = vertical
    return down
