"""Segment tour: a coverage walk that sweeps every maximal straight run of one axis in one piece.

The territory is cut into maximal runs along rows (or columns; the start is a run of its own,
first). Runs are ordered into one tour over their end cells: greedy-edge construction (the
cheapest joins between run ends at most :data:`RADIUS` steps apart that keep every run end
joined at most once and close no cycle; then the free chain ends, looking three times as far
each round), any chains left linked nearest free end first (breadth-first inside the
territory), then 2-opt (reverse a stretch of runs) and Or-opt (move one run, either way round)
over the order. Join costs are estimates: breadth-first steps plus the turns of the better
L-shaped way, given the sweep directions of both runs. Consecutive runs are joined by that
L-shaped way when it stays inside the territory, else by a shortest way that keeps its heading
where it can; the search is bounded by work units (``budget``), so the walk is deterministic.
Isolated cells are runs of length one.
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.cluster.hierarchy import DisjointSet

from coverage_envs.grid_map import Cell
from coverage_envs.lower_bounds import row_run_ids
from planners.padded_grid import PaddedGrid

_QUARTERS = (0, 1, 2, 1)


def _quarters(a: int, b: int) -> int:
    return 0 if a < 0 or b < 0 else _QUARTERS[(b - a) % 4]


def _l_turns(v: int, u: int, hx: int, hy: int) -> int:
    """Quarter turns of the better L-shaped way (vertical ``v``, horizontal ``u``, -1 for
    none) between headings ``hx`` and ``hy`` (-1 for none)."""
    best = 9
    for first, second in ((v, u), (u, v)):
        seq = [h for h in (hx, first, second, hy) if h >= 0]
        best = min(best, sum(_quarters(a, b) for a, b in itertools.pairwise(seq)))
    return best


#: ``_L_TURNS[v + 1][u + 1][hx + 1][hy + 1]``.
_L_TURNS = [
    [[[_l_turns(v, u, hx, hy) for hy in range(-1, 4)] for hx in range(-1, 4)] for u in range(-1, 4)]
    for v in range(-1, 4)
]


def _transition(x: int, hx: int, y: int, hy: int, d: int, width: int, turn_weight: float) -> float:
    """Estimated time of the way from exit cell ``x`` (heading ``hx``) into entry cell ``y``
    followed by heading ``hy``: ``d`` moves plus the turns of the better L-shaped way (two
    more when the way is longer than the Manhattan distance)."""
    dr = y // width - x // width
    dc = y % width - x % width
    v = 2 if dr > 0 else (0 if dr < 0 else -1)
    u = 3 if dc > 0 else (1 if dc < 0 else -1)
    turns = _L_TURNS[v + 1][u + 1][hx + 1][hy + 1]
    if d > abs(dr) + abs(dc):
        turns += 2
    return d + turn_weight * turns


#: Cost of a 90-degree turn in the join estimates (``t_t - t_s`` for the paper's times).
TURN_WEIGHT = 0.5
#: Run ends at most this many steps apart are joined greedily first.
RADIUS = 4
#: The local search tries each run end's nearest run ends, this many of them.
CANDIDATE_ENDS = 8


def _join(x: int, hx: int, y: int, hy: int, inside: list[bool], width: int) -> list[int]:
    """The cells after ``x`` up to ``y`` of a way inside the territory (flat padded indices):
    the L-shaped way with fewer turns between headings ``hx`` and ``hy`` when it stays inside,
    else a shortest way that keeps its heading where it can."""
    if x == y:
        return []
    dr, dc = y // width - x // width, y % width - x % width
    v = (2 if dr > 0 else 0) if dr else -1
    u = (3 if dc > 0 else 1) if dc else -1
    step = {0: -width, 1: -1, 2: width, 3: 1}
    ways = []
    for first, second, n1, n2 in ((v, u, abs(dr), abs(dc)), (u, v, abs(dc), abs(dr))):
        seq = [h for h in (hx, first, second, hy) if h >= 0]
        ways.append((sum(_quarters(a, b) for a, b in itertools.pairwise(seq)), first, second, n1, n2))
    for _, first, second, n1, n2 in sorted(ways):
        cells, cell = [], x
        for h, count in ((first, n1), (second, n2)):
            for _ in range(count):
                cell += step[h]
                cells.append(cell)
        if all(inside[c] for c in cells):
            return cells
    # Descend the breadth-first distances to ``y``, keeping the heading while that is possible.
    togo = {y: 0}
    queue = deque([y])
    while x not in togo:
        assert queue, "the territory is not 4-connected"
        cell = queue.popleft()
        for h in range(4):
            nb = cell + step[h]
            if inside[nb] and nb not in togo:
                togo[nb] = togo[cell] + 1
                queue.append(nb)
    cells, cell, h = [], x, hx
    while cell != y:
        options = ([h] if h >= 0 else []) + [k for k in range(4) if k != h]
        h = next(k for k in options if togo.get(cell + step[k], -1) == togo[cell] - 1)
        cell += step[h]
        cells.append(cell)
    return cells


def run_count(territory: np.ndarray, axis: int) -> int:
    """Number of maximal runs of ``territory`` along ``axis`` (1: row runs, 0: column runs)."""
    t = np.asarray(territory, dtype=bool)
    return row_run_ids(t if axis == 1 else t.T)[1]


def _run_spans(free: np.ndarray, width: int, axis: int) -> list[tuple[int, int]]:
    """Maximal runs of the padded mask ``free`` along ``axis`` (1: rows, 0: columns) as
    ``(first, last)`` flat padded indices, row-major order of their first cells."""
    ids, count = row_run_ids(free if axis == 1 else free.T)
    cells = np.flatnonzero(free.ravel())
    run = (ids if axis == 1 else ids.T).ravel()[cells]
    lo = np.full(count, np.iinfo(np.int64).max)
    hi = np.full(count, -1)
    np.minimum.at(lo, run, cells)
    np.maximum.at(hi, run, cells)
    order = np.argsort(lo, kind="stable")
    return list(zip(lo[order].tolist(), hi[order].tolist(), strict=True))


def segment_order_tour(
    territory: np.ndarray, start: Cell, *, axis: int = 1, budget: int = 200_000, turn_weight: float = TURN_WEIGHT
) -> list[Cell]:
    """A walk from ``start`` through every cell of the 4-connected ``territory`` (bool mask)
    that sweeps every maximal run along ``axis`` (1: rows, 0: columns) in one piece, runs in
    the order of the module docstring (turns weighing ``turn_weight`` moves in the join
    estimates); ``budget`` bounds the candidate moves examined. It ends at
    the last cell of the last run."""
    grid = PaddedGrid.of(territory)
    padded, width = grid.padded, grid.width
    s0 = grid.start_index(start)
    # Runs as cell lists; the start is a run of its own, first in the order.
    pieces: list[list[int]] = [[s0]]
    for lo, hi in _run_spans(padded, width, axis):
        step = 1 if hi - lo < width else width
        if lo <= s0 <= hi and (s0 - lo) % step == 0:
            if s0 > lo:
                pieces.append(list(range(lo, s0, step)))
            if s0 < hi:
                pieces.append(list(range(s0 + step, hi + 1, step)))
        else:
            pieces.append(list(range(lo, hi + 1, step)))
    return grid.cells(piece_tour(padded, pieces, budget=budget, turn_weight=turn_weight))


def piece_tour(
    padded: np.ndarray, pieces: list[list[int]], *, budget: int = 200_000, turn_weight: float = TURN_WEIGHT
) -> list[int]:
    """One walk through ``pieces`` (lists of flat indices of the padded territory mask
    ``padded``, consecutive cells 4-neighbours, every territory cell in some piece), each
    walked in one go either way round, ``pieces[0]`` first from its first cell; pieces are
    ordered and joined as in the module docstring, turns weighing ``turn_weight`` in the join
    estimates. Returns flat padded indices."""
    graph = _PieceGraph.build(padded, pieces, turn_weight)
    partner = _greedy_joins(graph, budget)
    search = _OrderSearch(graph, _chain_order(graph, partner), budget)
    search.run()
    return graph.materialise(search.order)


#: A piece walked one way: ``(piece, o)``, ``o = 0`` from its first cell, ``1`` from its last.
Visit = tuple[int, int]


@dataclass
class _PieceGraph:
    """The pieces of one territory, their end cells and the estimated cost of joining them.

    ``at[cell]`` lists the ``(piece, end)`` pairs ending at ``cell``; ``near[cell]`` the run
    ends at most :data:`RADIUS` steps away with their distances, ``cand[cell]`` the
    :data:`CANDIDATE_ENDS` nearest of them; ``far`` caches longer distances; ``work`` counts
    the work units spent."""

    pieces: list[list[int]]
    inside: list[bool]
    rows: int
    cols: int
    turn_weight: float
    ends: list[tuple[int, int]]
    heads: list[tuple[int, int]]
    at: dict[int, list[tuple[int, int]]]
    offsets: tuple[int, int, int, int]
    near: dict[int, dict[int, int]] = field(default_factory=dict)
    cand: dict[int, list[int]] = field(default_factory=dict)
    far: dict[tuple[int, int], int] = field(default_factory=dict)
    work: int = 0

    @classmethod
    def build(cls, padded: np.ndarray, pieces: list[list[int]], turn_weight: float) -> _PieceGraph:
        """The graph of ``pieces`` with every run end's near run ends."""
        rows, cols = padded.shape[0] - 2, padded.shape[1] - 2
        offsets = PaddedGrid(rows, cols, padded).offsets()
        ends = [(piece[0], piece[-1]) for piece in pieces]
        heads = [(offsets.index(p[1] - p[0]), offsets.index(p[-1] - p[-2])) if len(p) > 1 else (-1, -1) for p in pieces]
        at: dict[int, list[tuple[int, int]]] = {}
        for s, (lo, hi) in enumerate(ends):
            at.setdefault(lo, []).append((s, 0))
            at.setdefault(hi, []).append((s, 1))
        graph = cls(pieces, padded.ravel().tolist(), rows, cols, turn_weight, ends, heads, at, offsets)
        for cell in at:
            graph.near[cell] = {q: d for q, d in graph.bfs(cell, RADIUS).items() if q in at and q != cell}
        graph.cand = {x: sorted(qs, key=lambda q: (qs[q], q))[:CANDIDATE_ENDS] for x, qs in graph.near.items()}
        return graph

    @property
    def width(self) -> int:
        return self.cols + 2

    def entry(self, s: int, o: int) -> int:
        return self.ends[s][o]

    def exit_(self, s: int, o: int) -> int:
        return self.ends[s][1 - o]

    def entry_head(self, s: int, o: int) -> int:
        """Heading of the first move through piece ``s`` walked in direction ``o``."""
        h = self.heads[s][o]
        return h if o == 0 or h < 0 else (h + 2) % 4

    def exit_head(self, s: int, o: int) -> int:
        """Heading of the last move through piece ``s`` walked in direction ``o``."""
        h = self.heads[s][1 - o]
        return h if o == 0 or h < 0 else (h + 2) % 4

    def bfs(self, src: int, limit: int) -> dict[int, int]:
        """Steps inside the territory from ``src`` to every cell at most ``limit`` steps away."""
        inside, offsets = self.inside, self.offsets
        dist = {src: 0}
        queue = deque([src])
        while queue:
            cell = queue.popleft()
            dc = dist[cell]
            if dc >= limit:
                continue
            for off in offsets:
                nb = cell + off
                if inside[nb] and nb not in dist:
                    dist[nb] = dc + 1
                    queue.append(nb)
        return dist

    def cost(self, s: int, o: int, t: int, p: int, d: int) -> float:
        """Estimated time of the join from visit ``(s, o)`` to visit ``(t, p)``, ``d`` steps apart."""
        return _transition(
            self.exit_(s, o),
            self.exit_head(s, o),
            self.entry(t, p),
            self.entry_head(t, p),
            d,
            self.width,
            self.turn_weight,
        )

    def between(self, x: int, y: int) -> int:
        """Steps from ``x`` to ``y`` inside the territory."""
        if x == y:
            return 0
        d = self.near[x].get(y)
        if d is None:
            d = self.far.get((x, y))
            if d is None:
                d = self.bfs(x, self.rows * self.cols)[y]
                self.far[(x, y)] = self.far[(y, x)] = d
        return d

    def near_steps(self, x: int, y: int) -> int | None:
        """Steps from ``x`` to ``y`` when they are near (0 for the same cell), else ``None``."""
        return 0 if x == y else self.near[x].get(y)

    def link(self, u: Visit, v: Visit) -> float:
        """Estimated time of the join from visit ``u`` to visit ``v``."""
        return self.cost(*u, *v, self.between(self.exit_(*u), self.entry(*v)))

    def materialise(self, order: list[Visit]) -> list[int]:
        """The walk: each piece in ``order``, joined by :func:`_join` ways."""
        walk = list(self.pieces[0])
        heading = self.exit_head(0, 0)
        for s, o in order[1:]:
            y = self.entry(s, o)
            walk.extend(_join(walk[-1], heading, y, self.entry_head(s, o), self.inside, self.width))
            if len(walk) >= 2:
                heading = self.offsets.index(walk[-1] - walk[-2])
            piece = self.pieces[s] if o == 0 else self.pieces[s][::-1]
            walk.extend(piece[1:])
            if len(piece) > 1:
                heading = self.exit_head(s, o)
        return walk


