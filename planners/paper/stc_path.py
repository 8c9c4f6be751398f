"""Spanning Tree Coverage: the closed path around a tree of mega cells, on the fine grid.

Gabriely and Rimon, "Spanning-tree based coverage of continuous areas by a mobile robot",
Annals of Mathematics and Artificial Intelligence 31, 2001; Huang, Li and Zhao, Section 3.1.
The robot circumnavigates the tree keeping it on its left (counter-clockwise on the printed
map). Each fine sub-cell has exactly one successor, decided by the tree edges of its mega cell
(sub-cells TL, BL, BR, TR of mega cell ``(R, C)``):

* TL moves left into the left neighbour's TR if that tree edge exists, else down to BL;
* BL moves down into the lower neighbour's TL if linked, else right to BR;
* BR moves right into the right neighbour's BL if linked, else up to TR;
* TR moves up into the upper neighbour's BR if linked, else left to TL.

For a spanning tree of a connected region the successor map is one cycle through all 4k fine
cells of its k mega cells, each visited once.
"""

from __future__ import annotations

import numpy as np

from coverage_envs.grid_map import Cell
from planners.paper.spanning_tree import Tree


def successor_map(mask: np.ndarray, tree: Tree) -> np.ndarray:
    """``(2R, 2C)`` int array: flat fine index of each sub-cell's successor (-1 outside ``mask``)."""
    rows, cols = mask.shape
    fine_cols = 2 * cols
    left = np.zeros_like(tree.right)
    left[:, 1:] = tree.right[:, :-1]
    up = np.zeros_like(tree.down)
    up[1:, :] = tree.down[:-1, :]
    rr, cc = np.mgrid[0:rows, 0:cols]
    top, bottom, lcol, rcol = 2 * rr, 2 * rr + 1, 2 * cc, 2 * cc + 1
    nxt = np.full((2 * rows, 2 * cols), -1, dtype=np.int64)

    def flat(r: np.ndarray, c: np.ndarray) -> np.ndarray:
        return r * fine_cols + c

    tl = np.where(left, flat(top, lcol - 1), flat(bottom, lcol))
    bl = np.where(tree.down, flat(bottom + 1, lcol), flat(bottom, rcol))
    br = np.where(tree.right, flat(bottom, rcol + 1), flat(top, rcol))
    tr = np.where(up, flat(top - 1, rcol), flat(top, lcol))
    nxt[0::2, 0::2] = np.where(mask, tl, -1)
    nxt[1::2, 0::2] = np.where(mask, bl, -1)
    nxt[1::2, 1::2] = np.where(mask, br, -1)
    nxt[0::2, 1::2] = np.where(mask, tr, -1)
    return nxt


def circumnavigation(mask: np.ndarray, tree: Tree, start: Cell) -> np.ndarray:
    """The closed STC path from ``start`` (a sub-cell of ``mask``), as an ``(4k, 2)`` array.

    The path visits every sub-cell of the (connected) region once; its last cell is a
    4-neighbour of ``start``.
    """
    nxt = successor_map(mask, tree).ravel()
    fine_cols = 2 * mask.shape[1]
    length = 4 * int(np.count_nonzero(mask))
    order = np.empty(length, dtype=np.int64)
    cur = int(start[0]) * fine_cols + int(start[1])
    for k in range(length):
        order[k] = cur
        cur = int(nxt[cur])
    if cur != order[0]:
        raise ValueError("the tree does not span a connected region containing the start")
    return np.stack(np.divmod(order, fine_cols), axis=1)
