"""Cover tour: a minimum-turn path cover of the territory, its paths joined into one walk.

A walk that visits every cell once is a Hamiltonian path, and at each cell it either goes
straight on or turns. So the territory is first covered by vertex-disjoint paths (and cycles)
whose number of turns and of path ends is as small as possible, an integer program solved by
HiGHS (:func:`scipy.optimize.milp`): each cell takes one *configuration*, the pair of its
4-neighbours it is linked to (left-right or up-down: straight; up-left, up-right, down-left,
down-right: a turn), one neighbour (a path end) or none (a path of one cell); the links of
neighbouring cells must agree. The start is a path end. Cost: ``turn_weight`` per turn and
``end_weight`` per path end other than the start (an end means a way through covered cells
later). This is the cycle-cover view of minimum-turn coverage (Arkin, Bender, Demaine, Fekete,
Mitchell and Sethia, "Optimal covering tours with turn costs", SIAM J. Comput. 35, 2005;
Fekete and Krupke, "Covering tours and cycle covers with turn costs", ALENEX 2019).

The cycles are then merged into neighbouring paths or cycles where two of them run side by
side (two parallel links of one 2 x 2 block swapped for the two crossing ones, cheapest in
turns first), the cycles left are cut open, and the paths are ordered and joined by the tour
of :func:`planners.walks.segment_tour.piece_tour` (greedy-edge construction, 2-opt, Or-opt, joins
by shortest ways), starting with the start's path.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import DisjointSet
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from coverage_envs.grid_map import Cell
from coverage_envs.lower_bounds import visit_program
from planners.padded_grid import PaddedGrid
from planners.walks.segment_tour import piece_tour

#: Headings 0 up, 1 left, 2 down, 3 right; each configuration lists the headings it links to.
CONFIGURATIONS: tuple[tuple[int, ...], ...] = (
    (1, 3),
    (0, 2),
    (0, 1),
    (0, 3),
    (1, 2),
    (2, 3),
    (0,),
    (1,),
    (2,),
    (3,),
    (),
)
_TURNS = np.array([len(c) == 2 and (c[1] - c[0]) % 2 == 1 for c in CONFIGURATIONS], dtype=float)
_ENDS = np.array([2 - len(c) for c in CONFIGURATIONS], dtype=float)
#: Cost of a 90-degree turn (``t_t - t_s`` for the paper's times).
TURN_WEIGHT = 0.5
#: Cost of a path end other than the start.
END_WEIGHT = 2.0
#: Branch-and-bound nodes HiGHS may explore (a work bound, so the result is deterministic).
NODE_LIMIT = 200


def min_turn_cover(
    territory: np.ndarray,
    start: Cell,
    *,
    turn_weight: float = TURN_WEIGHT,
    end_weight: float = END_WEIGHT,
    node_limit: int = NODE_LIMIT,
) -> np.ndarray | None:
    """The links of a path cover of ``territory`` with the fewest turns and path ends.

    Args:
        territory: ``(rows, cols)`` bool mask.
        start: A cell of the territory; it is a path end (or a path of its own).
        turn_weight: Cost per turn.
        end_weight: Cost per path end other than ``start``.
        node_limit: Branch-and-bound node limit of the solver.

    Returns:
        ``(rows, cols, 4)`` bool array: for each cell, which of its four neighbours (up, left,
        down, right) it is linked to; ``None`` if the solver found no solution.
    """
    territory = np.asarray(territory, dtype=bool)
    rows, cols = territory.shape
    if not (0 <= start[0] < rows and 0 <= start[1] < cols) or not territory[start]:
        raise ValueError(f"start {start} is not in the territory")
    # The start is a path end: no configuration with two links there.
    program_cells = np.flatnonzero(territory.ravel())
    is_start = program_cells == start[0] * cols + start[1]
    allowed = np.ones((program_cells.size, len(CONFIGURATIONS)), dtype=bool)
    allowed[np.ix_(is_start, [len(c) == 2 for c in CONFIGURATIONS])] = False
    program = visit_program(territory, CONFIGURATIONS, allowed)
    vc, vk = program.var_cell, program.var_kind
    cost = turn_weight * _TURNS[vk] + end_weight * _ENDS[vk] - end_weight * is_start[vc]
    n = program.where.size
    matrix = program.matrix(program.n_rows)
    lower = np.zeros(program.n_rows)
    lower[:n] = 1.0
    result = milp(
        cost,
        constraints=LinearConstraint(matrix, lower, lower),
        integrality=np.ones(vc.size),
        bounds=Bounds(0, 1),
        options={"node_limit": node_limit, "disp": False},
    )
    if result.x is None:
        return None
    chosen = np.flatnonzero(result.x > 0.5)
    links = np.zeros((n, 4), dtype=bool)
    for k, config in enumerate(CONFIGURATIONS):
        pick = chosen[vk[chosen] == k]
        for heading in config:
            links[vc[pick], heading] = True
    out = np.zeros((rows + 2, cols + 2, 4), dtype=bool)
    out.reshape(-1, 4)[program.where] = links
    return out[1:-1, 1:-1]


def _bent(links: set[int], cell: int) -> bool:
    """Whether ``cell``, linked to the (flat index) neighbours ``links``, turns: two links at a
    right angle."""
    if len(links) != 2:
        return False
    a, b = links
    return (a - cell) != -(b - cell)


def cover_tour(
    territory: np.ndarray, start: Cell, *, budget: int = 200_000, turn_weight: float = TURN_WEIGHT
) -> list[Cell] | None:
    """A walk from ``start`` through every cell of the 4-connected ``territory`` (bool mask)
    along a minimum-turn path cover (see the module docstring), or ``None`` when the solver
    gives no cover. Turns cost ``turn_weight``; ``budget`` bounds the work of the path ordering."""
    territory = np.asarray(territory, dtype=bool)
    if int(territory.sum()) == 1:
        return [start]
    links = min_turn_cover(territory, start, turn_weight=turn_weight)
    if links is None:
        return None
    grid = PaddedGrid.of(territory)
    cover = _LinkedCover(grid, links)
    cover.merge_cycles()
    pieces = cover.pieces(grid.index(start))
    return grid.cells(piece_tour(grid.padded, pieces, budget=budget, turn_weight=turn_weight))


class _LinkedCover:
    """The cover's links as an adjacency of padded flat indices, its connected groups (merged
    by :meth:`merge_cycles`) and whether each group is a cycle."""

    def __init__(self, grid: PaddedGrid, links: np.ndarray) -> None:
        padded, offsets = grid.padded, grid.offsets()
        self.width = grid.width
        self.cells = np.flatnonzero(padded.ravel())
        plinks = np.pad(links, ((1, 1), (1, 1), (0, 0))).reshape(-1, 4)
        self.adj: dict[int, set[int]] = {
            int(c): {int(c) + offsets[h] for h in range(4) if plinks[c, h]} for c in self.cells
        }
        src, dst = [], []
        for c, nbs in self.adj.items():
            for b in nbs:
                src.append(c)
                dst.append(b)
        graph = csr_matrix((np.ones(len(src)), (src, dst)), shape=(padded.size, padded.size))
        _, self.label = connected_components(graph, directed=False)
        self.groups = DisjointSet(np.unique(self.label[self.cells]).tolist())
        self.cyclic: dict[int, bool] = {}
        for c in self.cells.tolist():
            root = int(self.label[c])
            self.cyclic[root] = self.cyclic.get(root, True) and len(self.adj[c]) == 2

    def swaps(self) -> list[tuple[int, int, int, int, int]]:
        """Every swap a-b, c-d -> a-c, b-d of two parallel links of a 2 x 2 block between two
        groups, with its change in turns, cheapest first."""
        adj, label, width = self.adj, self.label, self.width
        swaps: list[tuple[int, int, int, int, int]] = []
        for a in self.cells.tolist():
            for step, across in ((1, width), (width, 1)):
                b, c, d = a + step, a + across, a + step + across
                if b in adj[a] and c in adj and d in adj[c] and label[a] != label[c]:
                    # Each cell trades one link for another.
                    trade = {a: (b, c), b: (a, d), c: (d, a), d: (c, b)}
                    before = sum(_bent(adj[x], x) for x in trade)
                    after = sum(_bent((adj[x] - {old}) | {new}, x) for x, (old, new) in trade.items())
                    swaps.append((after - before, a, b, c, d))
        swaps.sort()
        return swaps

    def merge_cycles(self) -> None:
        """Merge cycles into their neighbours by :meth:`swaps` (never two paths)."""
        adj, label, groups, cyclic = self.adj, self.label, self.groups, self.cyclic
        for _, a, b, c, d in self.swaps():
            ra, rc = groups[int(label[a])], groups[int(label[c])]
            if ra == rc or b not in adj[a] or d not in adj[c]:
                continue
            if not (cyclic[ra] or cyclic[rc]):
                continue  # two paths would only trade halves
            adj[a].discard(b)
            adj[b].discard(a)
            adj[c].discard(d)
            adj[d].discard(c)
            adj[a].add(c)
            adj[c].add(a)
            adj[b].add(d)
            adj[d].add(b)
            both = cyclic[ra] and cyclic[rc]
            groups.merge(ra, rc)
            cyclic[groups[ra]] = both

    def pieces(self, s0: int) -> list[list[int]]:
        """Each merged group walked from an end (cycles cut open next to their first cell), the
        piece of the start ``s0`` first."""
        adj, label, groups = self.adj, self.label, self.groups
        members: dict[int, list[int]] = {}
        for c in self.cells.tolist():
            members.setdefault(groups[int(label[c])], []).append(c)
        pieces: list[list[int]] = []
        for root, group in members.items():
            if self.cyclic[root]:
                a = group[0]
                b = min(adj[a])
                adj[a].discard(b)
                adj[b].discard(a)
            first = s0 if s0 in adj and root == groups[int(label[s0])] else next(c for c in group if len(adj[c]) <= 1)
            piece = [first]
            previous, cell = -1, first
            while True:
                nxt = [x for x in adj[cell] if x != previous]
                if not nxt:
                    break
                previous, cell = cell, nxt[0]
                piece.append(cell)
            assert len(piece) == len(group), "a merged group is not one path"
            pieces.append(piece)
        pieces.sort(key=lambda p: p[0] != s0)
        return pieces
