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

import numpy as np
from scipy.cluster.hierarchy import DisjointSet

from coverage_envs.grid_map import Cell
from coverage_envs.lower_bounds import row_run_ids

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
NEIGHBOURS = 8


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


def segment_order_tour(territory: np.ndarray, start: Cell, *, axis: int = 1, budget: int = 200_000) -> list[Cell]:
    """A walk from ``start`` through every cell of the 4-connected ``territory`` (bool mask)
    that sweeps every maximal run along ``axis`` (1: rows, 0: columns) in one piece, runs in
    the order of the module docstring; ``budget`` bounds the candidate moves examined. It ends at
    the last cell of the last run."""
    padded = np.pad(np.asarray(territory, dtype=bool), 1)
    width = territory.shape[1] + 2
    s0 = (start[0] + 1) * width + start[1] + 1
    if not padded.ravel()[s0]:
        raise ValueError(f"start {start} is not in the territory")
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
    walk = piece_tour(padded, pieces, budget=budget)
    return [(cell // width - 1, cell % width - 1) for cell in walk]


def piece_tour(padded: np.ndarray, pieces: list[list[int]], *, budget: int = 200_000) -> list[int]:
    """One walk through ``pieces`` (lists of flat indices of the padded territory mask
    ``padded``, consecutive cells 4-neighbours, every territory cell in some piece), each
    walked in one go either way round, ``pieces[0]`` first from its first cell; pieces are
    ordered and joined as in the module docstring. Returns flat padded indices."""
    turn_weight, radius, neighbours = TURN_WEIGHT, RADIUS, NEIGHBOURS
    rows, cols = padded.shape[0] - 2, padded.shape[1] - 2
    width = cols + 2
    inside = padded.ravel().tolist()
    offsets = (-width, -1, width, 1)
    ends: list[tuple[int, int]] = [(piece[0], piece[-1]) for piece in pieces]
    heads: list[tuple[int, int]] = [
        (offsets.index(p[1] - p[0]), offsets.index(p[-1] - p[-2])) if len(p) > 1 else (-1, -1) for p in pieces
    ]
    n = len(ends)
    at: dict[int, list[tuple[int, int]]] = {}
    for s, (lo, hi) in enumerate(ends):
        at.setdefault(lo, []).append((s, 0))
        at.setdefault(hi, []).append((s, 1))

    def entry(s: int, o: int) -> int:
        return ends[s][o]

    def exit_(s: int, o: int) -> int:
        return ends[s][1 - o]

    def entry_head(s: int, o: int) -> int:
        """Heading of the first move through piece ``s`` walked in direction ``o``."""
        h = heads[s][o]
        return h if o == 0 or h < 0 else (h + 2) % 4

    def exit_head(s: int, o: int) -> int:
        """Heading of the last move through piece ``s`` walked in direction ``o``."""
        h = heads[s][1 - o]
        return h if o == 0 or h < 0 else (h + 2) % 4

    def bfs(src: int, limit: int) -> dict[int, int]:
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

    near: dict[int, dict[int, int]] = {}
    for cell in at:
        near[cell] = {q: d for q, d in bfs(cell, radius).items() if q in at and q != cell}

    # Local-search candidates: the ``neighbours`` nearest run ends of each run end.
    cand = {x: sorted(qs, key=lambda q: (qs[q], q))[:neighbours] for x, qs in near.items()}

    def cost(s: int, o: int, t: int, p: int, d: int) -> float:
        return _transition(exit_(s, o), exit_head(s, o), entry(t, p), entry_head(t, p), d, width, turn_weight)

    # Greedy-edge construction: the cheapest joins of run ends that keep every run at most
    # two joins (one per end) and make no cycle, then the chains linked nearest first.
    edges: list[tuple[float, int, int, int, int, int]] = []
    for x, slots in at.items():
        for q, d in near[x].items():
            for s, e in slots:
                for t, f in at[q]:
                    if s < t and t != 0:
                        edges.append((cost(s, 1 - e, t, f, d), s, e, t, f, d))
    edges.sort()
    partner: dict[tuple[int, int], tuple[int, int, int]] = {}
    partner[(0, 0)] = (-1, -1, 0)  # the start is entered by nothing
    chains = DisjointSet(range(n))
    work = len(edges)
    far: dict[tuple[int, int], int] = {}
    reach = radius
    while True:
        for _, s, e, t, f, d in edges:
            if (s, e) in partner or (t, f) in partner:
                continue
            if not chains.merge(s, t):  # s and t already end one chain: no cycles
                continue
            partner[(s, e)] = (t, f, d)
            partner[(t, f)] = (s, e, d)
        # Chains left: join their free ends, looking three times as far each round.
        free = [(s, e) for s in range(n) for e in (0, 1) if (s, e) not in partner]
        if len(free) <= 2 or work >= budget or reach > rows + cols:
            break
        reach *= 3
        ends_free: dict[int, list[int]] = {}
        for s, e in free:
            ends_free.setdefault(ends[s][e], []).append(e + 2 * s)
        edges = []
        for x, slots_x in ends_free.items():
            reached = bfs(x, reach)
            work += len(reached)
            for q, d in reached.items():
                if q <= x or q not in ends_free:
                    continue
                far[(x, q)] = far[(q, x)] = d
                for se in slots_x:
                    for tf in ends_free[q]:
                        s, e, t, f = se // 2, se % 2, tf // 2, tf % 2
                        if s != t:
                            edges.append((cost(s, 1 - e, t, f, d), s, e, t, f, d))
        edges.sort()
    done = [False] * n
    done[0] = True
    order = [(0, 0)]
    while len(order) < n:
        s, o = order[-1]
        joined = partner.get((s, 1 - o))
        if joined is not None and joined[0] >= 0 and not done[joined[0]]:
            t, f, d = joined
            done[t] = True
            order.append((t, f))
            continue
        x = exit_(s, o)
        best: tuple[float, int, int] | None = None
        dist = {x: 0}
        queue = deque([x])
        found = -1
        while queue:
            cell = queue.popleft()
            work += 1
            if found >= 0 and dist[cell] > found:
                break
            for t, f in at.get(cell, ()):
                if not done[t] and (t, f) not in partner:
                    if found < 0:
                        found = dist[cell] + 1
                    price = cost(s, o, t, f, dist[cell])
                    if best is None or price < best[0]:
                        best = (price, t, f)
            for off in offsets:
                nb = cell + off
                if inside[nb] and nb not in dist:
                    dist[nb] = dist[cell] + 1
                    queue.append(nb)
        assert best is not None, "the territory is not 4-connected"
        _, t, f = best
        done[t] = True
        order.append((t, f))

    def between(x: int, y: int) -> int:
        """Steps from ``x`` to ``y`` inside the territory."""
        if x == y:
            return 0
        d = near[x].get(y)
        if d is None:
            d = far.get((x, y))
            if d is None:
                d = bfs(x, rows * cols)[y]
                far[(x, y)] = far[(y, x)] = d
        return d

    gap: list[float] = []

    def link_at(k: int) -> float:
        """Cost of the join after ``order[k]`` (cached in ``gap``)."""
        return gap[k]

    def refresh() -> None:
        gap[:] = [link(order[k], order[k + 1]) for k in range(n - 1)]

    def link(u: tuple[int, int], v: tuple[int, int]) -> float:
        x, y = exit_(*u), entry(*v)
        return cost(*u, *v, between(x, y))

    def gain_2opt(i: int, j: int) -> float:
        """Saving of reversing order[i..j] (runs flipped)."""
        old = link_at(i - 1)
        new = cost(*order[i - 1], order[j][0], 1 - order[j][1], near[exit_(*order[i - 1])][exit_(*order[j])])
        if j + 1 < n:
            back = entry(*order[i])
            y = entry(*order[j + 1])
            dd = 0 if back == y else near[back].get(y)
            if dd is None:
                return 0.0
            old += link_at(j)
            new += cost(order[i][0], 1 - order[i][1], *order[j + 1], dd)
        return old - new

    where = [0] * n
    refresh()
    improved = True
    while improved and work < budget:
        improved = False
        for k, (s, _) in enumerate(order):
            where[s] = k
        # 2-opt: reverse order[i..j] when exit(order[i-1]) is near exit(order[j]).
        for i in range(1, n):
            x = exit_(*order[i - 1])
            for q in cand[x]:
                for t, e in at[q]:
                    work += 1
                    j = where[t]
                    if j >= i and order[j][1] != e and gain_2opt(i, j) > 1e-9:
                        order[i : j + 1] = [(r, 1 - o) for r, o in reversed(order[i : j + 1])]
                        for k in range(i, j + 1):
                            where[order[k][0]] = k
                        refresh()
                        work += n
                        improved = True
                        x = exit_(*order[i - 1])
                        break
            if work >= budget:
                break
        # Or-opt: move one run next to a run whose end is near one of its ends (either way round).
        for k in range(1, n):
            if work >= budget:
                break
            u = order[k]
            removed = link_at(k - 1) + (link_at(k) if k + 1 < n else 0.0)
            if k + 1 < n:
                x, y = exit_(*order[k - 1]), entry(*order[k + 1])
                dd = 0 if x == y else near[x].get(y)
                if dd is None:
                    continue
                removed -= cost(*order[k - 1], *order[k + 1], dd)
            move: tuple[float, int, int] | None = None
            for cell in {ends[u[0]][0], ends[u[0]][1]}:
                for q in cand[cell]:
                    for t, _ in at[q]:
                        work += 1
                        p = where[t]
                        if p in (k - 1, k) or t == u[0]:
                            continue
                        # insert u between order[p] and order[p + 1]
                        for o in (0, 1):
                            v = (u[0], o)
                            a1, a2 = exit_(*order[p]), entry(*v)
                            d1 = 0 if a1 == a2 else near[a1].get(a2)
                            if d1 is None:
                                continue
                            added = cost(*order[p], *v, d1)
                            if p + 1 < n and p + 1 != k:
                                b1, b2 = exit_(*v), entry(*order[p + 1])
                                d2 = 0 if b1 == b2 else near[b1].get(b2)
                                if d2 is None:
                                    continue
                                added += cost(*v, *order[p + 1], d2) - link_at(p)
                            elif p + 1 == k:
                                continue
                            if removed - added > 1e-9 and (move is None or removed - added > move[0]):
                                move = (removed - added, p, o)
            if move is not None:
                _, p, o = move
                del order[k]
                order.insert(p + 1 if p < k else p, (u[0], o))
                for m, (r, _) in enumerate(order):
                    where[r] = m
                refresh()
                work += n
                improved = True
    # Materialise: walk each piece, join pieces by straight-first shortest paths.
    walk = list(pieces[0])
    heading = exit_head(0, 0)
    for s, o in order[1:]:
        y = entry(s, o)
        walk.extend(_join(walk[-1], heading, y, entry_head(s, o), inside, width))
        if len(walk) >= 2:
            heading = offsets.index(walk[-1] - walk[-2])
        piece = pieces[s] if o == 0 else pieces[s][::-1]
        walk.extend(piece[1:])
        if len(piece) > 1:
            heading = exit_head(s, o)
    return walk
