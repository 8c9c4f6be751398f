"""Corridor tour: a route-inspection (rural-postman-like) walk over a territory's one-cell corridors.

Cells of the territory with exactly two territory neighbours are *corridor* cells; every other
cell (junctions, dead ends, open-area cells) and the start is a *node*. Walking from a node
through corridor cells until the next node gives the *chains*; a chain with at least one
corridor cell must be traversed, a chain between two adjacent nodes (no corridor cell) is
optional. The tour

1. joins the components of the required chains (and lone nodes) by optional unit chains
   (a spanning forest of the components, earlier chains first), so every node lies on the
   walked multigraph;
2. makes the multigraph Eulerian up to the two ends (the start and a free end) by duplicating
   shortest chain paths between odd nodes, the odd nodes paired by a light matching on
   shortest-path lengths (closest pairs first within a search radius, the rest among
   themselves, then 2-opt exchanges of pairs; the one left over is the walk's end);
3. walks an Euler path from the start (Hierholzer), preferring at each node the chain whose
   first step keeps the heading.

Each corridor is then walked once when it can be entered and left at different ends, twice
only when the matching asks. Cost: a multi-source Dijkstra over the contracted graph from
the odd nodes, so :func:`corridor_tour` is only worth running (and :data:`MAX_ODD` bounds it)
on territories made mostly of corridors (:func:`corridor_share`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra, minimum_spanning_tree

from coverage_envs.grid_map import FOUR_CONNECTED, Cell
from planners.padded_grid import framed

#: Odd nodes beyond which :func:`corridor_tour` gives up (returns ``None``).
MAX_ODD = 600
#: Cells within which odd nodes look for partners first (a bounded search; the rest search on).
PAIR_RADIUS = 8
#: Stand-in for an infinite distance in the pair exchanges.
UNREACHED = 1e9


def _degrees(territory: np.ndarray) -> np.ndarray:
    t = framed(np.asarray(territory, dtype=np.int8))
    deg = t[:-2, 1:-1] + t[2:, 1:-1] + t[1:-1, :-2] + t[1:-1, 2:]
    return np.where(territory, deg, 0)


def greedy_matching(dist: np.ndarray) -> list[tuple[int, int]]:
    """Pairs of the ``k`` nodes of the distance matrix ``dist``, closest pairs first (one node is
    left over when ``k`` is odd; nodes with no finite distance left stay unpaired)."""
    k = len(dist)
    iu, ju = np.nonzero(np.triu(np.isfinite(dist), 1))
    order = np.lexsort((ju, iu, dist[iu, ju]))
    matched = [False] * k
    pairs: list[tuple[int, int]] = []
    for i, j in zip(iu[order].tolist(), ju[order].tolist(), strict=True):
        if not (matched[i] or matched[j]):
            matched[i] = matched[j] = True
            pairs.append((i, j))
            if len(pairs) == k // 2:
                break
    return pairs


def improve_matching(
    dist: np.ndarray, pairs: list[tuple[int, int]], max_rounds: int | None = None
) -> list[tuple[int, int]]:
    """``pairs`` (a matching of the ``k`` nodes of the symmetric distance matrix ``dist``, at
    most one node left over) after 2-opt exchanges: two pairs ``a-b, c-d`` become ``a-c, b-d``
    or ``a-d, b-c`` (each round makes the best exchanges that touch different pairs, best
    first), the left-over node paired with a zero-cost extra node, until none saves anything
    or after ``max_rounds`` (default ``k``) rounds.
    Infinite distances are never chosen."""
    k = len(dist)
    if k <= 3 or not pairs:
        return pairs
    d = np.asarray(dist, dtype=float)
    d = np.where(np.isfinite(d), d, UNREACHED)
    grid = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    unpaired = np.ones(k, dtype=bool)
    unpaired[grid.ravel()] = False
    left = np.flatnonzero(unpaired)
    if left.size:
        d = np.pad(d, ((0, 1), (0, 1)))
        grid = np.vstack([grid, [[int(left[0]), k]]])
    for _ in range(k if max_rounds is None else max_rounds):
        a, b = grid[:, 0], grid[:, 1]
        now = d[a, b]
        base = now[:, None] + now[None, :]
        same = base - (d[a[:, None], a[None, :]] + d[b[:, None], b[None, :]])  # a-c, b-d
        cross = base - (d[a[:, None], b[None, :]] + d[b[:, None], a[None, :]])  # a-d, b-c
        gain = np.triu(np.maximum(same, cross), 1)
        good = np.flatnonzero(gain > 1e-9)
        if good.size == 0:
            break
        # The best exchanges of pairs not touched yet this round, all at once.
        busy = np.zeros(len(grid), dtype=bool)
        for flat_ij in good[np.argsort(-gain.ravel()[good], kind="stable")].tolist():
            i, j = divmod(flat_ij, len(grid))
            if busy[i] or busy[j]:
                continue
            busy[i] = busy[j] = True
            ai, bi, aj, bj = grid[i, 0], grid[i, 1], grid[j, 0], grid[j, 1]
            grid[i], grid[j] = ((ai, aj), (bi, bj)) if same[i, j] >= cross[i, j] else ((ai, bj), (bi, aj))
    return [(int(min(x, y)), int(max(x, y))) for x, y in grid if x < k and y < k]


def corridor_share(territory: np.ndarray, min_length: int = 1) -> float:
    """Share of the territory's cells with exactly two territory neighbours (counting only
    runs of such cells at least ``min_length`` long: real corridors rather than corners)."""
    territory = np.asarray(territory, dtype=bool)
    n = int(np.count_nonzero(territory))
    corridor = _degrees(territory) == 2
    if min_length > 1:
        labels, _ = ndimage.label(corridor, structure=FOUR_CONNECTED)
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        corridor = sizes[labels] >= min_length
    return float(np.count_nonzero(corridor)) / max(n, 1)


def corridor_tour(territory: np.ndarray, start: Cell, *, prefer: str | None = None) -> list[Cell] | None:
    """An Euler-path coverage walk of ``territory`` from ``start`` (see the module docstring).

    The walk stops at its last newly covered cell. Returns ``None`` when the territory has more
    than :data:`MAX_ODD` odd nodes. ``prefer="rows"`` (or ``"cols"``) joins the components by
    unit chains along rows (columns) first, which in open areas gives forests of long rows
    (columns) and fewer turns; by default the unit chains are taken in cell order.
    """
    if prefer not in (None, "rows", "cols"):
        raise ValueError(f"prefer must be None, 'rows' or 'cols', got {prefer!r}")
    territory = np.asarray(territory, dtype=bool)
    if int(np.count_nonzero(territory)) == 1:
        return [start]
    graph = _ChainGraph.build(territory, start)
    used = _spanning_chains(graph, prefer)
    extra = _pairing_chains(graph, used)
    if extra is None:
        return None
    slots = np.array(used + extra, dtype=np.int64)
    return _walk_cells(graph, slots, _euler_half_edges(graph, slots))


@dataclass(frozen=True)
class _ChainGraph:
    """A territory's nodes and chains (step 0 of the module docstring).

    Chains ``0 .. n_long - 1`` are the long ones (through corridor cells, ``cells_of`` from
    node ``ends_u`` to node ``ends_v``); the rest are unit chains between two adjacent nodes
    (``unit_k``: the index of the first node, ``unit_h``: the heading from it, ``unit_far``:
    the cell of the second). Per chain: its first two and last two cells and its length."""

    cols: int
    s0: int
    nodes: np.ndarray
    node_id: np.ndarray
    cells_of: list[list[int]]
    unit_k: np.ndarray
    unit_h: np.ndarray
    unit_far: np.ndarray
    ends_u: np.ndarray
    ends_v: np.ndarray
    head: np.ndarray
    second: np.ndarray
    tail: np.ndarray
    penult: np.ndarray
    length: np.ndarray

    @property
    def n(self) -> int:
        return int(self.nodes.size)

    @property
    def n_long(self) -> int:
        return len(self.cells_of)

    @classmethod
    def build(cls, territory: np.ndarray, start: Cell) -> _ChainGraph:
        """The nodes (cells of other than two territory neighbours, and the start) and chains."""
        rows, cols = territory.shape
        deg = _degrees(territory)
        flat = territory.ravel()
        s0 = start[0] * cols + start[1]
        is_node = (deg.ravel() != 2) & flat
        is_node[s0] = True
        nodes = np.flatnonzero(is_node)
        node_id = np.full(flat.size, -1, dtype=np.int64)
        node_id[nodes] = np.arange(nodes.size)
        nbr = _neighbours(flat.reshape(rows, cols))
        # Chains, each found once: long chains (through corridor cells) by walking from their
        # nodes, unit chains (two adjacent nodes) at once.
        corridor = flat & ~is_node
        ends = nbr[nodes]
        into = (ends >= 0) & corridor[np.maximum(ends, 0)]
        corridor_cells = np.flatnonzero(corridor)
        # A corridor cell has exactly two neighbours: the two non-negative entries, sorted last.
        links = dict(zip(corridor_cells.tolist(), np.sort(nbr[corridor_cells], axis=1)[:, 2:].tolist(), strict=True))
        closed: set[tuple[int, int]] = set()
        cells_of: list[list[int]] = []
        long_u: list[int] = []
        long_v: list[int] = []
        node_list = nodes.tolist()
        node_of = node_id.tolist()
        is_node_list = is_node.tolist()
        for k, h in zip(*np.nonzero(into), strict=True):
            u, first = node_list[k], int(ends[k, h])
            if (u, first) in closed:
                continue
            cells = [u, first]
            prev, cur = u, first
            while not is_node_list[cur]:
                a, b = links[cur]
                prev, cur = cur, (b if a == prev else a)
                cells.append(cur)
            closed.add((cur, prev))
            cells_of.append(cells)
            long_u.append(int(k))
            long_v.append(node_of[cur])
        unit_k, unit_h = np.nonzero((ends >= 0) & is_node[np.maximum(ends, 0)] & (ends > nodes[:, None]))
        unit_far = ends[unit_k, unit_h]
        return cls(
            cols=cols,
            s0=s0,
            nodes=nodes,
            node_id=node_id,
            cells_of=cells_of,
            unit_k=unit_k,
            unit_h=unit_h,
            unit_far=unit_far,
            ends_u=np.concatenate([np.array(long_u, dtype=np.int64), unit_k]),
            ends_v=np.concatenate([np.array(long_v, dtype=np.int64), node_id[unit_far]]),
            head=np.array([c[0] for c in cells_of] + nodes[unit_k].tolist(), dtype=np.int64),
            second=np.array([c[1] for c in cells_of] + unit_far.tolist(), dtype=np.int64),
            tail=np.array([c[-1] for c in cells_of] + unit_far.tolist(), dtype=np.int64),
            penult=np.array([c[-2] for c in cells_of] + nodes[unit_k].tolist(), dtype=np.int64),
            length=np.array([len(c) - 1 for c in cells_of] + [1] * int(unit_k.size), dtype=np.int64),
        )


def _neighbours(grid: np.ndarray) -> np.ndarray:
    """``(cells, 4)``: per cell of the mask ``grid`` its territory neighbours up, right, down,
    left as flat indices (-1 for none)."""
    rows, cols = grid.shape
    index = np.arange(grid.size).reshape(rows, cols)
    around = np.full((rows, cols, 4), -1, dtype=np.int64)
    around[1:, :, 0] = np.where(grid[:-1, :], index[:-1, :], -1)
    around[:, :-1, 1] = np.where(grid[:, 1:], index[:, 1:], -1)
    around[:-1, :, 2] = np.where(grid[1:, :], index[1:, :], -1)
    around[:, 1:, 3] = np.where(grid[:, :-1], index[:, :-1], -1)
    return np.where(grid[..., None], around, -1).reshape(-1, 4)


def _spanning_chains(graph: _ChainGraph, prefer: str | None) -> list[int]:
    """Step 1: the required chains all, then unit chains joining what they leave apart (a
    spanning forest of the components, earlier chains first)."""
    n, n_long, ends_u, ends_v = graph.n, graph.n_long, graph.ends_u, graph.ends_v
    used = list(range(n_long))
    required = csr_matrix((np.ones(n_long), (ends_u[:n_long], ends_v[:n_long])), shape=(n, n))
    _, comp = connected_components(required, directed=False)
    cu, cv = comp[ends_u[n_long:]], comp[ends_v[n_long:]]
    lo, hi = np.minimum(cu, cv), np.maximum(cu, cv)
    apart = np.flatnonzero(lo != hi)
    if apart.size:
        _, once = np.unique(lo[apart] * n + hi[apart], return_index=True)
        pick = apart[np.sort(once)]
        if prefer is not None:
            # Unit chains run right (heading 1) or down (heading 2) from their first node.
            pick = pick[np.lexsort((np.arange(pick.size), graph.unit_h[pick] != (1 if prefer == "rows" else 2)))]
        weight = 1.0 + np.arange(1, pick.size + 1) / (pick.size + 1.0)
        forest = minimum_spanning_tree(
            csr_matrix((weight, (lo[pick], hi[pick])), shape=(int(comp.max()) + 1,) * 2)
        ).tocoo()
        rank = np.rint((forest.data - 1.0) * (pick.size + 1.0)).astype(np.int64) - 1
        used += sorted((n_long + pick[rank]).tolist())
    return used


def _pairing_chains(graph: _ChainGraph, used: list[int]) -> list[int] | None:
    """Step 2: the chains walked twice, along shortest paths between paired odd nodes (``None``
    beyond :data:`MAX_ODD` odd nodes)."""
    n, ends_u, ends_v, length = graph.n, graph.ends_u, graph.ends_v, graph.length
    odd = (np.bincount(ends_u[used], minlength=n) + np.bincount(ends_v[used], minlength=n)) % 2 == 1
    targets = odd.copy()
    targets[graph.node_id[graph.s0]] ^= True
    tnodes = [int(i) for i in np.flatnonzero(targets)]
    if len(tnodes) > MAX_ODD:
        return None
    extra: list[int] = []
    if len(tnodes) <= 1:
        return extra
    # The shortest chain between each pair of nodes (the first of equal ones).
    lo_end, hi_end = np.minimum(ends_u, ends_v), np.maximum(ends_u, ends_v)
    proper = np.flatnonzero(lo_end != hi_end)
    pair_key = lo_end[proper] * n + hi_end[proper]
    order = proper[np.lexsort((proper, length[proper], pair_key))]
    shortest = order[np.r_[True, np.diff(pair_key[np.searchsorted(proper, order)]) != 0]]
    best_edge = dict(zip(zip(lo_end[shortest].tolist(), hi_end[shortest].tolist()), shortest.tolist()))
    w = length[shortest].astype(float)
    graph_matrix = csr_matrix(
        (np.r_[w, w], (np.r_[lo_end[shortest], hi_end[shortest]], np.r_[hi_end[shortest], lo_end[shortest]])),
        shape=(n, n),
    )
    # Odd nodes pair up with near ones: a search PAIR_RADIUS far from each, closest pairs
    # first; the nodes left without a partner search on and pair among themselves.
    dist, pred = dijkstra(graph_matrix, indices=tnodes, return_predecessors=True, limit=PAIR_RADIUS)
    sub = dist[:, tnodes]
    pairs = greedy_matching(sub)
    source = {i: pred[i] for i in range(len(tnodes))}
    taken = np.zeros(len(tnodes), dtype=bool)
    taken[np.array(pairs, dtype=np.int64).ravel()] = True
    rest = np.flatnonzero(~taken)
    if rest.size > 1:
        far, far_pred = dijkstra(graph_matrix, indices=[tnodes[i] for i in rest], return_predecessors=True)
        sub[rest, :] = far[:, tnodes]
        sub[:, rest] = far[:, tnodes].T
        source.update({int(i): far_pred[r] for r, i in enumerate(rest)})
        pairs += [(int(rest[a]), int(rest[b])) for a, b in greedy_matching(far[:, [tnodes[i] for i in rest]])]
    pairs = improve_matching(sub, pairs)
    searched_far = set(rest.tolist())
    for i, j in pairs:
        if j in searched_far and i not in searched_far:
            i, j = j, i
        row = source[i]
        # the shortest path from tnodes[j] back to the source tnodes[i]
        x = tnodes[j]
        while x != tnodes[i]:
            y = int(row[x])
            extra.append(best_edge[(min(x, y), max(x, y))])
            x = y
    return extra


def _euler_half_edges(graph: _ChainGraph, slots: np.ndarray) -> list[int]:
    """Step 3: the walked half-edges in walking order (Hierholzer from the start, preferring
    the chain that keeps the heading). Slot ``s`` is chain ``slots[s]``, walked from its
    ``u`` end (half-edge ``2 s``) or from its ``v`` end (``2 s + 1``)."""
    cols, n = graph.cols, graph.n
    heading_of = np.zeros(2 * cols + 2, dtype=np.int64)
    for k, step in enumerate((-cols, 1, cols, -1)):
        heading_of[step + cols + 1] = k
    # Per half-edge: the heading of its first step, the node reached and the heading on
    # arrival; per node its half-edges in order (a slice of ``order``).
    h_head, h_second, h_penult, h_tail = graph.head[slots], graph.second[slots], graph.penult[slots], graph.tail[slots]
    leave = np.stack([heading_of[h_second - h_head + cols + 1], heading_of[h_penult - h_tail + cols + 1]], axis=1)
    arrive = np.stack([heading_of[h_tail - h_penult + cols + 1], heading_of[h_head - h_second + cols + 1]], axis=1)
    from_node = np.stack([graph.ends_u[slots], graph.ends_v[slots]], axis=1).ravel()
    order_arr = np.argsort(from_node, kind="stable")
    begin = np.searchsorted(from_node[order_arr], np.arange(n + 1)).tolist()
    order = order_arr.tolist()
    first_heading = leave.ravel().tolist()
    reach = np.stack([graph.ends_v[slots], graph.ends_u[slots]], axis=1).ravel().tolist()
    arrival = arrive.ravel().tolist()
    done = [False] * len(slots)
    stack: list[tuple[int, int]] = [(int(graph.node_id[graph.s0]), -1)]  # (node, heading on arrival)
    arrived: list[int] = []
    out: list[int] = []
    # ``first[node]``: the node's first half-edge in ``order`` that may not be walked yet (the
    # walked ones before it are skipped once, not at every return to the node).
    first = begin[:-1]
    while stack:
        node, heading = stack[-1]
        best = -1
        k, end = first[node], begin[node + 1]
        while k < end and done[order[k] >> 1]:
            k += 1
        first[node] = k
        while k < end:
            h = order[k]
            k += 1
            if done[h >> 1]:
                continue
            if best < 0:
                best = h
                if heading < 0:
                    break
            if first_heading[h] == heading:
                best = h
                break
        if best < 0:
            stack.pop()
            if arrived:
                out.append(arrived.pop())
            continue
        done[best >> 1] = True
        stack.append((reach[best], arrival[best]))
        arrived.append(best)
    return out[::-1]


def _walk_cells(graph: _ChainGraph, slots: np.ndarray, half_edges: list[int]) -> list[Cell]:
    """The cells of the half-edges in walking order (each without its first cell), at once, up
    to the last newly covered cell."""
    walked = np.array(half_edges, dtype=np.int64)
    chain = slots[walked >> 1]
    backward = (walked & 1).astype(bool)
    length, n_long = graph.length, graph.n_long
    # Every chain as one stretch of ``stretch`` (its length + 1 cells): long chains' cells, then
    # each unit chain's two ends.
    offsets = np.cumsum(length + 1) - (length + 1)
    long_cells = np.fromiter(
        itertools.chain.from_iterable(graph.cells_of), dtype=np.int64, count=int((length[:n_long] + 1).sum())
    )
    stretch = np.concatenate([long_cells, np.stack([graph.nodes[graph.unit_k], graph.unit_far], axis=1).ravel()])
    first = offsets[chain]
    count = length[chain]
    base = np.where(backward, first + count - 1, first + 1)
    step_sign = np.where(backward, -1, 1)
    within = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    walk = np.concatenate([[graph.s0], stretch[np.repeat(base, count) + np.repeat(step_sign, count) * within]])
    _, first_seen = np.unique(walk, return_index=True)
    rows_of, cols_of = np.divmod(walk[: int(first_seen.max()) + 1], graph.cols)
    return list(zip(rows_of.tolist(), cols_of.tolist(), strict=True))
