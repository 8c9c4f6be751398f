"""Shortcuts through covered cells: a coverage walk's stretches of revisits replaced by faster legs.

A walk alternates first visits with *stretches* of cells it has covered already (the return of
a UF spike, a transit between two sweeps). :func:`shorten_returns` replaces each stretch, from
the cell before it to the next newly covered cell, by a faster leg through cells covered by
then: first visits keep their order, so coverage and the territory invariant are unchanged.

Two searches, both A* with a binary heap on the padded flat grid (no bounds checks):

* by length (default): a strictly shorter leg, Manhattan heuristic, bounded by the stretch's
  own length; cheap enough for every candidate walk;
* by turn-weighted time (``turns=True``): over (cell, heading) states, counting the turn onto
  the leg and the turn from the leg into the walk's next move, so a leg of the same length
  with fewer turns also wins; used once on the planner's final walks.
"""

from __future__ import annotations

import heapq

import numpy as np

from coverage_envs.actions import turn_quarters
from coverage_envs.grid_map import Cell
from planners.kernels import jit
from planners.kernels.leg_search import shortened_walk
from planners.padded_grid import PaddedGrid

#: Cost slack below which a leg does not count as faster.
EPS = 1e-9


def shorten_returns(
    path: list[Cell],
    territory: np.ndarray,
    *,
    turns: bool = False,
    t_s: float = 1.0,
    t_t: float = 1.5,
    covered: np.ndarray | None = None,
) -> list[Cell]:
    """``path`` with every stretch of already-covered cells replaced by a faster leg inside
    ``territory`` (a shorter one, or with ``turns`` one of lower turn-weighted time ``t_s`` /
    ``t_t``). Searches are bounded by the cost of the stretch they replace. ``covered`` (a
    mask like ``territory``) marks cells covered before the walk: they count as covered from
    its first step (:func:`planners.replan.replan`)."""
    n = len(path)
    if n < 3:
        return path
    rows, cols = territory.shape
    width = cols + 2
    flat = np.fromiter((r * width + c for r, c in path), dtype=np.int64, count=n) + width + 1
    # First visit index of each cell: -1 off the territory, n + 1 for cells not on the path.
    first = np.full((rows + 2) * width, -1, dtype=np.int64)
    first[PaddedGrid.of(territory).padded.ravel()] = n + 1
    visited, at = np.unique(flat, return_index=True)
    first[visited] = at
    if covered is not None:
        first[PaddedGrid.of(np.asarray(territory, dtype=bool) & covered).padded.ravel()] = 0
    news_array = np.flatnonzero(first[flat] == np.arange(n))
    elapsed_array = np.zeros(0)
    if turns:
        # Time up to each cell, turns counted as the shared metric counts them (a reversal is two).
        step = np.diff(flat)
        heading = np.select([step == -width, step == -1, step == width], [1, 2, 3], 4)
        move_cost = np.full(n - 1, float(t_s))
        move_cost[1:] += (t_t - t_s) * turn_quarters(heading[:-1], heading[1:])
        elapsed_array = np.concatenate([[0.0], np.cumsum(move_cost)])
    if jit.enabled():
        shortened = shortened_walk(flat, first, news_array, elapsed_array, turns, width, float(t_s), float(t_t))
        rows_of, cols_of = np.divmod(shortened, width)
        return list(zip((rows_of - 1).tolist(), (cols_of - 1).tolist()))
    news, elapsed = news_array.tolist(), elapsed_array.tolist()
    search = _Search(first.tolist(), width, float(t_s), float(t_t))
    flat_list = flat.tolist()
    out: list[Cell] = [path[0]]
    i = 0
    for j in news[1:]:
        leg: list[int] | None = None
        if j > i + 1:
            if turns:
                heading_in = flat_list[i] - flat_list[i - 1] if i > 0 else 0
                heading_out = flat_list[j + 1] - flat_list[j] if j + 1 < n else 0
                old = (elapsed[j + 1] if j + 1 < n else elapsed[j]) - elapsed[i]
                leg = search.by_time(flat_list[i], flat_list[j], i, heading_in, heading_out, old)
            else:
                leg = search.by_length(flat_list[i], flat_list[j], i, j - i)
        if leg is None:
            out.extend(path[i + 1 : j + 1])
        else:
            out.extend((x // width - 1, x % width - 1) for x in leg)
        i = j
    out.extend(path[i + 1 :])  # a tail after the last first visit (a return to the start) stays
    return out


class _Search:
    """The two leg searches over one walk's first-visit array (padded flat indices)."""

    def __init__(self, first: list[int], width: int, t_s: float, t_t: float) -> None:
        self.first = first
        self.width = width
        self.steps = (-width, -1, width, 1)
        self.t_s = t_s
        self.t_t = t_t

    def move_time(self, heading: int, step: int) -> float:
        """Time of a move by ``step`` after arriving along ``heading`` (0 = none): as in
        :func:`coverage_envs.metrics.path_timing`, a reversal is two turns."""
        if not heading or step == heading:
            return self.t_s
        return self.t_t + (self.t_t - self.t_s) if step == -heading else self.t_t

    def by_length(self, a: int, b: int, before: int, limit: int) -> list[int] | None:
        """A path ``a`` -> ``b`` (``a`` excluded) of fewer than ``limit`` moves through cells first
        visited at or before index ``before``, or ``None``."""
        width, first = self.width, self.first
        br, bc = divmod(b, width)
        ar, ac = divmod(a, width)
        if abs(ar - br) + abs(ac - bc) >= limit:
            return None
        parent = {a: a}
        heap = [(abs(ar - br) + abs(ac - bc), 0, a)]
        while heap:
            f, neg_g, x = heapq.heappop(heap)
            if f >= limit:
                return None
            if x == b:
                leg = []
                while x != a:
                    leg.append(x)
                    x = parent[x]
                return leg[::-1]
            g = 1 - neg_g
            for d in self.steps:
                y = x + d
                if y in parent:
                    continue
                fy = first[y]
                if fy < 0 or (fy > before and y != b):
                    continue
                parent[y] = x
                yr, yc = divmod(y, width)
                heapq.heappush(heap, (g + abs(yr - br) + abs(yc - bc), -g, y))
        return None

    def by_time(
        self, a: int, b: int, before: int, heading_in: int, heading_out: int, old: float
    ) -> list[int] | None:
        """A leg ``a`` -> ``b`` (``a`` excluded) through cells first visited at or before index
        ``before`` whose time, with the turn onto it (arriving at ``a`` along ``heading_in``, 0 =
        none) and the next move ``heading_out`` (0 = none), is below ``old``; or ``None``."""
        width, first, t_s = self.width, self.first, self.t_s
        turn = self.t_t - t_s
        br, bc = divmod(b, width)
        tail = t_s if heading_out else 0.0

        def estimate(x: int) -> float:
            xr, xc = divmod(x, width)
            dr, dc = abs(xr - br), abs(xc - bc)
            return t_s * (dr + dc) + (turn if dr and dc else 0.0) + tail

        bound = old - EPS
        if estimate(a) >= bound:
            return None
        start = (a, heading_in)
        best = {start: 0.0}
        parent: dict[tuple[int, int], tuple[int, int]] = {}
        heap = [(estimate(a), 0.0, 0, a, heading_in)]
        count = 0
        found: tuple[int, int] | None = None
        while heap:
            f, neg_g, _, x, heading = heapq.heappop(heap)
            g = -neg_g
            if f >= bound:
                break
            if g > best[(x, heading)]:
                continue
            if x == b:
                total = g + (self.move_time(heading, heading_out) if heading_out else 0.0)
                if total < bound:
                    bound, found = total, (x, heading)
                continue
            for d in self.steps:
                y = x + d
                fy = first[y]
                if fy < 0 or (fy > before and y != b):
                    continue
                cost = g + self.move_time(heading, d)
                key = (y, d)
                if cost < best.get(key, np.inf) - 1e-12:
                    best[key] = cost
                    parent[key] = (x, heading)
                    count += 1
                    heapq.heappush(heap, (cost + estimate(y), -cost, count, y, d))
        if found is None:
            return None
        leg = []
        node = found
        while node != start:
            leg.append(node[0])
            node = parent[node]
        return leg[::-1]
