"""What :func:`planners.plan` returns: a :class:`Plan` of one :class:`RobotPlan` per robot."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from coverage_envs.grid_map import Cell


@dataclass(frozen=True)
class RobotPlan:
    """One robot's part of a plan.

    Attributes:
        start: ``(row, col)`` start cell.
        path: Cells from the start; consecutive cells are 4-neighbours.
        time: Turn-weighted time ``T_i`` of the path (the shared metric).
        moves: Number of moves.
        turns: Number of 90-degree turns.
        territory_cells: Number of fine cells in the robot's territory.
    """

    start: Cell
    path: list[Cell]
    time: float
    moves: int
    turns: int
    territory_cells: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "start": [int(self.start[0]), int(self.start[1])],
            "path": [[int(r), int(c)] for r, c in self.path],
            "time": float(self.time),
            "moves": int(self.moves),
            "turns": int(self.turns),
            "territory_cells": int(self.territory_cells),
        }


def _json_safe(value: Any) -> Any:
    """Convert numpy scalars / arrays to Python, ``inf`` / ``nan`` to ``None``."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass(frozen=True)
class Plan:
    """A multi-robot coverage plan.

    Attributes:
        robots: One :class:`RobotPlan` per robot, in start order.
        assignment: ``(rows, cols)`` int array: robot index per fine cell (its territory),
            ``-1`` for obstacles and unreachable cells.
        small_cells: ``(rows, cols)`` bool: reachable free cells in no free mega cell.
        metrics: :func:`coverage_envs.metrics.compute_metrics` of the paths, plus
            ``lower_bound`` and ``optimality_gap`` (makespan / lower bound), and the tighter
            ``turn_lower_bound`` (:func:`coverage_envs.lower_bounds.turn_lower_bound`, which also
            counts the turns no coverage avoids) with ``turn_gap``.
        diagnostics: Division and planning details: ``converged``, ``iterations``, ``fallback``,
            ``shares`` (territory cells per robot), ``darp_shares`` / ``darp_targets``
            (weights), ``max_share_discrepancy``, ``unreachable_cells``, ``seedless_robots``,
            ``passes``, ``valid_territories``, ``walks`` (the kind of each walk),
            ``refine_moves`` and ``division_kind`` (``"darp"``, ``"growth"`` or
            ``"bisection"``: the division kept).
        planning_time: Wall-clock seconds spent in :func:`plan`.
        options: The resolved options (:meth:`planners.options.PlannerOptions.as_dict`).
    """

    robots: list[RobotPlan]
    assignment: np.ndarray
    small_cells: np.ndarray
    metrics: dict[str, Any]
    diagnostics: dict[str, Any]
    planning_time: float
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def paths(self) -> list[list[Cell]]:
        return [r.path for r in self.robots]

    @property
    def makespan(self) -> float:
        return float(self.metrics["makespan"])

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: ``robots``, ``metrics``, ``diagnostics``, ``options``, ``planning_time``."""
        return _json_safe(
            {
                "robots": [r.to_dict() for r in self.robots],
                "metrics": self.metrics,
                "diagnostics": self.diagnostics,
                "options": self.options,
                "planning_time": self.planning_time,
            }
        )

    def to_json(self, **kwargs: Any) -> str:
        return json.dumps(self.to_dict(), **kwargs)
