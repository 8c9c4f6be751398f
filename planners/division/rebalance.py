"""Time-based rebalancing of territories by moving cells between neighbouring robots.

After every robot has a walk, the slowest robot ``i`` hands a chunk of its territory to an
adjacent robot ``j`` (the fastest neighbours first). Two kinds of chunk are tried:

* ``"shift"``: the cells of ``i`` with the smallest ``d_j - d_i`` (``d_i`` = distance from
  ``i``'s start inside ``i``'s territory, ``d_j`` = distance from ``j``'s territory through
  both), i.e. a shifted geodesic Voronoi border, which does not cut ``i``'s territory at a
  corridor its start lies on;
* ``"border"``: grown breadth-first inside ``i``'s territory from the cells touching ``j``'s.

Neither takes ``i``'s start; the part of ``i``'s territory cut off from its start goes along,
and the move is dropped unless ``j``'s new territory is 4-connected. Only the two robots'
walks are recomputed; the move is kept when both new walks are faster than ``i``'s old one,
so the makespan never grows. Chunk sizes start at the number of cells worth half the time gap
and halve on failure. The number of walk evaluations is capped (``budget`` cells walked), so
the result is deterministic and the running time bounded.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence

import numpy as np
from scipy import ndimage

from coverage_envs.grid_map import FOUR_CONNECTED, Cell
from planners.paper.distances import NEIGHBOURS, set_distance
from planners.walks.portfolio import ScoredWalk

WalkFn = Callable[[np.ndarray, Cell, int], ScoredWalk]


def neighbours_of(labels: np.ndarray, robot: int) -> list[int]:
    """Robots whose territory touches ``robot``'s (4-adjacency), in index order."""
    mask = labels == robot
    touching = np.zeros_like(mask)
    touching[1:, :] |= mask[:-1, :]
    touching[:-1, :] |= mask[1:, :]
    touching[:, 1:] |= mask[:, :-1]
    touching[:, :-1] |= mask[:, 1:]
    found = np.unique(labels[touching & ~mask])
    return [int(j) for j in found if j >= 0]


def shift_chunk(territory: np.ndarray, other: np.ndarray, start: Cell, size: int) -> np.ndarray:
    """The ``size`` cells of ``territory`` (not ``start``) with the smallest ``d_other - d_start``."""
    d_own = set_distance(territory, _one(territory.shape, start))
    d_other = set_distance(territory | other, other)
    finite = territory & np.isfinite(d_own) & np.isfinite(d_other)
    score = np.full(territory.shape, np.inf)
    score[finite] = d_other[finite] - d_own[finite]
    score[start] = np.inf
    flat = score.ravel()
    count = min(size, int(np.isfinite(flat).sum()))
    chunk = np.zeros(territory.shape, dtype=bool)
    if count:
        order = np.argsort(flat, kind="stable")[:count]
        chunk.ravel()[order] = True
        # Keep the part connected to the other territory.
        parts, _ = ndimage.label(chunk | other, structure=FOUR_CONNECTED)
        ids = np.unique(parts[other])
        chunk &= np.isin(parts, ids[ids > 0])
    return chunk


def _one(shape: tuple[int, ...], cell: Cell) -> np.ndarray:
    mask = np.zeros(shape, dtype=bool)
    mask[cell] = True
    return mask


def border_chunk(territory: np.ndarray, other: np.ndarray, start: Cell, size: int) -> np.ndarray:
    """Up to ``size`` cells of ``territory`` nearest (breadth-first) to the cells of ``other``."""
    rows, cols = territory.shape
    touching = np.zeros_like(territory)
    touching[1:, :] |= other[:-1, :]
    touching[:-1, :] |= other[1:, :]
    touching[:, 1:] |= other[:, :-1]
    touching[:, :-1] |= other[:, 1:]
    seeds = np.argwhere(territory & touching)
    chunk = np.zeros_like(territory)
    seen = np.zeros_like(territory)
    queue: deque[Cell] = deque()
    for r, c in seeds:
        cell = (int(r), int(c))
        if cell != start:
            seen[cell] = True
            queue.append(cell)
    taken = 0
    while queue and taken < size:
        cell = queue.popleft()
        chunk[cell] = True
        taken += 1
        for dr, dc in NEIGHBOURS:
            nb = (cell[0] + dr, cell[1] + dc)
            if 0 <= nb[0] < rows and 0 <= nb[1] < cols and territory[nb] and not seen[nb] and nb != start:
                seen[nb] = True
                queue.append(nb)
    return chunk


