"""The one definition of the coverage score, shared by planners, environments and evaluation.

Time follows Huang, Li and Zhao (Section 4.1, ``T_ci = n_i t_s + m_i t_t``): a robot's heading
is the direction of its last move (none at the start). A move costs ``t_s`` when it keeps the
heading or is the robot's first move, ``t_t`` after a 90-degree change and
``t_s + 2 (t_t - t_s)`` after a reversal. A wait (or a blocked move, which the environment
records as staying) costs ``t_s`` and keeps the heading. A robot's time ``T_i`` is its clock at
its last move: waits after it do not count.

``turns`` counts 90-degree rotations (a reversal counts two), so
``T_i = (steps up to the last move) * t_s + turns * (t_t - t_s)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from coverage_envs.actions import turn_quarters
from coverage_envs.grid_map import GridMap

T_STRAIGHT = 1.0
T_TURN = 1.5


@dataclass(frozen=True)
class PathTiming:
    """Time accounting of one robot's trajectory."""

    time: float
    moves: int
    turns: int
    waits: int


def path_array(path: Sequence[Sequence[int]] | np.ndarray, robot: int = 0) -> np.ndarray:
    """A trajectory as an ``(L, 2)`` int array, checking that every step is a 4-neighbour move
    or a wait.

    Step ``k`` of a path is the move from cell ``k - 1`` to cell ``k`` (step 0 is the start
    cell), as in the environment and in :func:`compute_metrics`' error messages.

    Raises:
        ValueError: naming the robot and step when the path is empty, malformed or jumps.
    """
    try:
        array = np.asarray(path)
    except ValueError:  # numpy: "inhomogeneous shape" of a ragged list
        raise ValueError(
            f"robot {robot}: a path is a list of (row, col) cells, got cells of different lengths"
        ) from None
    if array.size == 0:
        raise ValueError(f"robot {robot}: the path is empty (it must start at the robot's start)")
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"robot {robot}: a path is a list of (row, col) cells, got shape {array.shape}")
    if not np.issubdtype(array.dtype, np.integer):
        if (
            not np.issubdtype(array.dtype, np.number)
            or not np.isfinite(array).all()
            or not np.array_equal(array, np.round(array))
        ):
            raise ValueError(f"robot {robot}: path cells must be integer (row, col) pairs")
    array = array.astype(np.int64)
    steps = np.abs(np.diff(array, axis=0)).sum(axis=1)
    bad = np.flatnonzero(steps > 1)
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"robot {robot}: step {i + 1} jumps from {tuple(array[i].tolist())} to "
            f"{tuple(array[i + 1].tolist())}, not a 4-neighbour move"
        )
    return array


def path_timing(
    path: Sequence[Sequence[int]] | np.ndarray, t_s: float = T_STRAIGHT, t_t: float = T_TURN, robot: int = 0
) -> PathTiming:
    """Time, moves, turns and waits of a trajectory (consecutive equal cells are waits)."""
    array = path_array(path, robot)
    delta = np.diff(array, axis=0)
    codes = (delta[:, 0] == -1) * 1 + (delta[:, 1] == -1) * 2 + (delta[:, 0] == 1) * 3 + (delta[:, 1] == 1) * 4
    moved = np.flatnonzero(codes)
    if moved.size == 0:
        return PathTiming(time=0.0, moves=0, turns=0, waits=len(codes))
    headings = codes[moved]
    turns = int(turn_quarters(headings[:-1], headings[1:]).sum())
    steps_until_last_move = int(moved[-1]) + 1
    time = steps_until_last_move * t_s + turns * (t_t - t_s)
    return PathTiming(time=float(time), moves=int(moved.size), turns=turns, waits=int(len(codes) - moved.size))


#: Largest ``t_s`` / ``t_t`` accepted: times beyond it overflow the sums of an episode's times
#: (``t_t=1e308`` made a ``-inf`` reward and an ``inf`` makespan); the paper's are 1 and 1.5.
MAX_STEP_TIME = 1e6


