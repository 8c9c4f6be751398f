"""Corridor tour: a route-inspection (rural-postman-like) walk over a territory's one-cell corridors.

Cells of the territory with exactly two territory neighbours are *corridor* cells; every other
cell (junctions, dead ends, open-area cells) and the start is a *node*. Walking from a node
through corridor cells until the next node gives the *chains*; a chain with at least one
corridor cell must be traversed, a chain between two adjacent nodes (no corridor cell) is
optional. The tour

1. joins the components of the required chains (and lone nodes) by optional unit chains
   (Kruskal order, first found wins), so every node lies on the walked multigraph;
2. makes the multigraph Eulerian up to the two ends (the start and a free end) by duplicating
   shortest chain paths between odd nodes, the odd nodes paired by a greedy matching on
   shortest-path lengths (closest pairs first; the one left over is the walk's end);
3. walks an Euler path from the start (Hierholzer), preferring at each node the chain whose
   first step keeps the heading.

Each corridor is then walked once when it can be entered and left at different ends, twice
only when the matching asks. Cost: a multi-source Dijkstra over the contracted graph from
the odd nodes, so :func:`corridor_tour` is only worth running (and :data:`MAX_ODD` bounds it)
on territories made mostly of corridors (:func:`corridor_share`).
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import DisjointSet
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from coverage_envs.grid_map import Cell

#: Odd nodes beyond which :func:`corridor_tour` gives up (returns ``None``).
MAX_ODD = 600


def _degrees(territory: np.ndarray) -> np.ndarray:
    t = np.pad(territory, 1).astype(np.int8)
    deg = t[:-2, 1:-1] + t[2:, 1:-1] + t[1:-1, :-2] + t[1:-1, 2:]
    return np.where(territory, deg, 0)


def corridor_share(territory: np.ndarray) -> float:
    """Share of the territory's cells with exactly two territory neighbours."""
    territory = np.asarray(territory, dtype=bool)
    n = int(np.count_nonzero(territory))
    return float(np.count_nonzero(_degrees(territory) == 2)) / max(n, 1)


def corridor_tour(territory: np.ndarray, start: Cell) -> list[Cell] | None:
    """An Euler-path coverage walk of ``territory`` from ``start`` (see the module docstring).

    The walk stops at its last newly covered cell. Returns ``None`` when the territory has more
    than :data:`MAX_ODD` odd nodes.
    """
    territory = np.asarray(territory, dtype=bool)
    rows, cols = territory.shape
    deg = _degrees(territory)
    flat = territory.ravel()
    s0 = start[0] * cols + start[1]
    if int(np.count_nonzero(flat)) == 1:
        return [start]
    is_node = (deg.ravel() != 2) & flat
    is_node[s0] = True
    steps = (-cols, 1, cols, -1)

    def neighbours(c: int) -> list[int]:
        r, q = divmod(c, cols)
        out = []
        if r > 0 and flat[c - cols]:
            out.append(c - cols)
        if q < cols - 1 and flat[c + 1]:
            out.append(c + 1)
        if r < rows - 1 and flat[c + cols]:
            out.append(c + cols)
        if q > 0 and flat[c - 1]:
            out.append(c - 1)
        return out

    nodes = [int(c) for c in np.flatnonzero(is_node)]
    node_id = {c: i for i, c in enumerate(nodes)}
    # chains: (u, v, cells from u to v inclusive), each found once
    chains: list[tuple[int, int, list[int]]] = []
    seen_first: set[tuple[int, int]] = set()
    for u in nodes:
        for nb in neighbours(u):
            if (u, nb) in seen_first:
                continue
            cells = [u, nb]
            prev, cur = u, nb
            while not is_node[cur]:
                a, b = neighbours(cur)
                prev, cur = cur, (b if a == prev else a)
                cells.append(cur)
            seen_first.add((u, nb))
            seen_first.add((cur, prev))
            chains.append((node_id[u], node_id[cur], cells))
    n = len(nodes)
    joined = DisjointSet(range(n))
    used: list[int] = []
    for e, (u, v, cells) in enumerate(chains):
        if len(cells) > 2:
            used.append(e)
            joined.merge(u, v)
    for e, (u, v, cells) in enumerate(chains):
        if len(cells) == 2 and joined.merge(u, v):
            used.append(e)
    odd = np.zeros(n, dtype=bool)
    for e in used:
        u, v, _ = chains[e]
        odd[u] ^= True
        odd[v] ^= True
    targets = odd.copy()
    targets[node_id[s0]] ^= True
    tnodes = [int(i) for i in np.flatnonzero(targets)]
    if len(tnodes) > MAX_ODD:
        return None
    extra: list[int] = []
    if len(tnodes) > 1:
        w_rows, w_cols, w_vals = [], [], []
        best_edge: dict[tuple[int, int], int] = {}
        for e, (u, v, cells) in enumerate(chains):
            if u == v:
                continue
            key = (min(u, v), max(u, v))
            if key not in best_edge or len(cells) < len(chains[best_edge[key]][2]):
                best_edge[key] = e
        for (u, v), e in best_edge.items():
            w = float(len(chains[e][2]) - 1)
            w_rows += [u, v]
            w_cols += [v, u]
            w_vals += [w, w]
        graph = csr_matrix((w_vals, (w_rows, w_cols)), shape=(n, n))
        dist, pred = dijkstra(graph, indices=tnodes, return_predecessors=True)
        k = len(tnodes)
        sub = dist[:, tnodes]
        iu, ju = np.triu_indices(k, 1)
        order = np.lexsort((ju, iu, sub[iu, ju]))
        matched = np.zeros(k, dtype=bool)
        for p in order:
            i, j = int(iu[p]), int(ju[p])
            if matched[i] or matched[j]:
                continue
            matched[i] = matched[j] = True
            # the shortest path from tnodes[j] back to the source tnodes[i]
            x = tnodes[j]
            while x != tnodes[i]:
                y = int(pred[i, x])
                extra.append(best_edge[(min(x, y), max(x, y))])
                x = y
    # multigraph adjacency: (edge slot, neighbour, cells oriented away from the node)
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    slots = used + extra
    for s, e in enumerate(slots):
        u, v, _ = chains[e]
        adj[u].append((s, 0))
        adj[v].append((s, 1))
    done = [False] * len(slots)

    def oriented(s: int, side: int) -> list[int]:
        cells = chains[slots[s]][2]
        return cells if side == 0 else cells[::-1]

    # Hierholzer from the start, preferring the chain that keeps the heading
    stack: list[tuple[int, int]] = [(node_id[s0], -1)]  # (node, heading on arrival)
    arrived: list[tuple[int, int]] = []
    out: list[tuple[int, int]] = []
    while stack:
        node, heading = stack[-1]
        best = -1
        best_side = 0
        for s, side in adj[node]:
            if done[s]:
                continue
            if best < 0:
                best, best_side = s, side
            cells = oriented(s, side)
            if heading >= 0 and cells[1] - cells[0] == steps[heading]:
                best, best_side = s, side
                break
        if best < 0:
            stack.pop()
            if arrived:
                out.append(arrived.pop())
            continue
        done[best] = True
        cells = oriented(best, best_side)
        last = cells[-1] - cells[-2]
        stack.append((node_id[cells[-1]], steps.index(last)))
        arrived.append((best, best_side))
    path = [s0]
    for s, side in reversed(out):
        path.extend(oriented(s, side)[1:])
    seen: set[int] = set()
    last_new = 0
    for i, c in enumerate(path):
        if c not in seen:
            seen.add(c)
            last_new = i
    return [divmod(c, cols) for c in path[: last_new + 1]]  # type: ignore[misc]
