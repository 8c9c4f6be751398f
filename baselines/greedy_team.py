"""The cooperative greedy baseline: each robot heads for the uncovered cells it is the closest robot to.

:class:`GreedyTeamPolicy` is the greedy walker of :mod:`baselines.greedy` (step onto an
adjacent uncovered cell, keeping the heading first; wait for a robot ahead; unstick after two
stalled steps) with two changes to where a robot's route leads:

- **Territories by travel time, recomputed per step.** A multi-source Dijkstra of all robots
  over the heading-expanded graph of the free cells (a state is a cell and the heading the robot
  arrives with; a straight move costs ``t_s``, a 90-degree turn ``t_t``, a reversal
  ``t_s + 2 (t_t - t_s)``, as the env charges) gives every cell its closest robot (a geodesic
  Voronoi partition). A robot routes to the nearest unclaimed uncovered cell of its own region,
  falling back to the nearest one anywhere when its region has none left.
- **Turn-aware routes.** Its route is the fastest in turn-weighted time from its current cell
  and heading, so among equally short routes it takes the one with fewer turns.

On a sensed map (``sensing_radius``, ``shared_map=True``) the regions and routes are those of the
team's known map, unknown cells assumed free, rebuilt when an obstacle becomes known (the routes
are planned again then), as :class:`~baselines.greedy.GreedyPolicy` does.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csgraph

from baselines.greedy import GreedyPolicy
from baselines.policy import EnvView
from coverage_envs.work_regions import heading_graph, start_states

__all__ = ["GreedyTeamPolicy", "heading_graph"]


class GreedyTeamPolicy(GreedyPolicy):
    """Greedy walker that routes each robot into its own turn-weighted Voronoi region."""

    name = "greedy-team"
    sensing_use = "online"  # on a sensed map: the regions and routes of the team's known map

    def on_reset(self, view: EnvView) -> None:
        if view.sensing and not getattr(view.env.config, "shared_map", True):
            raise ValueError(
                f"policy {self.name!r} divides the team's known map between the robots: it needs shared_map=True"
            )
        super().on_reset(view)

    def _use_map(self, view: EnvView, free: np.ndarray, reachable: np.ndarray) -> None:
        """As :meth:`GreedyPolicy._use_map`, with the heading graph of the ``free`` cells (the
        regions' and routes' graph): on a sensed map, rebuilt when an obstacle becomes known."""
        super()._use_map(view, free, reachable)
        self._states = heading_graph(free, view.t_s, view.t_t)
        self._owner = np.full(self._cell_of.size, -1, dtype=np.int64)
        self._route_trees: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        # Enough trees for a rollout's many plays of one episode, at most about 64 MB of them.
        self._max_route_trees = max(16, 64_000_000 // (16 * self._states.shape[0]))

    def _robot_states(self, robot: int, cell: int) -> np.ndarray:
        """The states a robot starts from: its cell with its heading (every heading before it moved)."""
        return start_states(int(self._node_of[cell]), int(self._heading[robot]))

    def robot_actions(self, view: EnvView) -> np.ndarray:
        """As :meth:`GreedyPolicy.robot_actions`, after recomputing the robots' regions."""
        self._read_env(view)
        positions = view.positions
        moved = (positions != self._last_positions).any(axis=1)
        headings = np.where(moved, self._last_actions, self._heading)  # the headings super() will use
        cells = positions[:, 0] * view.grid_map.cols + positions[:, 1]
        saved, self._heading = self._heading, headings
        sources = [self._robot_states(robot, int(cell)) for robot, cell in enumerate(cells)]
        self._heading = saved
        robot_of_state = np.concatenate([np.full(s.size, robot) for robot, s in enumerate(sources)])
        all_sources = np.concatenate(sources)
        times, _, origin = csgraph.dijkstra(self._states, indices=all_sources, min_only=True, return_predecessors=True)
        best_state = times.reshape(-1, 4).argmin(axis=1) + 4 * np.arange(self._cell_of.size)
        origin_of_cell = origin[best_state]
        lookup = dict(zip(all_sources.tolist(), robot_of_state.tolist()))
        self._owner = np.array([lookup.get(int(o), -1) for o in origin_of_cell], dtype=np.int64)
        self._cells_now = cells
        return super().robot_actions(view)

    def _state_times(self, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Turn-weighted time to every state from the nearest of ``sources``, and predecessors
        (kept per ``sources``: a rollout replays the walker from the same cells many times)."""
        key = tuple(sources.tolist())
        tree = self._route_trees.get(key)
        if tree is None:
            if len(self._route_trees) >= self._max_route_trees:
                self._route_trees.clear()
            times, pred, _ = csgraph.dijkstra(self._states, indices=sources, min_only=True, return_predecessors=True)
            times.flags.writeable = False
            pred.flags.writeable = False
            tree = self._route_trees[key] = (times, pred)
        return tree

    def _plan_route(self, source_cell: int, uncovered: np.ndarray, claimed: set[int]) -> list[int]:
        """Fastest turn-weighted route (flat cells, source first) to the nearest unclaimed
        uncovered cell of the robot's region, else of the whole map."""
        robot = int(np.flatnonzero(self._cells_now == source_cell)[0])
        times, pred = self._state_times(self._robot_states(robot, source_cell))
        cell_times = times.reshape(-1, 4).min(axis=1)
        open_cells = uncovered.ravel()[self._cell_of] & np.isfinite(cell_times)
        if claimed:
            claimed_nodes = self._node_of[np.fromiter(claimed, dtype=np.int64)]
            open_cells[claimed_nodes[claimed_nodes >= 0]] = False
        for candidates in (
            open_cells & (self._owner == robot),
            open_cells,
            uncovered.ravel()[self._cell_of] & np.isfinite(cell_times),
        ):
            if candidates.any():
                break
        else:
            return []
        node = int(np.where(candidates, cell_times, np.inf).argmin())
        state = 4 * node + int(times[4 * node : 4 * node + 4].argmin())
        route = [state]
        while pred[route[-1]] >= 0:
            route.append(int(pred[route[-1]]))
        return [int(self._cell_of[s // 4]) for s in reversed(route)]