def _greedy_joins(graph: _PieceGraph, budget: int) -> dict[tuple[int, int], tuple[int, int, int]]:
    """Greedy-edge construction: the cheapest joins of run ends that keep every run at most two
    joins (one per end) and make no cycle, the chains' free ends looking three times as far
    each round. Returns ``partner[(piece, end)] = (piece, end, steps)``."""
    n = len(graph.ends)
    edges: list[tuple[float, int, int, int, int, int]] = []
    for x, slots in graph.at.items():
        for q, d in graph.near[x].items():
            for s, e in slots:
                for t, f in graph.at[q]:
                    if s < t and t != 0:
                        edges.append((graph.cost(s, 1 - e, t, f, d), s, e, t, f, d))
    edges.sort()
    partner: dict[tuple[int, int], tuple[int, int, int]] = {(0, 0): (-1, -1, 0)}  # the start is entered by nothing
    chains = DisjointSet(range(n))
    graph.work += len(edges)
    reach = RADIUS
    while True:
        for _, s, e, t, f, d in edges:
            if (s, e) in partner or (t, f) in partner:
                continue
            if not chains.merge(s, t):  # s and t already end one chain: no cycles
                continue
            partner[(s, e)] = (t, f, d)
            partner[(t, f)] = (s, e, d)
        free = [(s, e) for s in range(n) for e in (0, 1) if (s, e) not in partner]
        if len(free) <= 2 or graph.work >= budget or reach > graph.rows + graph.cols:
            return partner
        reach *= 3
        edges = _free_end_joins(graph, free, reach)


