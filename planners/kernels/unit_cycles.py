"""A loop unit's STC cycle (:func:`planners.paper.uf_compensation.unit_cycle`), compiled.

The same cycle: the unit's spanning tree (Kruskal's algorithm on the same random weights as
:func:`planners.paper.spanning_tree.spanning_tree`, drawn by the caller in the same order) and
its circumnavigation (:func:`planners.paper.stc_path.circumnavigation`), with the turn-aware
tree's cheaper orientation chosen by the same float expression. Random weights are distinct
(they are draws of 53-bit floats), so the minimum spanning tree is unique and Kruskal's tree here
is scipy's; a unit whose weights tie exactly is reported (:data:`TIE`) and the caller falls back
to the Python path, which runs scipy itself.
"""

from __future__ import annotations

import numpy as np

from planners.kernels.jit import kernel

#: Status codes of the kernels: done, an exact tie of two weights, a tree that does not span.
OK, TIE, BROKEN = 0, 1, 2
#: Tree kinds (as :data:`planners.paper.spanning_tree.TREES`).
KRUSKAL, TURN_AWARE = 0, 1


@kernel
def find(parent: np.ndarray, node: int) -> int:
    """The root of ``node`` in the union-find forest ``parent`` (paths halved on the way)."""
    while parent[node] != node:
        parent[node] = parent[parent[node]]
        node = parent[node]
    return node


