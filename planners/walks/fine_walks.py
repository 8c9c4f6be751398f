"""Fine-grid coverage walks of one territory: greedy nearest-uncovered walks and the tree walk.

Candidates of the ``expert`` preset's path portfolio (:mod:`planners.walks.portfolio`, which
states the rules every candidate keeps). :func:`frontier_walk` is the skeleton of the greedy
walks here and of :func:`planners.walks.walk_search.lookahead_walk`: a greedy step by a score,
else a transit to an uncovered cell.

* :func:`greedy_walk` steps onto an adjacent uncovered cell while there is one, choosing by
  a rule (``"warnsdorff"``: fewest uncovered neighbours first, so dead ends and one-cell
  pockets are taken when passing instead of needing a return trip later, then keeping the
  heading, then the UF priority up, left, down, right; ``"heading"``: heading first, then the
  fewest uncovered neighbours). With no uncovered neighbour it walks a shortest path inside
  the territory (through covered cells) to the nearest uncovered cell (breadth-first search,
  ties in UF priority order). The same idea as the greedy frontier baseline, but with no other
  robots inside the territory.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator

import numpy as np

from coverage_envs.grid_map import Cell
from planners.kernels import jit
from planners.kernels.frontier_walk import HEADING, WARNSDORFF, frontier_walk_kernel
from planners.padded_grid import PaddedGrid

GREEDY_RULES = ("warnsdorff", "heading")


#: ``choose(pos, heading, todo)``: the index (into the offsets) of the uncovered neighbour of
#: ``pos`` to step onto when arriving with ``heading``, or -1 when there is none.
ChooseStep = Callable[[int, int, list[bool]], int]
#: ``transit(pos, heading, todo)``: the cells after ``pos`` up to an uncovered cell, and the
#: heading on arrival there.
Transit = Callable[[int, int, list[bool]], tuple[list[int], int]]


def frontier_walk(
    grid: PaddedGrid,
    start: Cell,
    offsets: tuple[int, int, int, int],
    choose: ChooseStep,
    transit: Transit,
    todo: list[bool] | None = None,
) -> list[Cell]:
    """The skeleton of the greedy walks: from ``start``, step onto the adjacent uncovered cell
    ``choose`` picks while there is one, else ``transit`` to an uncovered cell, until every
    territory cell is covered. Headings index ``offsets``. Ends at the last newly covered cell.
    ``todo`` (default every territory cell, as ``grid.inside``): the cells still to cover."""
    todo = grid.inside if todo is None else todo
    left = todo.count(True)
    pos = grid.start_index(start)
    left -= todo[pos]  # the start may be covered already
    todo[pos] = False
    walk = [pos]
    heading = -1
    while left:
        best = choose(pos, heading, todo)
        if best >= 0:
            pos += offsets[best]
            heading = best
            walk.append(pos)
        else:
            leg, heading = transit(pos, heading, todo)
            walk.extend(leg)
            pos = leg[-1]
        todo[pos] = False
        left -= 1
    return grid.cells(walk)


def greedy_walk(
    territory: np.ndarray, start: Cell, rule: str = "warnsdorff", priority: int = 0, covered: np.ndarray | None = None
) -> list[Cell]:
    """A walk from ``start`` through every cell of the 4-connected ``territory`` (bool mask).

    Args:
        territory: ``(rows, cols)`` bool mask, 4-connected, containing ``start``.
        start: First cell of the walk.
        rule: ``"warnsdorff"`` or ``"heading"`` (see the module docstring).
        priority: Rotate the tie-break order up, left, down, right by this many places (0-3).
        covered: ``(rows, cols)`` bool: cells covered before the walk (crossed, never sought;
            :func:`planners.replan`); default none.

    Returns:
        The cells of the walk; it ends at the last newly covered cell.
    """
    if rule not in GREEDY_RULES:
        raise ValueError(f"unknown greedy rule {rule!r}; use one of {GREEDY_RULES}")
    grid = PaddedGrid.of(territory)
    width = grid.width
    offsets = grid.offsets(priority)
    warnsdorff = rule == "warnsdorff"
    if jit.enabled():
        todo_mask = grid.padded if covered is None else np.pad(np.asarray(territory, dtype=bool) & ~covered, 1)
        start_index = grid.start_index(start)
        flat = frontier_walk_kernel(
            grid.padded.view(np.uint8).ravel(),
            todo_mask.astype(np.uint8).ravel(),
            start_index,
            np.array(offsets, dtype=np.int64),
            width,
            WARNSDORFF if warnsdorff else HEADING,
            np.zeros(4),
            0,
        )
        return flat_cells(grid, flat)
    inside = grid.inside

    def choose(pos: int, heading: int, todo: list[bool]) -> int:
        best = -1
        best_key = (9, 9, 9)
        for k, off in enumerate(offsets):
            nb = pos + off
            if not todo[nb]:
                continue
            degree = todo[nb - width] + todo[nb - 1] + todo[nb + width] + todo[nb + 1]
            turn = 0 if k == heading or heading < 0 else 1
            key = (degree, turn, k) if warnsdorff else (turn, degree, k)
            if key < best_key:
                best_key = key
                best = k
        return best

    def transit(pos: int, heading: int, todo: list[bool]) -> tuple[list[int], int]:
        # Nearest uncovered cell by breadth-first search through the territory.
        parent = {pos: -1}
        queue = deque([pos])
        goal = -1
        while queue and goal < 0:
            cell = queue.popleft()
            for off in offsets:
                nb = cell + off
                if inside[nb] and nb not in parent:
                    parent[nb] = cell
                    if todo[nb]:
                        goal = nb
                        break
                    queue.append(nb)
        if goal < 0:
            raise ValueError("the territory is not 4-connected")
        leg = search_leg(parent, pos, goal)
        last = leg[-2] if len(leg) > 1 else pos
        return leg, offsets.index(goal - last)

    todo = None if covered is None else PaddedGrid.of(np.asarray(territory, dtype=bool) & ~covered).inside
    return frontier_walk(grid, start, offsets, choose, transit, todo)


def flat_cells(grid: PaddedGrid, flat: np.ndarray) -> list[Cell]:
    """The ``(row, col)`` cells of the flat padded indices ``flat`` (an int array)."""
    rows, cols = np.divmod(flat, grid.width)
    return list(zip((rows - 1).tolist(), (cols - 1).tolist()))


def search_leg(parent: dict[int, int], pos: int, goal: int) -> list[int]:
    """The cells after ``pos`` up to ``goal`` along the search tree ``parent``."""
    leg = []
    node = goal
    while node != pos:
        leg.append(node)
        node = parent[node]
    leg.reverse()
    return leg


def tree_walk(territory: np.ndarray, start: Cell) -> list[Cell]:
    """Depth-first tour of the breadth-first tree of ``territory`` from ``start``, deepest branch last.

    On a territory that is itself a tree (one-cell corridors) this is the shortest covering
    walk: every edge twice except those on the way to the farthest cell. Children are
    visited in order of subtree height (then in UF priority), and the walk ends at its last
    newly covered cell (:func:`planners.walks.shortcuts.shorten_returns` then cuts returns
    through covered cells short).
    """
    grid = PaddedGrid.of(territory)
    inside = grid.inside
    offsets = grid.offsets()
    root = grid.start_index(start)
    parent = {root: -1}
    order = [root]
    k = 0
    while k < len(order):
        cell = order[k]
        k += 1
        for off in offsets:
            nb = cell + off
            if inside[nb] and nb not in parent:
                parent[nb] = cell
                order.append(nb)
    height = dict.fromkeys(order, 0)
    children: dict[int, list[int]] = {cell: [] for cell in order}
    for cell in reversed(order[1:]):
        up = parent[cell]
        children[up].append(cell)
        height[up] = max(height[up], height[cell] + 1)

    def ordered(cell: int) -> Iterator[int]:
        return iter(sorted(children[cell], key=lambda c: (height[c], offsets.index(c - cell))))

    walk = [root]
    stack = [(root, ordered(root))]
    last_new = 0
    while stack:
        cell, pending = stack[-1]
        child = next(pending, None)
        if child is None:
            stack.pop()
            if stack:
                walk.append(stack[-1][0])
            continue
        walk.append(child)
        last_new = len(walk) - 1
        stack.append((child, ordered(child)))
    return grid.cells(walk[: last_new + 1])