def _free_end_joins(
    graph: _PieceGraph, free: list[tuple[int, int]], reach: int
) -> list[tuple[float, int, int, int, int, int]]:
    """The joins between the free ``(piece, end)`` pairs at most ``reach`` steps apart, cheapest first."""
    ends_free: dict[int, list[int]] = {}
    for s, e in free:
        ends_free.setdefault(graph.ends[s][e], []).append(e + 2 * s)
    edges = []
    for x, slots_x in ends_free.items():
        reached = graph.bfs(x, reach)
        graph.work += len(reached)
        for q, d in reached.items():
            if q <= x or q not in ends_free:
                continue
            graph.far[(x, q)] = graph.far[(q, x)] = d
            for se in slots_x:
                for tf in ends_free[q]:
                    s, e, t, f = se // 2, se % 2, tf // 2, tf % 2
                    if s != t:
                        edges.append((graph.cost(s, 1 - e, t, f, d), s, e, t, f, d))
    edges.sort()
    return edges


def _chain_order(graph: _PieceGraph, partner: dict[tuple[int, int], tuple[int, int, int]]) -> list[Visit]:
    """The visits from the start along the joined chains; at a chain's end, on to the cheapest
    free piece end among the nearest (breadth-first inside the territory)."""
    n = len(graph.ends)
    done = [False] * n
    done[0] = True
    order: list[Visit] = [(0, 0)]
    while len(order) < n:
        s, o = order[-1]
        joined = partner.get((s, 1 - o))
        if joined is not None and joined[0] >= 0 and not done[joined[0]]:
            t, f, _ = joined
        else:
            t, f = _nearest_free_end(graph, partner, done, (s, o))
        done[t] = True
        order.append((t, f))
    return order