def check_number(name: str, value: object, low: float, high: float) -> float:
    """``value`` as a float, or ``ValueError`` naming ``name`` unless it is a finite number in
    ``[low, high]`` (a bool is no number)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if number > high:
        raise ValueError(f"{name} must be at most {high:g}, got {value!r}")
    if number < low:
        raise ValueError(f"{name} must be at least {low:g}, got {value!r}")
    return number


def check_times(t_s: float, t_t: float) -> None:
    """``ValueError`` unless ``t_s`` and ``t_t`` are finite numbers with
    ``0 < t_s <= t_t <= MAX_STEP_TIME`` (as in ``plan``)."""
    for name, value in (("t_s", t_s), ("t_t", t_t)):
        check_number(name, value, -math.inf, MAX_STEP_TIME)
    if not 0 < t_s <= t_t:
        raise ValueError(f"need 0 < t_s <= t_t, got t_s={t_s}, t_t={t_t}")


def compute_metrics(
    paths: Sequence[Sequence[Sequence[int]] | np.ndarray],
    grid_map: GridMap | None = None,
    *,
    t_s: float = T_STRAIGHT,
    t_t: float = T_TURN,
    steps: int | None = None,
    collisions: int = 0,
) -> dict[str, object]:
    """Score a multi-robot plan or episode from its per-robot trajectories.

    Args:
        paths: One trajectory per robot, each starting at the robot's start cell; consecutive
            cells are 4-neighbours or equal (a wait or a blocked move).
        grid_map: The map; when given, paths are checked against obstacles and the coverage
            rate is computed over the free cells reachable from the robots' starts.
        t_s: Time of a straight move (and of a wait).
        t_t: Time of a 90-degree turn plus a move.
        steps: Number of environment steps (defaults to the longest trajectory length - 1).
        collisions: Number of blocked moves (environment episodes).

    Returns:
        A dict with ``coverage_rate``, ``covered_cells``, ``reachable_cells``,
        ``unreachable_cells``, ``makespan`` (max ``T_i``), ``min_time``, ``mean_time``,
        ``time_ratio`` (max / min, the paper's Ratio; ``inf`` when a robot never moves),
        per robot ``times``, ``moves``, ``turns``, and ``steps`` and ``collisions``.

    Raises:
        ValueError: for ``t_s`` / ``t_t`` that are not finite numbers with ``0 < t_s <= t_t``,
            and (naming the robot and step) for a path that is not a list of (row, col) cells
            joined by 4-neighbour moves or waits, or that leaves the map or enters an obstacle.
    """
    check_times(t_s, t_t)
    if len(paths) == 0:
        raise ValueError("at least one robot path is needed")
    arrays = [path_array(p, robot) for robot, p in enumerate(paths)]
    timings = [path_timing(a, t_s, t_t, robot) for robot, a in enumerate(arrays)]
    result = _coverage_metrics(arrays, grid_map) if grid_map is not None else {}
    result.update(_time_metrics(timings))
    result.update(
        steps=int(steps if steps is not None else max(len(a) for a in arrays) - 1),
        collisions=int(collisions),
    )
    return result


def _check_on_map(robot: int, array: np.ndarray, grid_map: GridMap) -> None:
    """``ValueError`` naming the robot and step where a path leaves the map or enters an obstacle."""
    rows, cols = grid_map.shape
    outside = (array[:, 0] < 0) | (array[:, 0] >= rows) | (array[:, 1] < 0) | (array[:, 1] >= cols)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise ValueError(f"robot {robot}: step {i} leaves the map at {tuple(array[i].tolist())}")
    hit = grid_map.obstacles[array[:, 0], array[:, 1]]
    if hit.any():
        i = int(np.flatnonzero(hit)[0])
        raise ValueError(f"robot {robot}: step {i} enters the obstacle at {tuple(array[i].tolist())}")


def _coverage_metrics(arrays: Sequence[np.ndarray], grid_map: GridMap) -> dict[str, object]:
    """The coverage keys of :func:`compute_metrics`: cells covered of those reachable from the starts."""
    covered = np.zeros(grid_map.shape, dtype=bool)
    for robot, array in enumerate(arrays):
        _check_on_map(robot, array, grid_map)
        covered[array[:, 0], array[:, 1]] = True
    reachable = grid_map.reachable_mask([tuple(a[0]) for a in arrays])
    n_reachable = int(reachable.sum())
    n_covered = int((covered & reachable).sum())
    return {
        "coverage_rate": n_covered / n_reachable if n_reachable else 1.0,
        "covered_cells": n_covered,
        "reachable_cells": n_reachable,
        "unreachable_cells": int(grid_map.n_free - n_reachable),
    }


def _time_metrics(timings: Sequence[PathTiming]) -> dict[str, object]:
    """The time keys of :func:`compute_metrics`: makespan, min / mean time, their ratio, per robot counts."""
    times = [t.time for t in timings]
    makespan = max(times)
    min_time = min(times)
    return {
        "makespan": makespan,
        "min_time": min_time,
        "mean_time": float(np.mean(times)),
        "time_ratio": makespan / min_time if min_time > 0 else (1.0 if makespan == 0 else math.inf),
        "times": times,
        "moves": [t.moves for t in timings],
        "turns": [t.turns for t in timings],
    }


def makespan_lower_bound(reachable_cells: int, n_robots: int, t_s: float = T_STRAIGHT) -> float:
    """``ceil(reachable / n) - 1`` moves: some robot must newly cover that many cells."""
    if n_robots < 1:
        raise ValueError(f"n_robots must be positive, got {n_robots}")
    return float(max(0, math.ceil(reachable_cells / n_robots) - 1)) * t_s
