"""The scripted expert: the A*-DARP + UF-STC planner (Huang, Li, Zhao) run as a policy."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from baselines.path_follower import PathFollowerPolicy
from baselines.policy import EnvView
from coverage_envs.grid_map import Cell

if TYPE_CHECKING:
    from planners import Plan


class ExpertPolicy(PathFollowerPolicy):
    """Plans once per episode from the env's own map and starts, then follows the paths.

    Args:
        method: A planner preset of :data:`planners.PRESETS`: ``"expert"`` (our best),
            ``"astar-darp-uf-stc"`` (the paper's method) or ``"darp-stc"`` (its baseline).
        seed: Seed of the planner's own random perturbations (the plan is deterministic).
        **plan_kwargs: Extra keyword arguments for :func:`planners.plan`.
    """

    def __init__(self, method: str = "expert", seed: int = 0, **plan_kwargs: object) -> None:
        super().__init__()
        from planners import PRESETS

        if method not in PRESETS:
            raise ValueError(f"unknown planner preset {method!r}; choose from {', '.join(PRESETS)}")
        self.method = method
        self.name = method
        self.seed = seed
        self.plan_kwargs = plan_kwargs
        self.plan: Plan | None = None
        self.planning_seconds = 0.0

    def plan_paths(self, view: EnvView) -> list[list[Cell]]:
        from planners import plan

        started = time.perf_counter()
        result = self.plan = plan(
            view.grid_map,
            view.starts,
            method=self.method,
            seed=self.seed,
            t_s=view.t_s,
            t_t=view.t_t,
            **self.plan_kwargs,  # type: ignore[arg-type]
        )
        self.planning_seconds = time.perf_counter() - started
        return [list(robot.path) for robot in result.robots]
