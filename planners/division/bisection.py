"""Recursive bisection: a division into near-rectangular territories for open maps.

DARP and load-balanced growth divide by distance to the starts, so on open maps they give
round or star-shaped territories, and a coverage walk of a round territory turns at the end
of every short lane. Sweeping walks are fastest on long straight lanes, so this division cuts
the map the way a k-d tree does: the robots are split into two groups by their order along the
rows (or the columns), and the cells into the two matching parts by the same order, with each
part's cell cost in proportion to its robots' capacities; both parts are cut again until each
holds one robot.

In row-major order the first ``c`` cells are whole rows plus the start of one more row, so a
cut is a straight line with at most one step (a *staircase* cut), which keeps the balance
exact. A cut never separates a robot from its part: it lies after the last start of the first
group and at or before the first start of the second (when the balanced position is outside
that range, the nearest end of the range is taken). Of the two axes and the possible group
sizes, the cut with the best balance is taken, halves preferred.

Each free component is divided among the robots that start in it. Obstacles can leave a part
in several pieces, so the division ends with
:func:`planners.paper.regions.repair`: each robot keeps the piece that holds its start and the other
pieces go to the geodesically nearest territory, so territories are 4-connected. The
planner's refinement then balances the walk times.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from coverage_envs.grid_map import FOUR_CONNECTED, Cell
from planners.paper.regions import repair

#: Score penalty per unit of ``|group size / robots - 1/2|``: prefer halving the robots when the
#: balance is nearly the same.
HALVES_PREFERENCE = 0.05


def _best_cut(
    cells: np.ndarray, where: np.ndarray, caps: np.ndarray, cost: np.ndarray, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The best staircase cut of ``cells`` (flat indices, row-major) between the robots whose
    starts are the flat indices ``where`` (capacities ``caps``): the two parts' cells and the
    positions of each group's robots in ``where``."""
    rows, cols = shape
    m = where.size
    best: tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
    for axis in (0, 1):
        # Order along rows (row-major) or along columns (column-major).
        key = cells if axis == 0 else (cells % cols) * rows + cells // cols
        order = np.argsort(key, kind="stable")
        ordered = cells[order]
        weight = np.cumsum(cost[ordered])
        total = float(weight[-1])
        start_key = where if axis == 0 else (where % cols) * rows + where // cols
        pos = np.searchsorted(key[order], start_key)
        robots = np.argsort(pos, kind="stable")
        pos = pos[robots]
        share = np.cumsum(caps[robots]) / caps.sum()
        for k in range(1, m):
            target = total * share[k - 1]
            # Part one is ordered[:c]: it must hold the start at pos[k - 1], not the one at pos[k].
            c = int(np.searchsorted(weight, target)) + 1
            if c > 1 and abs(weight[c - 2] - target) <= abs(weight[c - 1] - target):
                c -= 1
            c = min(max(c, int(pos[k - 1]) + 1), int(pos[k]))
            score = abs(float(weight[c - 1]) - target) / total + HALVES_PREFERENCE * abs(k / m - 0.5)
            if best is None or score < best[0] - 1e-12:
                best = (score, ordered[:c], ordered[c:], robots[:k], robots[k:])
    assert best is not None
    return best[1], best[2], best[3], best[4]


def bisection_division(
    reachable: np.ndarray,
    starts: Sequence[Cell],
    capacities: Sequence[float] | np.ndarray | None = None,
    cost: np.ndarray | None = None,
) -> np.ndarray:
    """Territories by recursive staircase bisection (see the module docstring).

    Args:
        reachable: ``(rows, cols)`` bool mask of the cells to divide; every start lies in it, and
            every component of it holds a start.
        starts: The robots' start cells (distinct).
        capacities: Relative share of each robot (default equal).
        cost: ``(rows, cols)`` cost of each cell (default 1).

    Returns:
        ``(rows, cols)`` int array: the robot of each cell of ``reachable`` (-1 elsewhere); every
        territory is 4-connected and holds its start.

    Raises:
        ValueError: for no starts, a start outside ``reachable``, or a component of
            ``reachable`` without a start.
    """
    reachable = np.asarray(reachable, dtype=bool)
    shape = reachable.shape
    n = len(starts)
    if n == 0:
        raise ValueError("bisection_division needs at least one start")
    for r, c in starts:
        if not (0 <= r < shape[0] and 0 <= c < shape[1]) or not reachable[r, c]:
            raise ValueError(f"start (row={r}, col={c}) is not one of the cells to divide")
    caps = np.ones(n) if capacities is None else np.asarray(capacities, dtype=float)
    flat_cost = np.ones(reachable.size) if cost is None else np.asarray(cost, dtype=float).ravel()
    where_all = np.array([r * shape[1] + c for r, c in starts], dtype=np.int64)
    labels = np.full(reachable.size, -1, dtype=np.int64)
    # Each free component is divided among the robots in it.
    components, _ = ndimage.label(reachable, structure=FOUR_CONNECTED)
    flat_components = components.ravel()
    robot_component = flat_components[where_all]
    orphans = np.setdiff1d(np.unique(flat_components[flat_components > 0]), robot_component)
    if orphans.size:
        r, c = divmod(int(np.flatnonzero(flat_components == orphans[0])[0]), shape[1])
        raise ValueError(f"the component of cell (row={r}, col={c}) holds no start: nobody can cover it")
    stack: list[tuple[np.ndarray, np.ndarray]] = [
        (np.flatnonzero(flat_components == k), np.flatnonzero(robot_component == k))
        for k in np.unique(robot_component).tolist()
    ]
    while stack:
        cells, robots = stack.pop()
        if robots.size == 1:
            labels[cells] = robots[0]
            continue
        first, second, group_a, group_b = _best_cut(cells, where_all[robots], caps[robots], flat_cost, shape)
        stack.append((np.sort(first), robots[group_a]))
        stack.append((np.sort(second), robots[group_b]))
    return repair(labels.reshape(shape), reachable, [(int(r), int(c)) for r, c in starts])
