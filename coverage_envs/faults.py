"""Robot faults (the ``breakdowns`` and ``slip`` keywords of :class:`~coverage_envs.EnvConfig`).

:class:`FaultState` holds one episode's faults for :class:`~coverage_envs.coverage_core.CoverageCore`:

* **Breakdowns.** ``breakdowns`` is a list of ``(robot_index, step)`` (the robot breaks once
  ``step`` steps have been taken: ``0`` is broken from the start) or a probability ``p``: after
  every step each working robot breaks with probability ``p``. A broken robot stays where it is
  for the rest of the episode, its actions are ignored (read as stay) and cost no time, and its
  cell stays an obstacle to the others.
* **Slips.** With probability ``slip`` a working robot's move does not happen: it stays, the
  step costs ``t_s`` (a wait) and its heading is unchanged. A slip is not a blocked move.
* **Coverable cells.** The free cells reachable from a working robot through free cells not
  held by broken robots; the episode terminates when all of them are covered.

Every draw comes from the generator given to :meth:`FaultState.reset` (the env's
``np_random``): one ``random(n)`` per step for slips, one per step for breakdown
probabilities, so a seed replays the same faults.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from coverage_envs.grid_map import GridMap


def check_breakdowns(value: object, n_robots: int) -> tuple[tuple[int, int], ...] | float | None:
    """``breakdowns`` validated: ``None``, a probability in [0, 1], or ``(robot_index, step)`` pairs."""
    if value is None:
        return None
    if isinstance(value, bool):
        raise ValueError(f"breakdowns must be None, a probability or a list of (robot_index, step), got {value!r}")
    if isinstance(value, (int, float, np.integer, np.floating)):
        p = float(value)
        if not 0.0 <= p <= 1.0:  # also rejects nan
            raise ValueError(f"breakdowns probability must be in [0, 1], got {value!r}")
        return p
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ValueError(f"breakdowns must be None, a probability or a list of (robot_index, step), got {value!r}")
    pairs = []
    for item in value:
        ok = isinstance(item, Sequence) and len(item) == 2
        ok = ok and all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in item)
        if not ok:
            raise ValueError(f"breakdowns: each entry must be a (robot_index, step) pair of integers, got {item!r}")
        robot, step = int(item[0]), int(item[1])
        if not 0 <= robot < n_robots:
            raise ValueError(f"breakdowns: robot index {robot} is out of range for n_robots={n_robots}")
        if step < 0:
            raise ValueError(f"breakdowns: step {step} of robot {robot} is negative")
        pairs.append((robot, step))
    return tuple(pairs)


def check_slip(value: object) -> float:
    """``slip`` validated: a probability in [0, 1]."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"slip must be a probability in [0, 1], got {value!r}")
    if not 0.0 <= float(value) <= 1.0:
        raise ValueError(f"slip must be a probability in [0, 1], got {value!r}")
    return float(value)


def parse_breakdowns(text: str) -> tuple[tuple[int, int], ...] | float:
    """``"0.01"`` (a probability) or ``"0@120,2@300"`` (robot 0 at step 120, robot 2 at step 300)
    as a ``breakdowns`` value; ``ValueError`` on anything else."""
    text = text.strip()
    if "@" not in text:
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"expected a probability or robot@step pairs such as 0@120,2@300, got {text!r}") from None
        return value
    pairs = []
    for item in text.split(","):
        robot, _, step = item.strip().partition("@")
        try:
            pairs.append((int(robot), int(step)))
        except ValueError:
            raise ValueError(f"expected robot@step (two integers), got {item.strip()!r}") from None
    return tuple(pairs)