def rebalance_territories(
    labels: np.ndarray,
    starts: Sequence[Cell],
    walks: list[ScoredWalk],
    walk_fn: WalkFn,
    *,
    budget: int,
    t_t: float = 1.5,
    tries: int = 3,
    capacities: Sequence[float] | np.ndarray | None = None,
) -> tuple[np.ndarray, list[ScoredWalk], int]:
    """Move cells from the slowest robot to its neighbours while that lowers the makespan.

    Args:
        labels: Territories (robot index per cell, ``-1`` elsewhere); each 4-connected and
            holding its robot's start.
        starts: The robots' starts.
        walks: Current walk of each robot over its territory.
        walk_fn: ``walk_fn(territory, start, robot)`` -> a walk of that territory.
        budget: Maximum number of territory cells walked by ``walk_fn`` calls in total.
        t_t: Time gaps up to this are not worth a move.
        tries: Chunk sizes tried per neighbour (halving).
        capacities: Relative shares: times are compared as ``time / capacity`` (default equal).

    Returns:
        ``(labels, walks, moves)``: the new territories, their walks and the number of moves kept.
    """
    labels = np.array(labels, copy=True)
    walks = list(walks)
    state = {"spent": 0}
    kept = 0
    version = [0] * len(walks)
    failed: set[tuple[int, int, int, int]] = set()
    caps = np.ones(len(walks)) if capacities is None else np.asarray(capacities, dtype=float)
    caps = caps / caps.mean()
    while state["spent"] < budget:
        times = np.array([w.time for w in walks]) / caps
        moved_any = False
        # The slowest robot first; when it cannot give anything away, level the others
        # (slowest first), which frees room next to it for the next round.
        for i in sorted(range(len(walks)), key=lambda k: (-times[k], k)):
            for j in sorted(neighbours_of(labels, i), key=lambda k: (times[k], k)):
                if times[i] - times[j] <= t_t:
                    break
                key = (i, j, version[i], version[j])
                if key in failed:
                    continue
                if _try_move(labels, starts, walks, walk_fn, i, j, tries, state, budget, caps):
                    version[i] += 1
                    version[j] += 1
                    kept += 1
                    moved_any = True
                    break
                failed.add(key)
                if state["spent"] >= budget:
                    break
            if moved_any or state["spent"] >= budget:
                break
        if not moved_any:
            break
    return labels, walks, kept


def _try_move(
    labels: np.ndarray,
    starts: Sequence[Cell],
    walks: list[ScoredWalk],
    walk_fn: WalkFn,
    i: int,
    j: int,
    tries: int,
    state: dict[str, int],
    budget: int,
    caps: np.ndarray,
) -> bool:
    """Move a chunk of ``i``'s territory to ``j`` if both new (scaled) times beat ``i``'s (in place)."""
    limit = walks[i].time / caps[i] - 1e-9
    own = labels == i
    theirs = labels == j
    per_cell = walks[i].time / max(int(own.sum()), 1)
    gap = walks[i].time - walks[j].time * caps[i] / caps[j]
    size = max(1, int(gap / 2 / max(per_cell, 1e-9)))
    box = padded_box(own | theirs)
    local_start = (starts[i][0] - box[0].start, starts[i][1] - box[1].start)
    seen: list[np.ndarray] = []
    for _ in range(tries):
        for make in (shift_chunk, border_chunk):
            chunk = np.zeros_like(own)
            chunk[box] = make(own[box], theirs[box], local_start, size)
            if not chunk.any():
                continue
            # i's part still connected to its start (inside the box, which holds all of i's cells).
            parts, _ = ndimage.label(own[box] & ~chunk[box], structure=FOUR_CONNECTED)
            new_i = np.zeros_like(own)
            new_i[box] = parts == parts[local_start]
            moved = own & ~new_i
            if any(np.array_equal(moved, other) for other in seen):
                continue
            seen.append(moved)
            new_j = theirs | moved
            _, pieces = ndimage.label(new_j[box], structure=FOUR_CONNECTED)
            if pieces != 1:
                continue
            state["spent"] += int(new_i.sum())
            walk_i = walk_fn(new_i, starts[i], i)
            if walk_i.time / caps[i] >= limit:
                continue
            state["spent"] += int(new_j.sum())
            walk_j = walk_fn(new_j, starts[j], j)
            if walk_j.time / caps[j] < limit:
                labels[moved] = j
                walks[i], walks[j] = walk_i, walk_j
                return True
        if size == 1 or state["spent"] >= budget:
            break
        size = max(1, size // 2)
    return False


def padded_box(mask: np.ndarray) -> tuple[slice, slice]:
    """Bounding box of ``mask`` grown by one cell (clipped to the map)."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return (
        slice(max(int(rows[0]) - 1, 0), int(rows[-1]) + 2),
        slice(max(int(cols[0]) - 1, 0), int(cols[-1]) + 2),
    )
