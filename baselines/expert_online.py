"""``expert-online``: the A*-DARP + UF-STC expert on a map the robots sense as they go.

It plans on the team's known map with the unknown cells assumed free (the optimistic
assumption: every cell not known to be an obstacle is planned as free), then follows the
plan as the closed-loop expert does (:class:`~baselines.expert.ExpertPolicy` with
``replan=True``: a robot blocked or off its plan replans). After every step it compares the
plan with what is known: when a newly sensed obstacle **cuts the plan** (a cell some robot still
has to walk is now a known obstacle) it replans with :func:`planners.replan` on the new known map,
incrementally (each robot keeps its territory, the cells cut off go to neighbours, only robots
whose territory changed or whose path crosses an obstacle walk anew; no full re-division, which
costs about a second on 32 x 32). Under the optimistic assumption a region is
never closed in the plan before it is known, so a newly sensed free cell never needs a replan:
only cuts do. Each replan's time counts in ``planning_seconds`` (and ``replan_seconds``, per event).

**Lazy replans** (``horizon``, issue 31): a cut is acted on only when it lies within a robot's next
``horizon`` cells of its path. A cut further ahead waits: by the time the robot gets near, more of
the map is known, and several cuts (of this robot's path and of the others') merge into one replan,
which walks anew every path that crosses a known obstacle. The robot never walks into a known
obstacle: its next cell is always within the horizon (``horizon >= 1``), and with a sensing radius
of at least 1 its next cell is known before it moves. ``horizon=None`` replans on every cut, however
far ahead (the behaviour before the keyword); the default is :data:`DEFAULT_HORIZON` (16).

It is a central planner: it needs ``shared_map=True`` (the team's one known map) and a
``sensing_radius`` of at least 1 (with 0 a robot never learns of an obstacle before it bumps
into it). On an env without sensing it plans on the true map, as ``expert-replan``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.expert import ExpertPolicy
from baselines.policy import EnvView
from coverage_envs.grid_map import Cell, GridMap

#: ``ExpertOnlinePolicy``'s default ``horizon``, chosen on the validation online suites (docs/online.md,
#: "Planning time"): on validation-online-32 it replans about half as often as ``None`` at radius 2
#: and a third as often at radius 4, bringing the episode's planning under 5 x the oracle's one plan,
#: with the mean makespan within 1 % (radius 4: +0.9 %; radius 2: -1.9 %); 8 and less lose more at radius 4.
DEFAULT_HORIZON: int | None = 16


class ExpertOnlinePolicy(ExpertPolicy):
    """The expert on the known map (unknown cells free), replanning when a sensed obstacle cuts its plan.

    Args:
        method: The planner preset (:data:`planners.PRESETS`) of the plan and the replans.
        seed: Seed of the planner's own random perturbations.
        horizon: Replan on a sensed cut only when it lies within a robot's next ``horizon`` cells
            (an int >= 1), or on every cut (``None``). Default :data:`DEFAULT_HORIZON`.
        **plan_kwargs: Extra keyword arguments for :func:`planners.plan` and :func:`planners.replan`.
    """

    sensing_use = "online"
    #: Incremental replans only: a replan per sensed cut must stay fast (issue 31: < 50 ms on 32 x 32).
    full_replans = False

    def __init__(
        self, method: str = "expert", seed: int = 0, horizon: int | None = DEFAULT_HORIZON, **plan_kwargs: object
    ) -> None:
        if horizon is not None and (isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1):
            raise ValueError(f"horizon must be an int >= 1 or None (replan on every cut), got {horizon!r}")
        super().__init__(method, seed=seed, replan=True, **plan_kwargs)
        self.name = "expert-online"
        self.horizon = horizon
        self.sensed_replans = 0
        self._known_obstacles = -1

    def plan_paths(self, view: EnvView) -> list[list[Cell]]:
        if view.sensing:
            known: Any = view.env.core.known_map
            if not known.shared:
                raise ValueError("expert-online is a central planner: it needs shared_map=True")
            if known.radius < 1:
                raise ValueError("expert-online needs sensing_radius >= 1 (with 0 no obstacle is sensed before a bump)")
        self.sensed_replans = 0
        self._known_obstacles = int(np.count_nonzero(view.believed_obstacles(0)))
        return super().plan_paths(view)

    def planning_map(self, view: EnvView) -> GridMap:
        """The team's known map, unknown cells free (the true map without sensing)."""
        return GridMap(view.believed_obstacles(0)) if view.sensing else view.grid_map

    def coverable_cells(self, view: EnvView, grid_map: GridMap) -> int:
        """Cells of ``grid_map`` reachable from the robots (known free or unknown)."""
        if not view.sensing:
            return super().coverable_cells(view, grid_map)
        return int(grid_map.reachable_mask([tuple(p) for p in view.positions.tolist()]).sum())

    def _watch(self, view: EnvView) -> None:
        """The closed-loop expert's checks, then a replan when a newly sensed obstacle cuts the plan."""
        super()._watch(view)
        if not view.sensing:
            return
        obstacles = view.believed_obstacles(0)
        if self.horizon is None:  # every cut, however far ahead: look only when an obstacle was sensed
            seen = int(np.count_nonzero(obstacles))
            if seen == self._known_obstacles:
                return
            self._known_obstacles = seen
            ahead = [path[int(k) :] for path, k in zip(self.paths, self._index)]
        else:  # a cut further ahead may be known since earlier steps: look at the window every step
            ahead = [path[int(k) + 1 : int(k) + 1 + self.horizon] for path, k in zip(self.paths, self._index)]
        cut = any(obstacles[cells[:, 0], cells[:, 1]].any() for cells in ahead)
        if cut:
            self.sensed_replans += 1
            self._replan(view, np.asarray(view.env.core.broken, dtype=bool))
