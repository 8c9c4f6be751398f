"""Fine-grid coverage walks of one territory: greedy nearest-uncovered walks.

These are the candidates of the ``expert`` preset's per-territory *path portfolio* next to the
STC + UF walk (:mod:`planners.paper.uf_compensation`): every candidate starts at the robot's start,
moves between 4-neighbours, stays inside the territory and visits every territory cell, so
the planner may keep whichever is fastest in turn-weighted time.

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
from collections.abc import Iterator

import numpy as np

from coverage_envs.grid_map import Cell

GREEDY_RULES = ("warnsdorff", "heading")


def greedy_walk(territory: np.ndarray, start: Cell, rule: str = "warnsdorff", priority: int = 0) -> list[Cell]:
    """A walk from ``start`` through every cell of the 4-connected ``territory`` (bool mask).

    Args:
        territory: ``(rows, cols)`` bool mask, 4-connected, containing ``start``.
        start: First cell of the walk.
        rule: ``"warnsdorff"`` or ``"heading"`` (see the module docstring).
        priority: Rotate the tie-break order up, left, down, right by this many places (0-3).

    Returns:
        The cells of the walk; it ends at the last newly covered cell.
    """
    if rule not in GREEDY_RULES:
        raise ValueError(f"unknown greedy rule {rule!r}; use one of {GREEDY_RULES}")
    rows, cols = territory.shape
    width = cols + 2
    padded = np.zeros((rows + 2, width), dtype=bool)
    padded[1:-1, 1:-1] = territory
    inside = padded.ravel().tolist()
    todo = list(inside)
    left = int(territory.sum())
    base = (-width, -1, width, 1)  # up, left, down, right (UF priority)
    offsets = base[priority % 4 :] + base[: priority % 4]
    pos = (start[0] + 1) * width + start[1] + 1
    if not inside[pos]:
        raise ValueError(f"start {start} is not in the territory")
    todo[pos] = False
    left -= 1
    walk = [pos]
    heading = -1
    warnsdorff = rule == "warnsdorff"
    while left:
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
        if best >= 0:
            pos += offsets[best]
            heading = best
            todo[pos] = False
            left -= 1
            walk.append(pos)
            continue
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
        leg = []
        node = goal
        while node != pos:
            leg.append(node)
            node = parent[node]
        leg.reverse()
        walk.extend(leg)
        last = leg[-2] if len(leg) > 1 else pos
        heading = offsets.index(goal - last)
        pos = goal
        todo[pos] = False
        left -= 1
    return [(cell // width - 1, cell % width - 1) for cell in walk]


def tree_walk(territory: np.ndarray, start: Cell) -> list[Cell]:
    """Depth-first tour of the breadth-first tree of ``territory`` from ``start``, deepest branch last.

    On a territory that is itself a tree (one-cell corridors) this is the shortest covering
    walk: every edge twice except those on the way to the farthest cell. Children are
    visited in order of subtree height (then in UF priority), and the walk ends at its last
    newly covered cell (:func:`planners.walks.shortcuts.shorten_returns` then cuts returns
    through covered cells short).
    """
    rows, cols = territory.shape
    width = cols + 2
    padded = np.zeros((rows + 2, width), dtype=bool)
    padded[1:-1, 1:-1] = territory
    inside = padded.ravel().tolist()
    offsets = (-width, -1, width, 1)
    root = (start[0] + 1) * width + start[1] + 1
    if not inside[root]:
        raise ValueError(f"start {start} is not in the territory")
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
    walk = walk[: last_new + 1]
    return [(cell // width - 1, cell % width - 1) for cell in walk]