def _nearest_free_end(
    graph: _PieceGraph, partner: dict[tuple[int, int], tuple[int, int, int]], done: list[bool], last: Visit
) -> Visit:
    """The cheapest unjoined end of an unvisited piece among the nearest ones to ``last``'s exit."""
    s, o = last
    x = graph.exit_(s, o)
    best: tuple[float, int, int] | None = None
    dist = {x: 0}
    queue = deque([x])
    found = -1
    while queue:
        cell = queue.popleft()
        graph.work += 1
        if found >= 0 and dist[cell] > found:
            break
        for t, f in graph.at.get(cell, ()):
            if not done[t] and (t, f) not in partner:
                if found < 0:
                    found = dist[cell] + 1
                price = graph.cost(s, o, t, f, dist[cell])
                if best is None or price < best[0]:
                    best = (price, t, f)
        for off in graph.offsets:
            nb = cell + off
            if graph.inside[nb] and nb not in dist:
                dist[nb] = dist[cell] + 1
                queue.append(nb)
    assert best is not None, "the territory is not 4-connected"
    return best[1], best[2]


class _OrderSearch:
    """2-opt (reverse a stretch of visits) and Or-opt (move one visit, either way round) over
    an order of visits while they save time and the work budget lasts."""

    def __init__(self, graph: _PieceGraph, order: list[Visit], budget: int) -> None:
        self.graph, self.order, self.budget = graph, order, budget
        self.n = len(order)
        self.where = [0] * self.n
        self.gap: list[float] = []

    def refresh(self) -> None:
        """Recompute the cost of every join (``gap[k]``: the join after ``order[k]``)."""
        order = self.order
        self.gap[:] = [self.graph.link(order[k], order[k + 1]) for k in range(self.n - 1)]

    def reindex(self) -> None:
        for k, (s, _) in enumerate(self.order):
            self.where[s] = k

    def run(self) -> None:
        graph = self.graph
        self.refresh()
        improved = True
        while improved and graph.work < self.budget:
            self.reindex()
            improved = self.two_opt_pass()
            improved = self.or_opt_pass() or improved

    def gain_2opt(self, i: int, j: int) -> float:
        """Saving of reversing order[i..j] (runs flipped)."""
        graph, order = self.graph, self.order
        old = self.gap[i - 1]
        new = graph.cost(
            *order[i - 1], order[j][0], 1 - order[j][1], graph.near[graph.exit_(*order[i - 1])][graph.exit_(*order[j])]
        )
        if j + 1 < self.n:
            dd = graph.near_steps(graph.entry(*order[i]), graph.entry(*order[j + 1]))
            if dd is None:
                return 0.0
            old += self.gap[j]
            new += graph.cost(order[i][0], 1 - order[i][1], *order[j + 1], dd)
        return old - new

    def two_opt_pass(self) -> bool:
        """Reverse order[i..j] when exit(order[i-1]) is near exit(order[j]) and that saves time."""
        graph, order, where = self.graph, self.order, self.where
        improved = False
        for i in range(1, self.n):
            for q in graph.cand[graph.exit_(*order[i - 1])]:
                for t, e in graph.at[q]:
                    graph.work += 1
                    j = where[t]
                    if j >= i and order[j][1] != e and self.gain_2opt(i, j) > 1e-9:
                        order[i : j + 1] = [(r, 1 - o) for r, o in reversed(order[i : j + 1])]
                        for k in range(i, j + 1):
                            where[order[k][0]] = k
                        self.refresh()
                        graph.work += self.n
                        improved = True
                        break
            if graph.work >= self.budget:
                break
        return improved

    def or_opt_pass(self) -> bool:
        """Move one visit next to a visit whose end is near one of its ends, either way round."""
        graph, order = self.graph, self.order
        improved = False
        for k in range(1, self.n):
            if graph.work >= self.budget:
                break
            move = self.best_move(k)
            if move is not None:
                _, p, o = move
                u = order[k]
                del order[k]
                order.insert(p + 1 if p < k else p, (u[0], o))
                self.reindex()
                self.refresh()
                graph.work += self.n
                improved = True
        return improved

    def best_move(self, k: int) -> tuple[float, int, int] | None:
        """The best saving ``(saving, p, o)`` of moving ``order[k]`` after ``order[p]`` walked
        way ``o``, or ``None``."""
        graph, order, n = self.graph, self.order, self.n
        u = order[k]
        removed = self.gap[k - 1] + (self.gap[k] if k + 1 < n else 0.0)
        if k + 1 < n:
            dd = graph.near_steps(graph.exit_(*order[k - 1]), graph.entry(*order[k + 1]))
            if dd is None:
                return None
            removed -= graph.cost(*order[k - 1], *order[k + 1], dd)
        move: tuple[float, int, int] | None = None
        for cell in {graph.ends[u[0]][0], graph.ends[u[0]][1]}:
            for q in graph.cand[cell]:
                for t, _ in graph.at[q]:
                    graph.work += 1
                    p = self.where[t]
                    if p in (k - 1, k) or t == u[0]:
                        continue
                    for o in (0, 1):
                        added = self.insertion_cost(k, p, (u[0], o))
                        if added is not None and removed - added > 1e-9 and (move is None or removed - added > move[0]):
                            move = (removed - added, p, o)
        return move

    def insertion_cost(self, k: int, p: int, v: Visit) -> float | None:
        """Added time of visit ``v`` (``order[k]`` turned either way) between ``order[p]`` and
        ``order[p + 1]``, or ``None`` when its ends are not near theirs."""
        graph, order = self.graph, self.order
        d1 = graph.near_steps(graph.exit_(*order[p]), graph.entry(*v))
        if d1 is None:
            return None
        added = graph.cost(*order[p], *v, d1)
        if p + 1 < self.n and p + 1 != k:
            d2 = graph.near_steps(graph.exit_(*v), graph.entry(*order[p + 1]))
            if d2 is None:
                return None
            added += graph.cost(*v, *order[p + 1], d2) - self.gap[p]
        elif p + 1 == k:
            return None
        return added
