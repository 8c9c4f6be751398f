"""Replanning from any state: the cells still to cover from the robots' current cells (issue 14).

:func:`replan` separates the cells that *must* be covered (free, reachable by a working robot,
not covered yet) from the cells that *may* be crossed (every free cell; covered cells need no
visit). It runs the pipeline of :func:`planners.plan` on the map with the broken robots' cells
blocked and the working robots' cells as starts (territories stay disjoint, so the replanned
paths never collide), then drops from each walk what only revisits covered cells: stretches
through covered cells get faster legs (:func:`planners.walks.shortcuts.shorten_returns` with
``covered``, by turn-weighted time) and the walk ends at its last newly covered must-cover
cell. With only the start
cells covered, :func:`replan` returns the paths of :func:`planners.plan`.

The division still balances all reachable cells, covered or not (a first version: dividing by
the must-cover cells only is the next step).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from coverage_envs.actions import turn_quarters
from coverage_envs.grid_map import Cell, GridMap
from coverage_envs.metrics import compute_metrics, path_timing
from planners.pipeline import plan
from planners.result import Plan, RobotPlan
from planners.walks.shortcuts import shorten_returns

#: Headings as the env counts them: 0 none, 1 up, 2 left, 3 down, 4 right.
HEADING_OF_STEP = {(-1, 0): 1, (0, -1): 2, (1, 0): 3, (0, 1): 4}


def replan(
    grid_map: GridMap,
    positions: Sequence[Sequence[int]],
    covered: np.ndarray,
    *,
    headings: Sequence[int] | None = None,
    broken: Sequence[int] = (),
    method: str = "expert",
    seed: int | None = None,
    **options: Any,
) -> Plan:
    """Plan the rest of a coverage from the robots' current cells.

    Args:
        grid_map: The map.
        positions: One current ``(row, col)`` cell per robot (broken robots too).
        covered: ``(rows, cols)`` bool: cells covered so far (they may be crossed, need no visit).
        headings: Per robot its current heading (0 none, 1 up, 2 left, 3 down, 4 right): the
            first move's turn cost follows it. Default: none.
        broken: Indices of broken robots: they stay where they are (path ``[position]``) and
            their cells are obstacles to the others.
        method, seed, options: As for :func:`planners.plan`.

    Returns:
        A :class:`~planners.result.Plan` with one robot per position: its metrics are those of
        the paths (``makespan`` with the turns onto
        the first moves), plus ``must_cover_cells`` (cells that needed a visit) and
        ``must_cover_rate`` (the share of them the paths visit: 1.0). ``seed=None`` is seed 0.
    """
    if not isinstance(grid_map, GridMap):
        raise TypeError(f"grid_map must be a GridMap, got {type(grid_map).__name__}")
    cells = grid_map.validate_starts(positions)
    n = len(cells)
    covered = _check_covered(grid_map, covered)
    down = _check_broken(broken, n)
    turn_from = _check_headings(headings, n)
    working = [i for i in range(n) if i not in down]
    if not working:
        raise ValueError("every robot is broken: nobody can cover anything")
    blocked = grid_map.obstacles.copy()
    for i in down:
        blocked[cells[i]] = True
    reduced = GridMap(blocked)
    starts = [cells[i] for i in working]
    base = plan(reduced, starts, method=method, seed=0 if seed is None else seed, **options)
    must = reduced.reachable_mask(starts) & ~covered
    return _remaining_plan(base, grid_map, cells, working, covered, must, turn_from)


def _check_covered(grid_map: GridMap, covered: np.ndarray) -> np.ndarray:
    array = np.asarray(covered)
    if array.shape != grid_map.shape or array.dtype != bool:
        raise ValueError(f"covered must be a {grid_map.shape} bool array, got {array.dtype} of shape {array.shape}")
    return array


def _check_broken(broken: Sequence[int], n: int) -> set[int]:
    down = set()
    for i in broken:
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) or not 0 <= i < n:
            raise ValueError(f"broken must hold robot indices 0..{n - 1}, got {i!r}")
        down.add(int(i))
    return down


def _check_headings(headings: Sequence[int] | None, n: int) -> list[int]:
    if headings is None:
        return [0] * n
    out = list(headings)
    if len(out) != n or any(isinstance(h, bool) or h not in (0, 1, 2, 3, 4) for h in out):
        raise ValueError(
            f"headings must be {n} values in 0..4 (0 none, 1 up, 2 left, 3 down, 4 right), got {headings!r}"
        )
    return [int(h) for h in out]


def _remaining_plan(
    base: Plan,
    grid_map: GridMap,
    cells: list[Cell],
    working: list[int],
    covered: np.ndarray,
    must: np.ndarray,
    turn_from: list[int],
) -> Plan:
    """``base`` (planned for the working robots) with revisits of covered cells dropped, as a
    plan of every robot."""
    t_s, t_t = float(base.options["t_s"]), float(base.options["t_t"])
    keep_end = bool(base.options["return_to_start"])
    assignment = np.full(base.assignment.shape, -1, dtype=np.int64)
    robots = [RobotPlan(start=c, path=[c], time=0.0, moves=0, turns=0, territory_cells=0) for c in cells]
    for k, i in enumerate(working):
        territory = base.assignment == k
        assignment[territory] = i
        path = base.robots[k].path
        done = territory & covered
        done[cells[i]] = False
        if done.any():
            # Stretches through covered cells get faster legs (by turn-weighted time).
            path = shorten_returns(path, territory, turns=True, t_s=t_s, t_t=t_t, covered=covered)
        if not keep_end:
            path = _until_last_must(path, must)
        timing = path_timing(path, t_s, t_t)
        extra = 0
        if turn_from[i] and len(path) > 1:
            step = (path[1][0] - path[0][0], path[1][1] - path[0][1])
            extra = int(turn_quarters(np.asarray(turn_from[i]), np.asarray(HEADING_OF_STEP[step])))
        robots[i] = RobotPlan(
            start=cells[i],
            path=path,
            time=timing.time + extra * (t_t - t_s),
            moves=timing.moves,
            turns=timing.turns + extra,
            territory_cells=int(territory.sum()),
        )
    visited = np.zeros(must.shape, dtype=bool)
    for robot in robots:
        rows, cols = np.asarray(robot.path).reshape(-1, 2).T
        visited[rows, cols] = True
    must_cells = int(must.sum())
    metrics = compute_metrics([r.path for r in robots], grid_map, t_s=t_s, t_t=t_t)
    metrics["makespan"] = max(r.time for r in robots)  # with the turns onto the first moves
    metrics["must_cover_cells"] = must_cells
    metrics["must_cover_rate"] = float((visited & must).sum()) / must_cells if must_cells else 1.0
    return Plan(
        robots=robots,
        assignment=assignment,
        small_cells=base.small_cells,
        metrics=metrics,
        diagnostics={**base.diagnostics, "working_robots": working},
        planning_time=base.planning_time,
        options=base.options,
    )


def _until_last_must(path: list[Cell], must: np.ndarray) -> list[Cell]:
    """``path`` up to its last first visit of a must-cover cell (``[path[0]]`` if none)."""
    seen: set[Cell] = set()
    last = 0
    for k, cell in enumerate(path):
        if cell not in seen:
            seen.add(cell)
            if must[cell]:
                last = k
    return path[: last + 1]
