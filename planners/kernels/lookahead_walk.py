"""The lookahead walk's step and transit (:func:`planners.walks.walk_search.lookahead_walk`), compiled.

The same walk step for step: onto the uncovered neighbour of least turn + degree + orphan cost
(ties: the tie-break order), else a breadth-first search through the territory that expands
straight on first, up to ``slack`` steps past the nearest uncovered cell, to the target of least
distance + turn time + degree penalty (ties: the smaller flat index). Costs are the same float
expressions in the same order as in Python, so every comparison comes out the same.
"""

from __future__ import annotations

import numpy as np

from planners.kernels.jit import kernel


@kernel
def degree(todo: np.ndarray, c: int, width: int) -> int:
    """Uncovered neighbours of ``c``."""
    return np.int64(todo[c - width]) + todo[c - 1] + todo[c + width] + todo[c + 1]


@kernel
def lookahead_step(
    todo: np.ndarray, pos: int, heading: int, offsets: np.ndarray, width: int, weights: np.ndarray
) -> int:
    """The index into ``offsets`` of the uncovered neighbour of least cost, or -1 (``weights``:
    turn, degree, orphan, target degree)."""
    best = -1
    best_cost = 0.0
    for k in range(4):
        nb = pos + offsets[k]
        if not todo[nb]:
            continue
        turn = 0 if heading < 0 or k == heading else 1
        todo[nb] = 0
        orphans = 0
        for o in range(4):
            c = pos + offsets[o]
            if c != nb and todo[c] and degree(todo, c, width) == 0:
                orphans += 1
        todo[nb] = 1
        cost = weights[0] * turn + weights[1] * degree(todo, nb, width) + weights[2] * orphans
        if best < 0 or cost < best_cost:
            best_cost = cost
            best = k
    return best


@kernel
def lookahead_transit(
    inside: np.ndarray,
    todo: np.ndarray,
    pos: int,
    heading: int,
    offsets: np.ndarray,
    width: int,
    weights: np.ndarray,
    slack: int,
    parent: np.ndarray,
    search: np.ndarray,
    stamp: np.ndarray,
    tick: int,
    queue: np.ndarray,
) -> int:
    """The transit target from ``pos``; fills ``parent`` and ``search`` (per cell: distance,
    arrival heading, turns) for the cells it reaches (``stamp == tick``). -1: no uncovered cell."""
    stamp[pos] = tick
    parent[pos] = -1
    search[pos, 0], search[pos, 1], search[pos, 2] = 0, heading, 0
    queue[0] = pos
    head, tail = 0, 1
    limit = -1
    goal = -1
    goal_cost = 0.0
    while head < tail:
        cell = queue[head]
        head += 1
        if limit >= 0 and search[cell, 0] >= limit:
            break
        h = search[cell, 1]
        for i in range(4 if h < 0 else 5):
            k = (h if i == 0 else i - 1) if h >= 0 else i
            if h >= 0 and i > 0 and k == h:
                continue
            nb = cell + offsets[k]
            if not inside[nb] or stamp[nb] == tick:
                continue
            stamp[nb] = tick
            turn = 0 if h < 0 or h == k else (2 if k == (h + 2) % 4 else 1)
            parent[nb] = cell
            search[nb, 0], search[nb, 1], search[nb, 2] = search[cell, 0] + 1, k, search[cell, 2] + turn
            if todo[nb]:
                if limit < 0:
                    limit = search[nb, 0] + slack
                cost = search[nb, 0] + weights[0] * search[nb, 2] + weights[3] * degree(todo, nb, width)
                if goal < 0 or cost < goal_cost or (cost == goal_cost and nb < goal):
                    goal, goal_cost = nb, cost
            else:
                queue[tail] = nb
                tail += 1
    return goal
