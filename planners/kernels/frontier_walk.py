"""The skeleton of the greedy walks (:func:`planners.walks.fine_walks.frontier_walk`), compiled.

From the start, step onto the adjacent uncovered cell the rule's step picks while there is one,
else walk the rule's transit to an uncovered cell, until every cell is covered. The rules:
:data:`WARNSDORFF` and :data:`HEADING` (:mod:`planners.kernels.greedy_walk`), :data:`LOOKAHEAD`
(:mod:`planners.kernels.lookahead_walk`). The heading on arrival after a transit is the move
into its last cell.
"""

from __future__ import annotations

import numpy as np

from planners.kernels.buffers import room
from planners.kernels.greedy_walk import greedy_step, nearest_uncovered
from planners.kernels.jit import kernel
from planners.kernels.lookahead_walk import lookahead_step, lookahead_transit
from planners.kernels.steps import append_leg, walk_start

WARNSDORFF, HEADING, LOOKAHEAD = 0, 1, 2


@kernel
def frontier_walk_kernel(
    inside: np.ndarray,
    todo: np.ndarray,
    start: int,
    offsets: np.ndarray,
    width: int,
    rule: int,
    weights: np.ndarray,
    slack: int,
) -> np.ndarray:
    """The walk's flat padded indices from ``start`` until no cell of ``todo`` (uint8, changed in
    place) is left; ``inside`` (uint8) is the padded territory; ``weights`` and ``slack`` are the
    lookahead rule's (turn, degree, orphan, target degree). Raises ``ValueError`` on a territory
    that is not 4-connected."""
    walk, left = walk_start(todo, start)
    pos = start
    used = 1
    heading = -1
    parent = np.empty(inside.size, dtype=np.int64)
    search = np.empty((inside.size if rule == LOOKAHEAD else 1, 3), dtype=np.int64)
    stamp = np.zeros(inside.size, dtype=np.int64)
    queue = np.empty(inside.size, dtype=np.int64)
    tick = 0
    while left:
        if rule == LOOKAHEAD:
            best = lookahead_step(todo, pos, heading, offsets, width, weights)
        else:
            best = greedy_step(todo, pos, heading, offsets, width, rule == WARNSDORFF)
        if best >= 0:
            pos += offsets[best]
            heading = best
            walk = room(walk, used, 1)
            walk[used] = pos
            used += 1
        else:
            tick += 1
            if rule == LOOKAHEAD:
                goal = lookahead_transit(
                    inside, todo, pos, heading, offsets, width, weights, slack, parent, search, stamp, tick, queue
                )
            else:
                goal = nearest_uncovered(inside, todo, pos, offsets, parent, stamp, tick, queue)
            if goal < 0:
                raise ValueError("the territory is not 4-connected")
            walk, used = append_leg(walk, used, parent, pos, goal)
            for k in range(4):
                if offsets[k] == goal - parent[goal]:
                    heading = k
            pos = goal
        todo[pos] = 0
        left -= 1
    return walk[:used]
