"""Steps 1-3 and 5 of the paper's method: what DARP divides, its seeds and weights, and the
fine territories made from its division.

1. *Mega cells.* Mega cells (2 x 2, :mod:`planners.paper.mega_grid`) holding two or more
   starts are not divided (their cells are treated as small cells).
2. *Seeds.* A robot whose start lies in a free mega cell seeds DARP there. A robot starting in
   a small cell walks (breadth-first, through small cells only) to the nearest free mega cell
   that is nobody's seed; that chain of small cells is reserved for it. A robot with no such
   mega cell gets cells only in step 5.
3. *Cell weights.* Every small cell (and every cell of a mega-cell group without a seed) is
   attached to its geodesically nearest divided mega cell, whose weight grows by its cost
   (:data:`SMALL_CELL_COST` per small cell: in and out of a UF spike; :data:`LOOP_CELL_COST`
   per cell of an extra STC loop), so DARP balances the time of the walks, not only the mega
   cells.
5. *Territories.* The fine cells of each robot's mega cells, its chain and its start; every
   other reachable cell joins the territory that is cheapest to grow into
   (:func:`planners.paper.regions.grow_balanced`, which keeps territories connected).
   Territories are disjoint, 4-connected and contain their robot's start.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from coverage_envs.grid_map import FOUR_CONNECTED, Cell
from planners.paper.distances import NEIGHBOURS, distance_to_set
from planners.paper.mega_grid import MegaGrid, to_fine
from planners.paper.regions import grow, grow_balanced, repair, territories_valid

#: Approximate walk cost of a cell that is not on a main STC loop (in and out of a UF spike).
SMALL_CELL_COST = 2.0
#: Approximate walk cost of a cell of an extra STC loop.
LOOP_CELL_COST = 1.0


@dataclass(frozen=True)
class DivisionSetup:
    """What DARP divides (steps 1-3).

    Attributes:
        divided: Mega-cell mask DARP divides (components holding some seed).
        seeds: Per robot its DARP seed mega cell, ``None`` for a robot without one.
        chains: Per robot the small cells reserved for its way to its seed (may be empty).
        weights: Mega-cell weights (4 per divided mega cell plus the cost of attached cells).
        small: Fine mask of the reachable cells in no free mega cell.
        cell_weight: Fine per-cell factor of every cost and weight (``None``: 1 everywhere),
            e.g. less for covered cells when replanning (:mod:`planners.remaining`).
    """

    divided: np.ndarray
    seeds: list[Cell | None]
    chains: list[list[Cell]]
    weights: np.ndarray
    small: np.ndarray
    cell_weight: np.ndarray | None = None

    def cell_cost(self, shape: tuple[int, int]) -> np.ndarray:
        """Fine-grid walk cost per cell: :data:`LOOP_CELL_COST` in divided mega cells, else
        :data:`SMALL_CELL_COST` (times ``cell_weight`` when given)."""
        cost = np.where(to_fine(self.divided, shape), LOOP_CELL_COST, SMALL_CELL_COST)
        return cost if self.cell_weight is None else cost * self.cell_weight


def prepare_division(reachable: np.ndarray, starts: list[Cell], cell_weight: np.ndarray | None = None) -> DivisionSetup:
    """Steps 1-3: mega cells to divide, DARP seeds, reserved chains, cell weights (``cell_weight``:
    a fine per-cell factor of them, default 1)."""
    mega = MegaGrid.from_free(reachable)
    usable = mega.mega_free.copy()
    counts = np.zeros(mega.shape, dtype=np.int64)
    for r, c in starts:
        counts[r // 2, c // 2] += 1
    usable &= counts <= 1
    n = len(starts)
    seeds: list[Cell | None] = [None] * n
    for i, (r, c) in enumerate(starts):
        if usable[r // 2, c // 2]:
            seeds[i] = (r // 2, c // 2)
    fine_usable = to_fine(usable, reachable.shape) & reachable
    chains = _reserve_chains(reachable, fine_usable, starts, seeds)
    labels, _count = ndimage.label(usable, structure=FOUR_CONNECTED)
    seeded_ids = sorted({int(labels[s]) for s in seeds if s is not None})
    divided = np.isin(labels, seeded_ids) & usable if seeded_ids else np.zeros_like(usable)
    if cell_weight is None:
        weights = np.where(divided, 4.0, 0.0)
    else:  # each divided mega cell weighs the sum of its four fine cells' weights
        fine = np.zeros((2 * mega.shape[0], 2 * mega.shape[1]))
        fine[: reachable.shape[0], : reachable.shape[1]] = cell_weight
        summed = fine.reshape(mega.shape[0], 2, mega.shape[1], 2).sum(axis=(1, 3))
        weights = np.where(divided, LOOP_CELL_COST * summed, 0.0)
    fine_divided = to_fine(divided, reachable.shape) & reachable
    rest = reachable & ~fine_divided
    if rest.any() and fine_divided.any():
        _, source = distance_to_set(reachable, fine_divided)
        attached = rest & (source >= 0)
        cost = np.where(fine_usable, LOOP_CELL_COST, SMALL_CELL_COST)[attached]
        if cell_weight is not None:
            cost = cost * np.asarray(cell_weight, dtype=float)[attached]
        src_r, src_c = np.divmod(source[attached], reachable.shape[1])
        np.add.at(weights, (src_r // 2, src_c // 2), cost)
    return DivisionSetup(divided, seeds, chains, weights, mega.small_cells, cell_weight)


def _reserve_chains(
    reachable: np.ndarray, fine_usable: np.ndarray, starts: list[Cell], seeds: list[Cell | None]
) -> list[list[Cell]]:
    """Step 2 for robots without a seed: each in start order takes the nearest free mega cell
    nobody seeds (``seeds`` is updated) and reserves the chain of small cells on its way."""
    chains: list[list[Cell]] = [[] for _ in starts]
    reserved = np.full(reachable.shape, -1, dtype=np.int64)
    for i, s in enumerate(starts):
        reserved[s] = i
    taken = {s for s in seeds if s is not None}
    for i, s in enumerate(starts):
        if seeds[i] is not None:
            continue
        found = _walk_to_free_mega(reachable, fine_usable, reserved, taken, s, i)
        if found is not None:
            seed, chain = found
            seeds[i] = seed
            taken.add(seed)
            chains[i] = chain
            for cell in chain:
                reserved[cell] = i
    return chains


def _walk_to_free_mega(
    reachable: np.ndarray,
    fine_usable: np.ndarray,
    reserved: np.ndarray,
    taken: set[Cell],
    start: Cell,
    robot: int,
) -> tuple[Cell, list[Cell]] | None:
    """Breadth-first through unreserved small cells to the nearest mega cell nobody seeds."""
    rows, cols = reachable.shape
    parent: dict[Cell, Cell | None] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        for dr, dc in NEIGHBOURS:
            nb = (cell[0] + dr, cell[1] + dc)
            if not (0 <= nb[0] < rows and 0 <= nb[1] < cols) or not reachable[nb] or nb in parent:
                continue
            if fine_usable[nb]:
                mega_cell = (nb[0] // 2, nb[1] // 2)
                if mega_cell in taken:
                    continue
                chain: list[Cell] = []
                node: Cell | None = cell
                while node is not None:
                    chain.append(node)
                    node = parent[node]
                return mega_cell, chain[::-1]
            if reserved[nb] >= 0 and reserved[nb] != robot:
                continue
            parent[nb] = cell
            queue.append(nb)
    return None


def territories(
    mega_assignment: np.ndarray, setup: DivisionSetup, reachable: np.ndarray, starts: list[Cell]
) -> np.ndarray:
    """Step 5: fine territories, disjoint, connected, each containing its start."""
    labels = np.where(reachable, to_fine(mega_assignment, reachable.shape), -1).astype(np.int64)
    for i, chain in enumerate(setup.chains):
        for cell in chain:
            labels[cell] = i
    for i, s in enumerate(starts):
        labels[s] = i
    labels = grow_balanced(labels, reachable, setup.cell_cost(reachable.shape))
    labels = grow(labels, reachable)
    if not territories_valid(labels, starts):
        labels = repair(labels, reachable, starts)
    labels[~reachable] = -1
    return labels
