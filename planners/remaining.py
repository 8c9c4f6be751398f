"""What is left of a coverage: the cells that must still be covered, and walks that cover only them.

A coverage in progress (:func:`planners.replan`) has *must-cover* cells (free, reachable by a
working robot, not covered yet) and covered cells, which may be crossed but need no visit.
:class:`Remaining` holds both; :meth:`Remaining.finish` turns a walk of a whole territory into
a walk of what is left of it: stretches through covered cells get faster legs
(:func:`planners.walks.shortcuts.shorten_returns` with ``covered``, by turn-weighted time),
the walk ends at its last newly covered must-cover cell, and its time counts the turn from the
robot's current heading onto the first move (the env's rule: a move after a heading costs
``t_t`` for a 90-degree change, two turns for a reversal).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from coverage_envs.actions import turn_quarters
from coverage_envs.grid_map import Cell
from coverage_envs.metrics import path_timing
from planners.walks.fine_walks import greedy_walk
from planners.walks.portfolio import ScoredWalk
from planners.walks.shortcuts import shorten_returns

#: Headings as the env counts them: 0 none, 1 up, 2 left, 3 down, 4 right.
HEADING_OF_STEP = {(-1, 0): 1, (0, -1): 2, (1, 0): 3, (0, 1): 4}
#: The greedy walks of what is left, by rule, and their kind.
GREEDY_KINDS = (("warnsdorff", "greedy-warnsdorff-left"), ("heading", "greedy-heading-left"))
LEFT_KINDS = frozenset(kind for _rule, kind in GREEDY_KINDS)
#: Division weight of a covered cell relative to a must-cover cell: it may have to be crossed.
COVERED_CELL_WEIGHT = 0.25


@dataclass(frozen=True)
class Remaining:
    """The state of a coverage in progress, for the robots still working.

    Attributes:
        covered: ``(rows, cols)`` bool: cells covered so far (need no visit).
        must: ``(rows, cols)`` bool: cells still to cover (reachable, not covered).
        headings: Per working robot its heading (0 none, 1 up, 2 left, 3 down, 4 right).
    """

    covered: np.ndarray
    must: np.ndarray
    headings: tuple[int, ...]

    def cell_weight(self, reachable: np.ndarray) -> np.ndarray:
        """Division weight per cell: 1 for a must-cover cell, :data:`COVERED_CELL_WEIGHT` for
        a covered reachable cell, 0 elsewhere."""
        return np.where(self.must, 1.0, np.where(reachable & self.covered, COVERED_CELL_WEIGHT, 0.0))

    def finish(
        self, walk: ScoredWalk, robot: int, territory: np.ndarray, *, return_to_start: bool, t_s: float, t_t: float
    ) -> ScoredWalk:
        """``walk`` (of ``territory``, from robot ``robot``'s cell) as a walk of what is left of it."""
        path = walk.path
        done = territory & self.covered
        done[path[0]] = False
        if done.any():
            path = shorten_returns(path, territory, turns=True, t_s=t_s, t_t=t_t, covered=self.covered)
        if not return_to_start:
            path = until_last_must(path, self.must)
        return timed_walk(path, self.headings[robot], walk.kind, t_s=t_s, t_t=t_t)

    def greedy(self, territory: np.ndarray, robot: int, start: Cell, *, t_s: float, t_t: float) -> ScoredWalk:
        """The faster of the two greedy walks (:func:`planners.walks.fine_walks.greedy_walk`)
        that seek only the must-cover cells of ``territory`` and cross covered ones."""
        heading = self.headings[robot]
        walks = [
            timed_walk(greedy_walk(territory, start, rule, covered=self.covered), heading, kind, t_s=t_s, t_t=t_t)
            for rule, kind in GREEDY_KINDS
        ]
        return min(walks, key=lambda w: w.time)


def timed_walk(path: list[Cell], heading: int, kind: str, *, t_s: float, t_t: float) -> ScoredWalk:
    """``path`` scored by turn-weighted time, with the turn from ``heading`` onto its first move."""
    timing = path_timing(path, t_s, t_t)
    extra = first_turns(path, heading)
    return ScoredWalk(path, timing.time + extra * (t_t - t_s), timing.moves, timing.turns + extra, kind)


def first_turns(path: Sequence[Cell], heading: int) -> int:
    """90-degree turns from ``heading`` (0 none) onto the first move of ``path`` (0, 1 or 2)."""
    if not heading:
        return 0
    for a, b in itertools.pairwise(path):
        if a != b:
            step = HEADING_OF_STEP[(b[0] - a[0], b[1] - a[1])]
            return int(turn_quarters(np.asarray(heading), np.asarray(step)))
    return 0


def until_last_must(path: list[Cell], must: np.ndarray) -> list[Cell]:
    """``path`` up to its last first visit of a must-cover cell (``[path[0]]`` if none)."""
    seen: set[Cell] = set()
    last = 0
    for k, cell in enumerate(path):
        if cell not in seen:
            seen.add(cell)
            if must[cell]:
                last = k
    return path[: last + 1]
