"""The sweeping team walker: balanced regions, and steps that keep straight and leave no holes.

:class:`GreedySweepPolicy` is :class:`~baselines.greedy_team.GreedyTeamPolicy` (greedy's wait
and unstick rules, turn-weighted routes to the nearest unclaimed uncovered cell of the robot's
region) with three changes, each a keyword so that its share can be measured:

- **Balanced regions** (``balance``): the regions are the additively weighted turn-weighted
  Voronoi partition of :func:`coverage_envs.work_regions.balanced_owner`, whose offsets split
  the uncovered cells about evenly between the robots, recomputed every step from the robots'
  cells and headings and the covered set. The ``region_distance`` observation channel shows a
  robot the BFS distance to the uncovered cells of its own region, so a student sees what the
  teacher routes to.
- **Own-region steps** (``own_adjacent``): the step onto an adjacent uncovered cell only takes
  cells of the robot's own region (a robot does not nibble at a teammate's work and leave a
  hole in it); a robot with no such neighbour routes.
- **Sweep scoring of that step**: among the adjacent uncovered cells of its region a robot takes
  the one of least ``hole_weight * open + turn + strand_weight * stranded + hand rank``: ``open``
  is the number of the cell's uncovered, unclaimed neighbours (fewest first: Warnsdorff's rule,
  so the robot follows covered and obstacle edges and does not leave cells behind it), ``turn``
  the extra time of the turn (``t_t - t_s`` a quarter turn, twice that a reversal; 0 straight
  on), ``stranded`` the uncovered neighbours of the robot's cell that the step would leave with
  no uncovered neighbour (holes to come back to), and the hand rank 0, 1, 2 for turning to the
  ``hand`` side, straight on and turning to the other side (``hand=-1``: right first, which keeps
  a robot on one lane of a two-wide corridor until its end, as a spanning-tree walk does; 0: off).
  Ties go to the current heading, then up, left, down, right.
- **Hand rule in corridors only** (``hand_obstacles``, off by default): the hand rank counts only
  where the 5 x 5 block around the robot holds at least ``hand_obstacles`` obstacle cells (cells
  outside the map do not count), a local test of being in a corridor that the robot's window
  shows; elsewhere the step is scored without it. The hand rule buys the most in corridor mazes
  and costs a little in open maps (``research/findings/learning-16.md``).

Every input of these rules is in the robot's observation with the ``work_distance``,
``teammates``, ``region_distance`` channels: the map and covered set in the window, the
teammates' cells and headings, the distance to its region's work.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import ndimage

from baselines.greedy_team import GreedyTeamPolicy
from baselines.policy import EnvView
from coverage_envs.actions import ACTION_DELTAS
from coverage_envs.work_regions import TravelTimeCache, owner_from_times

#: Neighbour offsets (row, col) of the four moves, in action order 1..4.
_STEPS = [(int(ACTION_DELTAS[a, 0]), int(ACTION_DELTAS[a, 1])) for a in (1, 2, 3, 4)]

#: Side of the block around a robot whose obstacle cells ``hand_obstacles`` counts.
HAND_BLOCK = 5

#: ``hand_obstacles`` of :class:`GreedyCorridorPolicy`, chosen on ``validation-16``
#: (``research/findings/learning-16.md``): 7 of the 25 cells. On training maps of the 16 x 16 families,
#: 93 % of the free cells of the corridor mazes have that many, 32 % of the rooms', 7 % of the
#: rectangles' and under 1 % of the single-cell obstacles'.
CORRIDOR_OBSTACLES = 7


def nearby_obstacles(free: np.ndarray) -> np.ndarray:
    """Per cell, the obstacle cells of the ``HAND_BLOCK x HAND_BLOCK`` block centred on it
    (cells outside the map do not count)."""
    kernel = np.ones((HAND_BLOCK, HAND_BLOCK), dtype=np.int64)
    return ndimage.convolve((~free).astype(np.int64), kernel, mode="constant", cval=0)


class GreedySweepPolicy(GreedyTeamPolicy):
    """Team walker with balanced regions and hole-avoiding, turn-aware steps (module docstring).

    Args:
        balance: Balanced regions (else greedy-team's plain turn-weighted Voronoi regions).
        own_adjacent: Adjacent steps only onto cells of the robot's own region.
        hole_weight: Weight of the uncovered-neighbour count of the cell stepped onto.
        strand_weight: Weight of the cells the step would strand.
        hand: -1 right first, 1 left first, 0 no hand rule.
        hand_obstacles: Apply the hand rule only where the 5 x 5 block around the robot holds
            at least this many obstacle cells (0: everywhere).
    """

    name = "greedy-sweep"

    def __init__(
        self,
        balance: bool = True,
        own_adjacent: bool = True,
        hole_weight: float = 0.25,
        strand_weight: float = 0.0,
        hand: int = -1,
        hand_obstacles: int = 0,
    ) -> None:
        super().__init__()
        if hand not in (-1, 0, 1):
            raise ValueError(f"hand must be -1, 0 or 1, got {hand!r}")
        self.balance = balance
        self.own_adjacent = own_adjacent
        self.hole_weight = float(hole_weight)
        self.strand_weight = float(strand_weight)
        if not 0 <= hand_obstacles <= HAND_BLOCK**2:
            raise ValueError(f"hand_obstacles must be 0..{HAND_BLOCK**2}, got {hand_obstacles!r}")
        self.hand = hand
        self.hand_obstacles = int(hand_obstacles)

    def on_reset(self, view: EnvView) -> None:
        self._t_turn = view.t_t - view.t_s
        super().on_reset(view)

    def _use_map(self, view: EnvView, free: np.ndarray, reachable: np.ndarray) -> None:
        """As :meth:`GreedyTeamPolicy._use_map`, with the obstacle counts of the hand rule and the
        balanced regions' travel times on the ``free`` cells."""
        super()._use_map(view, free, reachable)
        self._nearby_obstacles = nearby_obstacles(free)
        self._travel_times = TravelTimeCache(self._states)

    def robot_actions(self, view: EnvView) -> np.ndarray:
        """As :meth:`GreedyTeamPolicy.robot_actions`, with balanced regions when ``balance``."""
        if not self.balance:
            return super().robot_actions(view)
        self._read_env(view)
        positions = view.positions
        cells = positions[:, 0] * view.grid_map.cols + positions[:, 1]
        headings = np.asarray(view.env.core.headings, dtype=np.int64)
        uncovered = (self._reachable & ~view.covered).ravel()[self._cell_of]
        self._owner = owner_from_times(self._travel_times(self._node_of[cells], headings), uncovered)
        self._cells_now = cells
        return super(GreedyTeamPolicy, self).robot_actions(view)

    def _adjacent_step(
        self,
        robot: int,
        r: int,
        c: int,
        cols: int,
        mask: np.ndarray,
        uncovered: np.ndarray,
        claimed: set[int],
        occupied: set[int],
    ) -> int:
        """The best-scored step onto an adjacent uncovered cell (see the module docstring), 0
        when there is none; claims the cell and drops the route."""
        rows = uncovered.shape[0]

        def open_cell(rr: int, cc: int) -> bool:
            return 0 <= rr < rows and 0 <= cc < cols and bool(uncovered[rr, cc]) and rr * cols + cc not in claimed

        heading = int(self._heading[robot])
        in_corridor = self._nearby_obstacles[r, c] >= self.hand_obstacles
        if self.hand and heading and in_corridor:
            first, last = (heading % 4 + 1, (heading - 2) % 4 + 1)[:: self.hand]
            hand_rank = {first: 0, heading: 1, last: 2}
        else:
            hand_rank = {}
        best, best_key = 0, (np.inf, 0, 0)
        for a, (dr, dc) in enumerate(_STEPS, start=1):
            nr, nc = r + dr, c + dc
            if not (mask[a] and open_cell(nr, nc)) or nr * cols + nc in occupied:
                continue
            if self.own_adjacent and self._owner[self._node_of[nr * cols + nc]] != robot:
                continue
            n_open = sum(open_cell(nr + er, nc + ec) for er, ec in _STEPS)
            quarters = 0 if not heading or a == heading else (2 if abs(a - heading) == 2 else 1)
            score = self.hole_weight * n_open + quarters * self._t_turn + hand_rank.get(a, 3 if hand_rank else 0)
            if self.strand_weight:
                score += self.strand_weight * self._stranded(r, c, nr, nc, open_cell)
            key = (score, 0 if a == heading else 1, a)
            if key < best_key:
                best, best_key = a, key
        if best:
            flat = (r + _STEPS[best - 1][0]) * cols + c + _STEPS[best - 1][1]
            claimed.add(flat)
            occupied.add(flat)
            self._route[robot] = []
        return best

    @staticmethod
    def _stranded(r: int, c: int, nr: int, nc: int, open_cell) -> int:  # type: ignore[no-untyped-def]
        """Open neighbours of ``(r, c)`` other than ``(nr, nc)`` left with no open neighbour
        once both ``(r, c)`` and ``(nr, nc)`` are covered."""
        count = 0
        for dr, dc in _STEPS:
            mr, mc = r + dr, c + dc
            if (mr, mc) == (nr, nc) or not open_cell(mr, mc):
                continue
            if not any(
                open_cell(mr + er, mc + ec) and (mr + er, mc + ec) not in ((r, c), (nr, nc)) for er, ec in _STEPS
            ):
                count += 1
        return count


class GreedyCorridorPolicy(GreedySweepPolicy):
    """``greedy-corridor``: greedy-sweep with the hand rule only in corridors
    (``hand_obstacles=CORRIDOR_OBSTACLES``)."""

    name = "greedy-corridor"

    def __init__(self, **options: Any) -> None:
        super().__init__(**{"hand_obstacles": CORRIDOR_OBSTACLES, **options})
