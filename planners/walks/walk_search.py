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
from dataclasses import dataclass

import numpy as np

from coverage_envs.grid_map import Cell
from planners.kernels import jit
from planners.kernels.frontier_walk import LOOKAHEAD, frontier_walk_kernel
from planners.kernels.reversals import two_opt_kernel
from planners.padded_grid import PaddedGrid
from planners.walks.fine_walks import flat_cells, frontier_walk, search_leg

_QUARTERS = (0, 1, 2, 1)
_OPPOSITE = (2, 3, 0, 1)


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
    if jit.enabled():
        padded = grid.padded.view(np.uint8).ravel()
        weights_array = np.array([turn_weight, degree_weight, orphan_weight, target_degree_weight], dtype=np.float64)
        offsets = np.array(grid.offsets(priority), dtype=np.int64)
        start_index = grid.start_index(start)
        flat = frontier_walk_kernel(
            padded, padded.copy(), start_index, offsets, grid.width, LOOKAHEAD, weights_array, slack
        )
        return flat_cells(grid, flat)
    weights = _LookaheadWeights(turn_weight, degree_weight, orphan_weight, target_degree_weight, slack)
    rules = _LookaheadRules(grid, grid.offsets(priority), weights)
    return frontier_walk(grid, start, rules.offsets, rules.choose, rules.transit)


@dataclass(frozen=True)
class _LookaheadWeights:
    turn: float
    degree: float
    orphan: float
    target_degree: float
    slack: int


class _LookaheadRules:
    """The step choice and the transit of :func:`lookahead_walk` (see the module docstring)."""

    def __init__(self, grid: PaddedGrid, offsets: tuple[int, int, int, int], weights: _LookaheadWeights) -> None:
        self.width = grid.width
        self.inside = grid.inside
        self.offsets = offsets
        self.opposite = [offsets.index(-off) for off in offsets]
        self.weights = weights

    def degree(self, c: int, todo: list[bool]) -> int:
        width = self.width
        return todo[c - width] + todo[c - 1] + todo[c + width] + todo[c + 1]

    def choose(self, pos: int, heading: int, todo: list[bool]) -> int:
        """The uncovered neighbour of least turn + degree + orphan cost (ties: tie-break order)."""
        offsets, weights, degree = self.offsets, self.weights, self.degree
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
            key = (weights.turn * turn + weights.degree * degree(nb, todo) + weights.orphan * orphans, k)
            if best < 0 or key < best_key:
                best_key = key
                best = k
        return best

    def transit(self, pos: int, heading: int, todo: list[bool]) -> tuple[list[int], int]:
        """Breadth-first search through covered cells, straight on first, to the best target."""
        offsets, opposite, inside, slack = self.offsets, self.opposite, self.inside, self.weights.slack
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
        weights = self.weights

        def cost(g: int) -> tuple[float, int]:
            return (dist[g] + weights.turn * turns[g] + weights.target_degree * self.degree(g, todo), g)

        goal = min(targets, key=cost)
        return search_leg(parent, pos, goal), arrive[goal]


def two_opt(path: list[Cell], *, keep_end: bool = False, budget: int = 200_000) -> list[Cell]:
    """``path`` with sub-walks reversed wherever that saves turns (same cells, same moves).

    Args:
        path: A walk of 4-neighbour steps (no waits).
        keep_end: Never reverse a tail, so the walk keeps its last cell (a walk that returns to
            its start).
        budget: Candidate reversals examined at most (work units); a reversal made costs the
            walk's length.

    Returns:
        A new list; its turn count is at most that of ``path``.
    """
    path = list(path)
    n = len(path)
    if n < 4:
        return path
    if jit.enabled():
        cells = np.array(path, dtype=np.int64)
        width = int(cells[:, 1].max()) + 3
        reversed_flat = two_opt_kernel(
            (cells[:, 0] + 1) * width + cells[:, 1] + 1, width, (int(cells[:, 0].max()) + 3) * width, keep_end, budget
        )
        rows, cols = np.divmod(reversed_flat, width)
        return list(zip((rows - 1).tolist(), (cols - 1).tolist()))
    index = _WalkIndex(path)
    flat, m, where, offsets = index.flat, index.moves, index.where, index.offsets
    work = 0
    i = 1
    while i < n - 1 and work < budget:
        p = flat[i - 1]
        before = m[i - 1] if i >= 2 else -1
        found = -1
        for a in range(4):
            for j in where.get(p + offsets[a], ()):
                work += 1
                if j <= i:
                    continue
                if j + 1 < n:
                    b = index.step.get(flat[j + 1] - flat[i], -1)
                    if b < 0:
                        continue
                    after = m[j + 2] if j + 2 < n else -1
                    back = (m[j] + 2) % 4  # the move path[j] -> path[j-1] that follows ``a``
                    last = (m[i + 1] + 2) % 4  # the move path[i+1] -> path[i] that precedes ``b``
                    old = _quarters(before, m[i]) + _quarters(m[i], m[i + 1]) + _quarters(m[j], m[j + 1])
                    old += _quarters(m[j + 1], after)
                    new = _quarters(before, a) + _quarters(a, back) + _quarters(last, b) + _quarters(b, after)
                elif keep_end:
                    continue
                else:
                    old = _quarters(before, m[i]) + _quarters(m[i], m[i + 1])
                    new = _quarters(before, a) + _quarters(a, (m[j] + 2) % 4)
                if new < old:
                    found = j
                    break
            if found >= 0:
                break
        if found < 0:
            i += 1
            continue
        index.reverse(i, found)
        work += n
    return index.path


def _quarters(a: int, b: int) -> int:
    return 0 if a < 0 or b < 0 else _QUARTERS[(b - a) % 4]


class _WalkIndex:
    """A walk on padded flat indices with the move into each position (``moves[0] = -1``;
    headings up, left, down, right = 0-3) and the positions of each cell in increasing order,
    kept up to date under sub-walk reversals at a cost of the reversed length."""

    def __init__(self, path: list[Cell]) -> None:
        width = max(c for _, c in path) + 3
        self.path = path
        self.offsets = (-width, -1, width, 1)
        self.step = {off: k for k, off in enumerate(self.offsets)}
        self.flat = [(r + 1) * width + c + 1 for r, c in path]
        self.where: dict[int, list[int]] = {}
        for k, c in enumerate(self.flat):
            self.where.setdefault(c, []).append(k)
        step = self.step
        self.moves = [-1] + [step[b - a] for a, b in itertools.pairwise(self.flat)]

    def reverse(self, i: int, j: int) -> None:
        """Reverse positions ``i..j`` (``1 <= i < j``)."""
        flat, path, step = self.flat, self.path, self.step
        flat[i : j + 1] = flat[j : i - 1 : -1]
        path[i : j + 1] = path[j : i - 1 : -1]
        moves = self.moves
        # Inside the reversed part every move is the opposite of its mirror; the two joins are new.
        moves[i + 1 : j + 1] = [_OPPOSITE[h] for h in moves[j:i:-1]]
        moves[i] = step[flat[i] - flat[i - 1]]
        if j + 1 < len(flat):
            moves[j + 1] = step[flat[j + 1] - flat[j]]
        mirror = i + j
        for cell in set(flat[i : j + 1]):
            spots = self.where[cell]
            if len(spots) == 1:
                spots[0] = mirror - spots[0]
            else:
                spots[:] = sorted(mirror - k if i <= k <= j else k for k in spots)
