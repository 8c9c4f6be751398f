"""Turn-aware coverage walks of one territory and a local search that shortens any walk.

Both are part of the ``expert`` preset's path portfolio (:mod:`planners.walks.portfolio`):

* :func:`lookahead_walk` is a greedy nearest-uncovered walk whose step choice weighs, for
  each uncovered neighbour, the turn it costs, its number of uncovered neighbours
  (Warnsdorff: dead ends first) and the uncovered neighbours of the current cell that the
  step would leave isolated (each forces a return trip later). With no uncovered neighbour it
  walks to the uncovered cell minimising breadth-first distance + turn time of the way there
  + a small degree penalty, among the cells at most ``slack`` steps farther than the nearest
  (the breadth-first search expands straight on first, so ways keep their heading).
* :func:`two_opt` reverses sub-walks ``path[i..j]`` when ``path[i-1]`` is a neighbour of
  ``path[j]`` and ``path[i]`` of ``path[j+1]`` (or ``j`` is the last cell): the cells and the
  number of moves stay the same, only the turns at both junctions change, so a reversal is
  kept only when it saves turns. Interior turns do not change under reversal. The search is
  bounded by a budget of candidate pairs examined (work units, not seconds), so results are
  deterministic.
"""

from __future__ import annotations

import itertools
from collections import deque

import numpy as np

from coverage_envs.grid_map import Cell
from planners.padded_grid import PaddedGrid
from planners.walks.fine_walks import frontier_walk, search_leg

_DIRS = {(-1, 0): 0, (0, -1): 1, (1, 0): 2, (0, 1): 3}
_QUARTERS = (0, 1, 2, 1)


def lookahead_walk(
    territory: np.ndarray,
    start: Cell,
    priority: int = 0,
    *,
    turn_weight: float = 0.5,
    degree_weight: float = 1.0,
    orphan_weight: float = 2.0,
    target_degree_weight: float = 0.3,
    slack: int = 1,
) -> list[Cell]:
    """A walk from ``start`` through every cell of the 4-connected ``territory`` (bool mask).

    Args:
        territory: ``(rows, cols)`` bool mask, 4-connected, containing ``start``.
        start: First cell of the walk.
        priority: Rotate the tie-break order up, left, down, right by this many places (0-3).
        turn_weight: Cost of a 90-degree turn (``t_t - t_s`` for the paper's times).
        degree_weight: Cost per uncovered neighbour of the next cell.
        orphan_weight: Cost per uncovered neighbour of the current cell left isolated.
        target_degree_weight: Cost per uncovered neighbour of a transit target.
        slack: Transit targets up to this many steps farther than the nearest are compared.

    Returns:
        The cells of the walk; it ends at the last newly covered cell.
    """
    grid = PaddedGrid.of(territory)
    width = grid.width
    offsets = grid.offsets(priority)
    inside = grid.inside
    opposite = [offsets.index(-off) for off in offsets]

    def degree(c: int, todo: list[bool]) -> int:
        return todo[c - width] + todo[c - 1] + todo[c + width] + todo[c + 1]

    def choose(pos: int, heading: int, todo: list[bool]) -> int:
        best = -1
        best_key = (0.0, 0)
        for k, off in enumerate(offsets):
            nb = pos + off
            if not todo[nb]:
                continue
            turn = 0 if heading < 0 or k == heading else 1
            todo[nb] = False
            orphans = sum(1 for o in offsets if pos + o != nb and todo[pos + o] and degree(pos + o, todo) == 0)
            todo[nb] = True
            key = (turn_weight * turn + degree_weight * degree(nb, todo) + orphan_weight * orphans, k)
            if best < 0 or key < best_key:
                best_key = key
                best = k
        return best

    def transit(pos: int, heading: int, todo: list[bool]) -> tuple[list[int], int]:
        # Breadth-first search through covered cells, straight on first.
        parent = {pos: -1}
        dist = {pos: 0}
        arrive = {pos: heading}
        turns = {pos: 0}
        queue = deque([pos])
        targets: list[int] = []
        limit = -1
        while queue:
            cell = queue.popleft()
            if limit >= 0 and dist[cell] >= limit:
                break
            h = arrive[cell]
            for k in ([h] if h >= 0 else []) + [k for k in range(4) if k != h]:
                nb = cell + offsets[k]
                if inside[nb] and nb not in parent:
                    parent[nb] = cell
                    dist[nb] = dist[cell] + 1
                    arrive[nb] = k
                    turns[nb] = turns[cell] + (0 if h < 0 or h == k else (2 if k == opposite[h] else 1))
                    if todo[nb]:
                        targets.append(nb)
                        if limit < 0:
                            limit = dist[nb] + slack
                    else:
                        queue.append(nb)
        if not targets:
            raise ValueError("the territory is not 4-connected")
        goal = min(
            targets, key=lambda g: (dist[g] + turn_weight * turns[g] + target_degree_weight * degree(g, todo), g)
        )
        return search_leg(parent, pos, goal), arrive[goal]

    return frontier_walk(grid, start, offsets, choose, transit)


def two_opt(path: list[Cell], *, keep_end: bool = False, budget: int = 200_000) -> list[Cell]:
    """``path`` with sub-walks reversed wherever that saves turns (same cells, same moves).

    Args:
        path: A walk of 4-neighbour steps (no waits).
        keep_end: Never reverse a tail, so the walk keeps its last cell (a walk that returns to
            its start).
        budget: Candidate reversals examined at most (work units).

    Returns:
        A new list; its turn count is at most that of ``path``.
    """
    path = list(path)
    n = len(path)
    if n < 4:
        return path
    work = 0

    def quarters(a: int, b: int) -> int:
        return 0 if a < 0 or b < 0 else _QUARTERS[(b - a) % 4]

    def index() -> tuple[dict[Cell, list[int]], list[int]]:
        where: dict[Cell, list[int]] = {}
        for k, c in enumerate(path):
            where.setdefault(c, []).append(k)
        moves = [-1] + [_DIRS[(b[0] - a[0], b[1] - a[1])] for a, b in itertools.pairwise(path)]
        return where, moves

    where, m = index()
    i = 1
    while i < n - 1 and work < budget:
        p = path[i - 1]
        before = m[i - 1] if i >= 2 else -1
        changed = False
        for (dr, dc), a in _DIRS.items():
            for j in where.get((p[0] + dr, p[1] + dc), ()):
                work += 1
                if j <= i:
                    continue
                back = (m[j] + 2) % 4  # the move path[j] -> path[j-1] that follows ``a``
                if j + 1 < n:
                    r, s = path[i], path[j + 1]
                    if abs(r[0] - s[0]) + abs(r[1] - s[1]) != 1:
                        continue
                    b = _DIRS[(s[0] - r[0], s[1] - r[1])]
                    after = m[j + 2] if j + 2 < n else -1
                    last = (m[i + 1] + 2) % 4  # the move path[i+1] -> path[i] that precedes ``b``
                    old = quarters(before, m[i]) + quarters(m[i], m[i + 1]) + quarters(m[j], m[j + 1])
                    old += quarters(m[j + 1], after)
                    new = quarters(before, a) + quarters(a, back) + quarters(last, b) + quarters(b, after)
                elif keep_end:
                    continue
                else:
                    old = quarters(before, m[i]) + quarters(m[i], m[i + 1])
                    new = quarters(before, a) + quarters(a, back)
                if new < old:
                    path[i : j + 1] = path[i : j + 1][::-1]
                    where, m = index()
                    work += n
                    changed = True
                    break
            if changed:
                break
        if not changed:
            i += 1
    return path
