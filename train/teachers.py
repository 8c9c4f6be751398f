"""Teachers that label any state, for DAgger: the greedy walkers and a replanning expert.

``greedy`` heads for the nearest uncovered cell; ``greedy-team``
(:class:`baselines.greedy_team.GreedyTeamPolicy`) for the nearest one of the robot's own
turn-weighted Voronoi region, which a student can see in its ``work_distance`` and
``teammates`` channels; ``greedy-sweep`` (:class:`baselines.greedy_sweep.GreedySweepPolicy`) works
balanced regions with hole-avoiding sweeps, and its student needs the ``region_distance``
channel (:data:`TEACHER_CHANNELS`) to see its regions; ``greedy-corridor``
(:class:`baselines.greedy_sweep.GreedyCorridorPolicy`) is greedy-sweep with its hand rule only in
corridors (a local obstacle count the robot's window shows); ``greedy-rollout``
(:class:`baselines.greedy_rollout.GreedyRolloutPolicy`) improves greedy-corridor by rollout (each
robot's move chosen by playing greedy-corridor to the end of the episode from each candidate): a
better teacher, at about 0.1-0.2 CPU s a team step on 16 x 16 maps; ``greedy-rollout-start``
(:class:`baselines.greedy_rollout.GreedyRolloutStartPolicy`) decides only the first few team
steps by rollout (which way each robot sets off, where the rollout gains most), then
greedy-corridor's: about 2 CPU s more per 16 x 16 episode than greedy-corridor.

:class:`ReplanTeacher` labels each robot with the first move of an expert plan of the rest of
the coverage from the current state (:func:`planners.replan.replan`: the robots' cells and
headings, the covered set). A plan costs about a second on a 16 x 16 map, so it is cached: the
teacher keeps following its current plan and replans only when the state leaves it (a robot
is neither where its path says nor one step further along it), or when every robot has reached
the end of its path while reachable cells are still uncovered. While the teacher drives, it
plans once per episode; while a student drives (DAgger), it replans at each of the student's
departures from the plan. A weak student departs nearly every step, so ``max_replans`` bounds
the plans per episode: when one more would be needed, :attr:`ReplanTeacher.exhausted` turns
True and :func:`train.bc.collect` ends the episode there (its states so far are kept).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.policy import EnvView, ScriptedPolicy
from coverage_envs.actions import Action, delta_to_action
from coverage_envs.grid_map import Cell


class ReplanTeacher(ScriptedPolicy):
    """The expert, replanned from the current state whenever the state leaves its plan.

    Args:
        method: The planner preset of :func:`planners.replan.replan`.
        max_replans: Plans per episode at most (``None``: no bound).

    Attributes:
        replans: Plans made since construction (the teacher's cost).
        exhausted: The episode needed more than ``max_replans`` plans (its last labels are
            the old plan's, not to be used).
    """

    name = "replan"

    def __init__(self, method: str = "expert", max_replans: int | None = None) -> None:
        super().__init__()
        self.method = method
        self.max_replans = max_replans
        self.replans = 0
        self.exhausted = False
        self._episode_plans = 0
        self._paths: list[list[Cell]] | None = None
        self._index: list[int] = []
        self._reachable: np.ndarray | None = None

    def on_reset(self, view: EnvView) -> None:
        self._paths = None
        self.exhausted = False
        self._episode_plans = 0
        self._reachable = view.grid_map.reachable_mask(view.starts)

    def _follows_plan(self, positions: np.ndarray, covered: np.ndarray) -> bool:
        """Advance each robot along its path; False when a robot left it or the plan ran out."""
        if self._paths is None:
            return False
        for i, path in enumerate(self._paths):
            cell, k = (int(positions[i, 0]), int(positions[i, 1])), self._index[i]
            if k + 1 < len(path) and cell == path[k + 1]:
                self._index[i] = k + 1
            elif cell != path[k]:
                return False
        finished = all(k + 1 >= len(path) for k, path in zip(self._index, self._paths))
        assert self._reachable is not None
        return not (finished and bool((self._reachable & ~covered).any()))

    def _replan(self, view: EnvView) -> None:
        from planners.replan import replan

        headings = [int(h) for h in np.asarray(view.env.core.headings)]
        plan = replan(view.grid_map, view.positions.tolist(), view.covered, headings=headings, method=self.method)
        self._paths = [[(int(r), int(c)) for r, c in robot.path] for robot in plan.robots]
        self._index = [0] * len(self._paths)
        self.replans += 1

    def robot_actions(self, view: EnvView) -> np.ndarray:
        positions, covered = view.positions, view.covered
        if not self._follows_plan(positions, covered):
            if self.max_replans is not None and self._episode_plans >= self.max_replans:
                self.exhausted = True
            else:
                self._replan(view)
                self._episode_plans += 1
        assert self._paths is not None
        actions = np.full(len(self._paths), int(Action.STAY), dtype=np.int64)
        for i, path in enumerate(self._paths):
            k = self._index[i]
            if k + 1 < len(path):
                actions[i] = delta_to_action(path[k + 1][0] - path[k][0], path[k + 1][1] - path[k][1])
        return actions


def make_teacher(name: str, **options: Any) -> Any:
    """A fresh teacher policy: ``"expert"`` (its open-loop plan), ``"greedy"``, ``"greedy-team"``,
    ``"greedy-sweep"``, ``"greedy-corridor"``, ``"greedy-rollout"``, ``"greedy-rollout-start"`` or ``"replan"``.

    ``options`` are the teacher's keywords; a teacher that takes none refuses any (a
    ``TypeError``, as a call with an unknown keyword)."""
    if name in ("expert", "greedy", "greedy-team") and options:
        raise TypeError(f"teacher {name!r} takes no options, got {sorted(options)}")
    if name == "expert":
        from baselines.expert import ExpertPolicy

        return ExpertPolicy()
    if name == "greedy":
        from baselines.greedy import GreedyPolicy

        return GreedyPolicy()
    if name == "greedy-team":
        from baselines.greedy_team import GreedyTeamPolicy

        return GreedyTeamPolicy()
    if name == "greedy-sweep":
        from baselines.greedy_sweep import GreedySweepPolicy

        return GreedySweepPolicy(**options)
    if name == "greedy-corridor":
        from baselines.greedy_sweep import GreedyCorridorPolicy

        return GreedyCorridorPolicy(**options)
    if name == "greedy-rollout":
        from baselines.greedy_rollout import GreedyRolloutPolicy

        return GreedyRolloutPolicy(**options)
    if name == "greedy-rollout-start":
        from baselines.greedy_rollout import GreedyRolloutStartPolicy

        return GreedyRolloutStartPolicy(**options)
    if name == "replan":
        return ReplanTeacher(**options)
    raise ValueError(f"unknown teacher {name!r}; choose from {', '.join(TEACHERS)}")


def check_teacher_options(name: str, options: dict[str, Any], what: str = "teacher") -> None:
    """Raise a ``ValueError`` naming ``what`` when teacher ``name`` does not take ``options``
    (an unknown name or keyword, or a bad value), before any episode is played."""
    try:
        make_teacher(name, **options)
    except TypeError as error:
        raise ValueError(f"{what} {name!r} does not take the options {options}: {error}") from None


#: Teachers :func:`make_teacher` knows.
TEACHERS = (
    "expert",
    "greedy",
    "greedy-team",
    "greedy-sweep",
    "greedy-corridor",
    "greedy-rollout",
    "greedy-rollout-start",
    "replan",
)

#: Teachers that label any state (DAgger needs one): the expert's open-loop plan cannot.
DAGGER_TEACHERS = tuple(name for name in TEACHERS if name != "expert")

#: Observation keywords a teacher's student needs besides the recipes' channels: what the
#: teacher's decisions depend on that the other channels do not show.
TEACHER_CHANNELS: dict[str, dict[str, Any]] = {
    "greedy-sweep": {"region_distance": True},
    "greedy-corridor": {"region_distance": True},
    "greedy-rollout": {"region_distance": True},
    "greedy-rollout-start": {"region_distance": True},
}


def teacher_channels(name: str) -> dict[str, Any]:
    """The extra observation keywords of :data:`TEACHER_CHANNELS` for teacher ``name`` (``{}``: none)."""
    return dict(TEACHER_CHANNELS.get(name, {}))