@kernel
def unit_tree(
    mask: np.ndarray, noise: np.ndarray, at: int, mode: int, axis: int, right: np.ndarray, down: np.ndarray
) -> tuple[int, int]:
    """The spanning tree of the connected mega mask ``mask`` into ``right`` / ``down`` (cleared
    first), its weights from ``noise[at:]`` (horizontal edges, then vertical ones, row-major);
    ``(status, at after the draws)``."""
    rows, cols = mask.shape
    right[:, :] = False
    down[:, :] = False
    nh = 0
    nv = 0
    cells = 0
    for r in range(rows):
        for c in range(cols):
            if mask[r, c]:
                cells += 1
                if c + 1 < cols and mask[r, c + 1]:
                    nh += 1
                if r + 1 < rows and mask[r + 1, c]:
                    nv += 1
    if nh + nv == cells - 1:
        # The unit's graph is a tree (it is connected): its only spanning tree, no search.
        for r in range(rows):
            for c in range(cols):
                if mask[r, c]:
                    right[r, c] = c + 1 < cols and mask[r, c + 1]
                    down[r, c] = r + 1 < rows and mask[r + 1, c]
        return OK, at + nh + nv
    weights = np.empty(nh + nv)
    source = np.empty(nh + nv, dtype=np.int64)
    vertical = np.empty(nh + nv, dtype=np.bool_)
    scale = 1.0 / (max(rows, cols) + 1)
    h = 0
    v = nh
    for r in range(rows):
        for c in range(cols):
            if not mask[r, c]:
                continue
            if c + 1 < cols and mask[r, c + 1]:
                noise_h = noise[at + h]
                if mode == KRUSKAL:
                    weights[h] = 1.0 + noise_h
                elif axis == 1:
                    weights[h] = 1.0 + 0.01 * noise_h
                else:
                    weights[h] = 3.0 + float(r) * scale + 0.01 * noise_h
                source[h] = r * cols + c
                vertical[h] = False
                h += 1
            if r + 1 < rows and mask[r + 1, c]:
                noise_v = noise[at + v]
                if mode == KRUSKAL:
                    weights[v] = 1.0 + noise_v
                elif axis == 1:
                    weights[v] = 3.0 + float(c) * scale + 0.01 * noise_v
                else:
                    weights[v] = 1.0 + 0.01 * noise_v
                source[v] = r * cols + c
                vertical[v] = True
                v += 1
    order = np.argsort(weights)
    for k in range(1, order.size):
        if weights[order[k]] == weights[order[k - 1]]:
            return TIE, at + nh + nv
    parent = np.arange(rows * cols)
    for e in order:
        a = source[e]
        b = a + cols if vertical[e] else a + 1
        ra = find(parent, a)
        rb = find(parent, b)
        if ra == rb:
            continue
        parent[ra] = rb
        if vertical[e]:
            down[a // cols, a % cols] = True
        else:
            right[a // cols, a % cols] = True
    return OK, at + nh + nv


@kernel
def circumnavigate(
    right: np.ndarray, down: np.ndarray, length: int, entry_r: int, entry_c: int, out: np.ndarray
) -> bool:
    """The STC cycle of the tree ``right`` / ``down`` from fine cell ``(entry_r, entry_c)`` into
    ``out[:length]`` (flat fine indices on rows of ``2 * cols``); whether it closes."""
    fine_cols = 2 * right.shape[1]
    r, c = entry_r, entry_c
    for k in range(length):
        out[k] = r * fine_cols + c
        mr, mc = r // 2, c // 2
        if r % 2 == 0 and c % 2 == 0:  # TL: left into the left neighbour, else down
            if mc > 0 and right[mr, mc - 1]:
                c -= 1
            else:
                r += 1
        elif c % 2 == 0:  # BL: down into the lower neighbour, else right
            if down[mr, mc]:
                r += 1
            else:
                c += 1
        elif r % 2 == 1:  # BR: right into the right neighbour, else up
            if right[mr, mc]:
                c += 1
            else:
                r -= 1
        elif mr > 0 and down[mr - 1, mc]:  # TR: up into the upper neighbour, else left
            r -= 1
        else:
            c -= 1
    return r * fine_cols + c == out[0]


@kernel
def cycle_turns(cycle: np.ndarray, fine_cols: int) -> int:
    """90-degree turns of the closed cycle of flat fine indices (the closing step included), as
    :func:`planners.paper.uf_compensation._cycle_turns`."""
    n = cycle.size
    turns = 0
    for k in range(n):
        a, b, c = cycle[k], cycle[(k + 1) % n], cycle[(k + 2) % n]
        if (b - a) != (c - b):
            turns += 1
    return turns


@kernel
def oriented_cycle(
    mask: np.ndarray, entry_r: int, entry_c: int, noise: np.ndarray, at: int, mode: int, axis: int, out: np.ndarray
) -> tuple[int, int]:
    """The cycle of :func:`unit_tree` along ``axis`` into ``out``: ``(status, at after the draws)``."""
    right = np.zeros(mask.shape, dtype=np.bool_)
    down = np.zeros(mask.shape, dtype=np.bool_)
    status, after = unit_tree(mask, noise, at, mode, axis, right, down)
    if status == OK and not circumnavigate(right, down, out.size, entry_r, entry_c, out):
        status = BROKEN
    return status, after


@kernel
def unit_cycle_kernel(
    mask: np.ndarray, entry_r: int, entry_c: int, noise: np.ndarray, at: int, mode: int, t_s: float, t_t: float
) -> tuple[int, int, np.ndarray]:
    """The STC cycle of the connected mega mask ``mask`` from fine cell ``(entry_r, entry_c)``
    (flat fine indices on rows of ``2 * cols``): Kruskal's tree, or the cheaper of the turn-aware
    trees along rows and along columns (along rows only on a unit whose graph is a tree; the
    first wins a tie), as :func:`planners.paper.uf_compensation.unit_cycle`; ``(status, at after
    the draws, cycle)``."""
    length = 4 * int(np.count_nonzero(mask))
    fine_cols = 2 * mask.shape[1]
    best = np.empty(length, dtype=np.int64)
    status, after = oriented_cycle(mask, entry_r, entry_c, noise, at, mode, 1, best)
    if status != OK or mode == KRUSKAL or after - at == length // 4 - 1:
        return status, after, best
    other = np.empty(length, dtype=np.int64)
    status, after = oriented_cycle(mask, entry_r, entry_c, noise, after, mode, 0, other)
    if status == OK and length * t_s + cycle_turns(other, fine_cols) * (t_t - t_s) < (
        length * t_s + cycle_turns(best, fine_cols) * (t_t - t_s)
    ):
        return status, after, other
    return status, after, best
