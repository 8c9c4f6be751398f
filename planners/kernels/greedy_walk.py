"""The greedy walk's step and transit (:func:`planners.walks.fine_walks.greedy_walk`), compiled.

The same walk step for step: onto the adjacent uncovered cell of least key (Warnsdorff: uncovered
neighbours, then a turn, then the tie-break order; heading-first: the turn first), else a
breadth-first search through the territory (neighbours in tie-break order) to the nearest
uncovered cell. The search marks cells with a per-search stamp instead of a fresh dict, so each
transit costs the cells it reaches, as in Python.
"""

from __future__ import annotations

import numpy as np

from planners.kernels.jit import kernel


@kernel
def greedy_step(todo: np.ndarray, pos: int, heading: int, offsets: np.ndarray, width: int, warnsdorff: bool) -> int:
    """The index into ``offsets`` of the uncovered neighbour of ``pos`` to step onto, or -1."""
    best = -1
    best_key = 1 << 20
    for k in range(4):
        nb = pos + offsets[k]
        if not todo[nb]:
            continue
        degree = np.int64(todo[nb - width]) + todo[nb - 1] + todo[nb + width] + todo[nb + 1]
        turn = 0 if k == heading or heading < 0 else 1
        key = ((degree * 2 + turn) * 4 + k) if warnsdorff else ((turn * 8 + degree) * 4 + k)
        if key < best_key:
            best_key = key
            best = k
    return best


@kernel
def nearest_uncovered(
    inside: np.ndarray,
    todo: np.ndarray,
    pos: int,
    offsets: np.ndarray,
    parent: np.ndarray,
    stamp: np.ndarray,
    tick: int,
    queue: np.ndarray,
) -> int:
    """Breadth-first search from ``pos`` (neighbours in ``offsets`` order) to the first uncovered
    cell met; fills ``parent`` for the cells it reaches (those with ``stamp == tick``). -1: none."""
    stamp[pos] = tick
    queue[0] = pos
    head, tail = 0, 1
    while head < tail:
        cell = queue[head]
        head += 1
        for k in range(4):
            nb = cell + offsets[k]
            if inside[nb] and stamp[nb] != tick:
                stamp[nb] = tick
                parent[nb] = cell
                if todo[nb]:
                    return nb
                queue[tail] = nb
                tail += 1
    return -1
