"""Potential-based reward shaping on the distance to work (``EnvConfig.work_shaping``, off by default).

With ``work_shaping = w > 0`` each robot's potential is ``Phi_i(s) = -w d_i(s)``, where ``d_i`` is
the BFS distance (4-connected moves over free cells, through the whole map, other robots ignored)
from robot ``i``'s cell to the nearest uncovered free cell it can reach, and 0 when it can reach
none (so ``Phi = 0`` once the map is covered). A step from ``s`` to ``s'`` adds

    F_i = gamma Phi_i(s') - Phi_i(s) = w (d_i(s) - gamma d_i(s'))

to robot ``i``'s reward (``gamma`` is ``work_shaping_gamma``, 1 by default; set it to the learner's
discount). With ``team_reward`` every robot gets the team's sum of the ``F_i``. A potential-based
term leaves the optimal policies unchanged (Ng, Harada and Russell 1999, "Policy invariance under
reward transformations"); it only tells the learner early that walking towards uncovered cells
pays. The published env (``work_shaping = 0``) is unchanged.

The distance of each robot is a BFS on bitsets from the robot's cell outwards that stops at the
first level touching an uncovered cell (usually one or two levels), so a step costs a few
microseconds per robot. The uncovered set is kept as a Python int, updated from the cells the
step covered.
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from coverage_envs.observation_features import as_bits


class ShapingCore(Protocol):
    """What the shaping reads of the engine (:class:`~coverage_envs.coverage_core.CoverageCore`)."""

    n_robots: int
    _wall: np.ndarray  # (Hp * Wp,) bool obstacle or outside (padded by the view radius)
    _covered: np.ndarray  # (Hp * Wp,) float32 covered
    _pos: np.ndarray  # (n,) padded flat positions
    _deltas: np.ndarray  # (5,) action -> flat offset


def distance_to_uncovered(open_bits: int, uncovered_bits: int, start: int, deltas: Sequence[int]) -> int:
    """BFS steps from flat cell ``start`` through ``open_bits`` to the nearest cell of
    ``uncovered_bits`` (0 if none is reachable or ``start`` itself is uncovered); bit ``i`` is cell
    ``i``; ``open_bits`` is 0 on the border, so ``cell + delta`` stays inside."""
    targets = uncovered_bits & open_bits
    reached = front = 1 << start
    level = 0
    while front and not front & targets:
        front = _neighbours(front, deltas) & open_bits & ~reached
        reached |= front
        level += 1
    return level if front else 0


def _neighbours(cells: int, deltas: Sequence[int]) -> int:
    """The bitset of the cells one ``delta`` away from a cell of ``cells``."""
    return functools.reduce(operator.or_, (cells << d if d > 0 else cells >> -d for d in deltas))


class WorkShaping:
    """The shaping term of one core (see the module docstring); :meth:`reset` after the core's."""

    def __init__(self, weight: float, gamma: float, team: bool) -> None:
        self.weight, self.gamma, self.team = weight, gamma, team
        self.distances: list[int] = []

    def reset(self, core: ShapingCore) -> None:
        self._open = as_bits(~core._wall)
        self._uncovered = as_bits(~core._wall & (core._covered == 0))
        self._deltas = [int(d) for d in core._deltas[1:]]
        self.distances = self._measure(core)

    def _measure(self, core: ShapingCore) -> list[int]:
        if not self._uncovered:
            return [0] * core.n_robots
        return [distance_to_uncovered(self._open, self._uncovered, p, self._deltas) for p in core._pos.tolist()]

    def terms(self, core: ShapingCore, newly_covered: Sequence[bool]) -> list[float]:
        """The robots' shaping terms ``F_i`` of the step just taken (the team's sum for each robot
        with ``team``); ``newly_covered`` says which robots covered their (new) cell."""
        positions = core._pos.tolist()
        for robot, newly in enumerate(newly_covered):
            if newly:
                self._uncovered &= ~(1 << positions[robot])
        before, after = self.distances, self._measure(core)
        self.distances = after
        w, gamma = self.weight, self.gamma
        terms = [w * (d - gamma * e) for d, e in zip(before, after)]
        if self.team:
            return [sum(terms)] * len(terms)
        return terms


__all__ = ["WorkShaping", "distance_to_uncovered"]