class FaultState:
    """The faults of one episode: who is broken, who slipped this step, the coverable cells."""

    def __init__(self, breakdowns: object, slip: float, n_robots: int) -> None:
        """``breakdowns`` and ``slip`` as :func:`check_breakdowns` and :func:`check_slip` return them."""
        self.n_robots = n_robots
        self.slip = slip
        self.probability = breakdowns if isinstance(breakdowns, float) else 0.0
        self.schedule: dict[int, list[int]] = {}
        if isinstance(breakdowns, tuple):
            for robot, step in breakdowns:
                self.schedule.setdefault(step, []).append(robot)
        self.rng = np.random.default_rng(0)
        self.broken = np.zeros(n_robots, dtype=bool)
        self.slipped = np.zeros(n_robots, dtype=bool)
        self.n_coverable = 0
        self._left = 0  # coverable cells not covered when ``_covered_then`` cells were covered
        self._covered_then = 0

    def reset(self, rng: np.random.Generator, n_reachable: int, n_covered: int) -> None:
        self.rng = rng
        self.broken = np.zeros(self.n_robots, dtype=bool)
        self.slipped = np.zeros(self.n_robots, dtype=bool)
        self.n_coverable = n_reachable
        self._left = n_reachable - n_covered
        self._covered_then = n_covered

    def uncovered(self, n_covered: int) -> int:
        """Coverable cells still uncovered once ``n_covered`` cells are covered (every cell a
        working robot newly covers is coverable: it moved there from a coverable cell)."""
        return self._left - (n_covered - self._covered_then)

    def effective_actions(self, acts: np.ndarray) -> np.ndarray:
        """The actions the robots carry out: broken robots and slipped moves stay (a new array)."""
        effective = np.where(self.broken, 0, acts)
        if self.slip > 0.0:
            self.slipped = (self.rng.random(self.n_robots) < self.slip) & (effective != 0)
            effective[self.slipped] = 0
        return effective

    def break_down(self, steps: int) -> np.ndarray:
        """Robots that break now (``steps`` steps taken), as a bool mask of new breakdowns."""
        new = np.zeros(self.n_robots, dtype=bool)
        for robot in self.schedule.get(steps, ()):
            new[robot] = True
        if self.probability > 0.0:
            new |= self.rng.random(self.n_robots) < self.probability
        new &= ~self.broken
        self.broken |= new
        return new

    def recount(self, grid_map: GridMap, positions: np.ndarray, covered: np.ndarray, n_covered: int) -> None:
        """Recompute the coverable cells after a breakdown (``positions`` ``(n, 2)`` row, col,
        ``covered`` the ``(rows, cols)`` mask, ``n_covered`` its count of reachable cells)."""
        self._covered_then = n_covered
        obstacles = grid_map.obstacles.copy()
        obstacles[positions[self.broken, 0], positions[self.broken, 1]] = True
        working = positions[~self.broken]
        if len(working) == 0:
            self.n_coverable = self._left = 0
            return
        coverable = GridMap(obstacles).reachable_mask([tuple(cell) for cell in working.tolist()])
        self.n_coverable = int(coverable.sum())
        self._left = int((coverable & ~covered).sum())


__all__ = ["FaultState", "check_breakdowns", "check_slip", "parse_breakdowns"]


class ReplayedFaults(FaultState):
    """Another env's faults, replayed: a core that mirrors an episode (a policy's own copy of it,
    with its own observation settings) steps with the slips and breakdowns the env reported
    instead of drawing its own. :meth:`record` what the env reported after its step, then step
    the mirror with the same actions."""

    def __init__(self, n_robots: int) -> None:
        super().__init__(None, 0.0, n_robots)
        self.reported_slipped = np.zeros(n_robots, dtype=bool)
        self.reported_broken = np.zeros(n_robots, dtype=bool)

    def record(self, slipped: np.ndarray, broken: np.ndarray) -> None:
        """The env's ``slipped`` of its last step and ``broken`` after it, ``(n_robots,)`` bool each."""
        self.reported_slipped = np.array(slipped, dtype=bool)
        self.reported_broken = np.array(broken, dtype=bool)

    def effective_actions(self, acts: np.ndarray) -> np.ndarray:
        effective = np.where(self.broken, 0, acts)
        self.slipped = self.reported_slipped & (effective != 0)
        effective[self.slipped] = 0
        return effective

    def break_down(self, steps: int) -> np.ndarray:
        new = self.reported_broken & ~self.broken
        self.broken |= new
        return new
