"""UF (Up-First) compensation: one robot's full-coverage walk of its territory.

Huang, Li and Zhao, Section 3.2 and Table 2: while following its STC path the robot checks the
neighbouring cells in the priority order up, left, down, right; when one is an uncovered small
cell it branches out into it, keeps branching in that priority order until all four directions
are blocked, then returns, branching again into small cells met on the way back, and rejoins
the tree path. The result is the STC loop with "spikes".

Generalised here so that the walk covers every cell of any 4-connected territory:

* the territory's *loop units* are the 4-connected groups of mega cells lying wholly inside
  it; each gets its own spanning tree and STC cycle (:mod:`planners.paper.stc_path`);
* the robot starts with the unit holding its start (or, from a small-cell start, with the
  UF branching itself); whenever a branch steps into a cell of a unit not yet entered, the
  robot runs that unit's whole cycle (with its own spikes) and comes back to the branch;
* small cells reachable only through other small cells, corridors one cell wide and
  territories without any mega cell are thus all covered by the same depth-first branching.

All searches are iterative (an explicit stack); the walk ends at the last newly covered cell
unless asked to return to the start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from coverage_envs.grid_map import FOUR_CONNECTED, Cell
from coverage_envs.metrics import path_timing
from planners.kernels import jit
from planners.kernels.uf_walk import last_new_end, uf_walk_kernel
from planners.kernels.unit_cycles import KRUSKAL, OK, TURN_AWARE
from planners.padded_grid import PaddedGrid
from planners.paper.distances import NEIGHBOURS, astar
from planners.paper.mega_grid import full_mega_cells, partial_mega_cells
from planners.paper.spanning_tree import TREES, spanning_tree
from planners.paper.stc_path import circumnavigation


@dataclass(frozen=True)
class Walk:
    """A robot's coverage walk.

    Attributes:
        path: ``(row, col)`` cells from the start; consecutive cells are 4-neighbours.
        n_units: Number of loop units (mega-cell groups) covered by STC cycles.
    """

    path: list[Cell]
    n_units: int


def _cycle_turns(cycle: np.ndarray) -> int:
    """90-degree turns of a closed cycle (including the closing step)."""
    closed = np.vstack([cycle, cycle[:1], cycle[1:2]])
    delta = np.diff(closed, axis=0)
    return int(np.count_nonzero((delta[1:] != delta[:-1]).any(axis=1)))


def unit_cycle(
    unit: np.ndarray, entry: Cell, rng: np.random.Generator, tree: str, t_s: float, t_t: float
) -> np.ndarray:
    """STC cycle of one unit (mega mask) from fine cell ``entry``; turn-aware tries both axes."""
    if tree == "kruskal":
        return circumnavigation(unit, spanning_tree(unit, rng, mode="kruskal"), entry)
    from planners.paper.spanning_tree import is_tree_region

    best: tuple[float, np.ndarray] | None = None
    # A region whose graph is a tree has one spanning tree: one orientation is enough.
    for axis in (1,) if is_tree_region(unit) else (1, 0):
        cycle = circumnavigation(unit, spanning_tree(unit, rng, mode="turn-aware", axis=axis), entry)
        cost = len(cycle) * t_s + _cycle_turns(cycle) * (t_t - t_s)
        if best is None or cost < best[0]:
            best = (cost, cycle)
    assert best is not None
    return best[1]


@dataclass(frozen=True)
class LoopUnits:
    """The loop units of a territory: 4-connected groups of its mega cells (numbered from 1 in
    ``labels``, per mega cell), each unit's bounding box and the unit of each fine cell (-1: a
    small cell)."""

    labels: np.ndarray
    boxes: list
    fine: np.ndarray

    @classmethod
    def of(cls, territory: np.ndarray, partial: bool) -> LoopUnits:
        """The units of the full mega cells of ``territory`` (with ``partial`` also of those with
        three sub-cells in it)."""
        rows, cols = territory.shape
        mega = partial_mega_cells(territory) if partial else full_mega_cells(territory)
        labels, _ = ndimage.label(mega, structure=FOUR_CONNECTED)
        fine = np.repeat(np.repeat(labels, 2, axis=0), 2, axis=1)[:rows, :cols] - 1
        return cls(labels, ndimage.find_objects(labels), fine)

    def cycle(self, unit: int, entry: Cell, rng: np.random.Generator, tree: str, t_s: float, t_t: float) -> np.ndarray:
        """:func:`unit_cycle` of unit ``unit`` (0-based) on its bounding box, in map coordinates."""
        rs, cs = self.boxes[unit]
        mask = self.labels[rs, cs] == unit + 1
        offset = np.array([2 * rs.start, 2 * cs.start])
        local = (entry[0] - int(offset[0]), entry[1] - int(offset[1]))
        return unit_cycle(mask, local, rng, tree, t_s, t_t) + offset

    def draws(self, tree: str) -> int:
        """The numbers the units' cycles draw from the generator: per unit one per edge between
        its mega cells, twice with the turn-aware tree on a unit whose graph is not a tree
        (:func:`unit_cycle`, :func:`planners.paper.spanning_tree.spanning_tree`)."""
        labels = self.labels
        n = len(self.boxes) + 1
        right = (labels[:, :-1] == labels[:, 1:]) & (labels[:, :-1] > 0)
        down = (labels[:-1, :] == labels[1:, :]) & (labels[:-1, :] > 0)
        edges = np.bincount(labels[:, :-1][right], minlength=n) + np.bincount(labels[:-1, :][down], minlength=n)
        cells = np.bincount(labels.ravel(), minlength=n)
        twice = (edges[1:] != cells[1:] - 1) & (tree == "turn-aware")
        return int((np.where(twice, 2, 1) * edges[1:]).sum())


def repair_cycle(cycle: np.ndarray, territory: np.ndarray) -> np.ndarray:
    """An STC ``cycle`` with its cells outside ``territory`` left out and each gap bridged by a
    shortest way inside the territory (the closing gap too), so that consecutive cells are
    4-neighbours again. ``cycle[0]`` must lie in the territory.

    This is what lets a mega cell with a blocked sub-cell join a spanning tree (Full-STC,
    Gabriely and Rimon): around a convex corner the blocked cell costs one detour step
    through the mega cell's diagonal sub-cell instead of three UF spikes.
    """
    rows, cols = territory.shape
    keep = cycle[(cycle[:, 0] < rows) & (cycle[:, 1] < cols)]
    keep = keep[territory[keep[:, 0], keep[:, 1]]]
    if len(keep) == len(cycle) or len(keep) == 1:
        return keep
    nxt = np.roll(keep, -1, axis=0)
    jumps = np.flatnonzero(np.abs(nxt - keep).sum(axis=1) > 1)
    out: list[np.ndarray] = []
    last = 0
    for k in jumps.tolist():
        out.append(keep[last : k + 1])
        a = (int(keep[k, 0]), int(keep[k, 1]))
        b = (int(nxt[k, 0]), int(nxt[k, 1]))
        bridge = _shortest_way(territory, a, b)
        if bridge:
            out.append(np.array(bridge, dtype=keep.dtype))
        last = k + 1
    out.append(keep[last:])
    return np.concatenate(out)


def _shortest_way(territory: np.ndarray, a: Cell, b: Cell) -> list[Cell]:
    """Cells strictly between ``a`` and ``b`` on a shortest way inside ``territory``."""
    if abs(a[0] - b[0]) == 1 and abs(a[1] - b[1]) == 1:
        for mid in ((a[0], b[1]), (b[0], a[1])):
            if territory[mid]:
                return [mid]
    way = astar(~territory, a, b)
    assert way is not None, "the territory is not 4-connected"
    return way[1:-1]


def territory_walk(
    territory: np.ndarray,
    start: Cell,
    rng: np.random.Generator,
    *,
    tree: str = "kruskal",
    compensation: str | None = "uf",
    return_to_start: bool = False,
    t_s: float = 1.0,
    t_t: float = 1.5,
    partial: bool = False,
) -> Walk:
    """Plan one robot's walk over its territory.

    Args:
        territory: ``(rows, cols)`` boolean fine mask, 4-connected, containing ``start``.
        start: The robot's start cell.
        rng: Random generator (tree tie-breaking).
        tree: ``"kruskal"`` or ``"turn-aware"``.
        compensation: ``"uf"`` covers the whole territory; ``None`` is plain STC: only the
            unit holding the start (or the nearest one, reached by a shortest path) is covered.
        return_to_start: Keep the walk back to the start instead of cutting it after the last
            newly covered cell.
        t_s: Straight move time (used to pick the cheaper turn-aware tree).
        t_t: Turn-and-move time.
        partial: Mega cells with three sub-cells in the territory join the loop units too
            (their blocked sub-cell is bypassed, :func:`repair_cycle`).

    Returns:
        A :class:`Walk`.
    """
    territory = np.asarray(territory, dtype=bool)
    units = LoopUnits.of(territory, bool(partial and compensation))
    if compensation is None:
        return _plain_stc(territory, start, units, rng, tree, return_to_start, t_s, t_t)
    if jit.enabled() and tree in TREES:
        compiled = _compiled_walk(territory, start, units, rng, (tree, t_s, t_t, partial))
        if compiled is not None:
            flat, width, entered = compiled
            if not return_to_start:
                flat = flat[: last_new_end(flat, (territory.shape[0] + 2) * width)]
            rows, cols = np.divmod(flat, width)
            return Walk(path=list(zip((rows - 1).tolist(), (cols - 1).tolist())), n_units=entered)
    walk = _UpFirstWalk(territory, units, rng, tree, t_s, t_t, partial)
    path: list[Cell] = walk.grid.cells(walk.run(start))
    if not return_to_start:
        # The returns of spikes and cycles, and the revisits of repaired cycles, come off.
        path = end_at_last_new(path)
    return Walk(path=path, n_units=walk.entered)


def _compiled_walk(
    territory: np.ndarray,
    start: Cell,
    units: LoopUnits,
    rng: np.random.Generator,
    settings: tuple[str, float, float, bool],
) -> tuple[np.ndarray, int, int] | None:
    """The UF walk by the kernel (:func:`planners.kernels.uf_walk.uf_walk_kernel`), the same
    walk as :class:`_UpFirstWalk` (``settings``: tree, t_s, t_t, partial): ``(padded flat
    path, padded width, units entered)``; ``None`` (the generator untouched) where the Python
    path must decide: a start outside the territory, two tree weights tied exactly, a cycle
    that needs a bridge the territory does not have (the Python path raises then)."""
    tree, t_s, t_t, partial = settings
    grid = PaddedGrid.of(territory)
    if not (0 <= start[0] < grid.rows and 0 <= start[1] < grid.cols and territory[start]):
        return None
    draws = units.draws(tree)
    state = rng.bit_generator.state
    # A generator's doubles come in the same order however many are drawn at a time.
    noise = rng.random(draws)
    boxes = np.array([[rs.start, rs.stop, cs.start, cs.stop] for rs, cs in units.boxes], dtype=np.int64)
    status, flat, entered, read = uf_walk_kernel(
        grid.padded.ravel(),
        np.pad(units.fine, 1, constant_values=-1).ravel(),
        units.labels,
        boxes.reshape(-1, 4),
        grid.width,
        grid.index(start),
        noise,
        KRUSKAL if tree == "kruskal" else TURN_AWARE,
        float(t_s),
        float(t_t),
        bool(partial),
    )
    if status != OK or read != draws:
        # Fewer units entered than there are (cycles bridged through whole units): the draws
        # the walk read, and no more.
        rng.bit_generator.state = state
        if status != OK:
            return None
        rng.random(read)
    return flat, grid.width, int(entered)


class _UpFirstWalk:
    """The UF walk of one territory on flat indices of the territory padded by one cell (Python
    lists: no numpy scalar indexing per step). ``open_cells``: territory cells not claimed yet.
    The depth-first search keeps frames ``[kind, cell-or-cycle, position, return_to]``; kind 0 =
    a branch cell, 1 = a unit cycle (a list of flat indices)."""

    def __init__(
        self,
        territory: np.ndarray,
        units: LoopUnits,
        rng: np.random.Generator,
        tree: str,
        t_s: float,
        t_t: float,
        partial: bool,
    ) -> None:
        self.territory, self.units, self.rng = territory, units, rng
        self.tree, self.t_s, self.t_t, self.partial = tree, t_s, t_t, partial
        self.grid = PaddedGrid.of(territory)
        self.open_cells = self.grid.inside
        self.unit_of = np.pad(units.fine, 1, constant_values=-1).ravel().tolist()
        self.stack: list[list] = []
        self.entered = 0

    def enter(self, cell: int, return_to: int | None) -> None:
        """Claim ``cell``: a branch cell, or the whole cycle of the unit holding it."""
        unit = self.unit_of[cell]
        if unit < 0:
            self.open_cells[cell] = False
            self.stack.append([0, cell, 0, return_to])
            return
        r, c = divmod(cell, self.grid.width)
        cycle = self.units.cycle(unit, (r - 1, c - 1), self.rng, self.tree, self.t_s, self.t_t)
        if self.partial:
            cycle = repair_cycle(cycle, self.territory)
        flat = ((cycle[:, 0] + 1) * self.grid.width + cycle[:, 1] + 1).tolist()
        open_cells = self.open_cells
        for k in flat:
            open_cells[k] = False
        self.entered += 1
        self.stack.append([1, flat, 0, return_to])

    def run(self, start: Cell) -> list[int]:
        """The walk from ``start``: branch up-first into open cells, else follow the cycle, else return."""
        open_cells, offsets, stack = self.open_cells, self.grid.offsets(), self.stack
        flat_path: list[int] = [self.grid.index(start)]
        self.enter(flat_path[0], None)
        while stack:
            frame = stack[-1]
            cell = frame[1] if frame[0] == 0 else frame[1][frame[2]]
            branch = -1
            for off in offsets:
                if open_cells[cell + off]:
                    branch = cell + off
                    break
            if branch >= 0:
                flat_path.append(branch)
                self.enter(branch, cell)
                continue
            if frame[0] == 1:
                cycle = frame[1]
                frame[2] += 1
                if frame[2] < len(cycle):
                    flat_path.append(cycle[frame[2]])
                    continue
                if len(cycle) > 1:
                    flat_path.append(cycle[0])
            stack.pop()
            if frame[3] is not None:
                flat_path.append(frame[3])
        return flat_path


def end_at_last_new(path: list[Cell]) -> list[Cell]:
    """``path`` up to its last newly covered cell (a tail through covered cells only costs)."""
    seen: set[Cell] = set()
    last = 0
    for k, cell in enumerate(path):
        if cell not in seen:
            seen.add(cell)
            last = k
    return path[: last + 1]


def _plain_stc(
    territory: np.ndarray,
    start: Cell,
    units: LoopUnits,
    rng: np.random.Generator,
    tree: str,
    return_to_start: bool,
    t_s: float,
    t_t: float,
) -> Walk:
    """Plain STC: the cycle of the start's unit (from a small-cell start, of the nearest unit)."""
    from collections import deque

    rows, cols = territory.shape
    fine_units = units.fine
    lead: list[Cell] = [start]
    if fine_units[start] < 0:
        parent: dict[Cell, Cell | None] = {start: None}
        queue = deque([start])
        goal = None
        while queue:
            cell = queue.popleft()
            if fine_units[cell] >= 0:
                goal = cell
                break
            for dr, dc in NEIGHBOURS:
                nb = (cell[0] + dr, cell[1] + dc)
                if 0 <= nb[0] < rows and 0 <= nb[1] < cols and territory[nb] and nb not in parent:
                    parent[nb] = cell
                    queue.append(nb)
        if goal is None:
            return Walk(path=[start], n_units=0)
        lead = []
        node: Cell | None = goal
        while node is not None:
            lead.append(node)
            node = parent[node]
        lead.reverse()
    entry = lead[-1]
    cycle = units.cycle(int(fine_units[entry]), entry, rng, tree, t_s, t_t)
    path = lead[:-1] + [(int(r), int(c)) for r, c in cycle]
    if return_to_start:
        path = [*path, entry, *lead[-2::-1]]
    return Walk(path=path, n_units=1)


def walk_time(path: list[Cell], t_s: float, t_t: float) -> float:
    """Turn-weighted time of a walk (the shared metric)."""
    return path_timing(path, t_s, t_t).time
