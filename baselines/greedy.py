"""The greedy frontier baseline: each robot heads for its nearest uncovered cell.

A classic reactive coverage strategy (nearest-frontier exploration, Yamauchi 1997, applied to
coverage): a robot next to an uncovered cell steps onto it (keeping its heading when it can,
else in the UF priority order up, left, down, right); otherwise it walks a shortest path to the
nearest uncovered cell that no other robot is heading for, recomputed when that target gets
covered or the robot is pushed off its path. A robot whose next cell is held by another robot
waits instead of bumping into it; one that has not moved for two steps in a row takes a random
move into a free, unoccupied cell, which breaks face-to-face deadlocks in corridors.

On a map sensed as the robots go (``sensing_radius``) it is a frontier greedy: a robot's map is
what it knows (:meth:`~baselines.policy.EnvView.believed_obstacles`, unknown cells assumed free),
so its nearest "uncovered" cell is an uncovered known-free cell or an unknown one (the nearest
frontier). The map is rebuilt, and the routes dropped, when a new obstacle becomes known.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.sparse import csgraph

from baselines.policy import EnvView, ScriptedPolicy, SensingUse
from coverage_envs.actions import ACTION_DELTAS
from coverage_envs.grid_graph import grid_graph
from coverage_envs.grid_map import GridMap


class GreedyPolicy(ScriptedPolicy):
    """Nearest-uncovered-cell walker with distinct targets per robot."""

    name = "greedy"
    sensing_use: SensingUse = "online"

    def on_reset(self, view: EnvView) -> None:
        #: With sensing: per known map, (known obstacles seen, graph, node_of, cell_of, reachable).
        self._beliefs: dict[int, tuple[int, Any, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._use_map(view, view.grid_map.free, view.grid_map.reachable_mask(view.starts))
        n = view.n_robots
        self._route: list[list[int]] = [[] for _ in range(n)]  # flat cell indices still to visit
        self._target = np.full(n, -1, dtype=np.int64)
        self._heading = np.zeros(n, dtype=np.int64)
        self._last_positions = view.positions.copy()
        self._last_actions = np.zeros(n, dtype=np.int64)
        self._stalled = np.zeros(n, dtype=np.int64)

    def _use_map(self, view: EnvView, free: np.ndarray, reachable: np.ndarray) -> None:
        """Walk on the map of ``free`` cells, covering its ``reachable`` ones."""
        self._graph = grid_graph(free)
        cols = view.grid_map.cols
        free_flat = np.flatnonzero(free.ravel())
        self._node_of = np.full(view.grid_map.rows * cols, -1, dtype=np.int64)
        self._node_of[free_flat] = np.arange(free_flat.size)
        self._cell_of = free_flat
        self._reachable = reachable

    def _use_belief(self, view: EnvView, robot: int) -> None:
        """With sensing: walk on ``robot``'s known map (rebuilt when a new obstacle is known there;
        the routes of the robots on that map are dropped then)."""
        known = view.env.core.known_map
        index = int(known.map_of[robot])
        obstacles = view.believed_obstacles(robot)
        seen = int(np.count_nonzero(obstacles))
        belief = self._beliefs.get(index)
        if belief is None or belief[0] != seen:
            believed = GridMap(obstacles)
            self._use_map(view, believed.free, believed.reachable_mask([tuple(p) for p in view.positions.tolist()]))
            self._beliefs[index] = (seen, self._graph, self._node_of, self._cell_of, self._reachable)
            for other in np.flatnonzero(known.map_of == index):
                self._route[other] = []
        else:
            _, self._graph, self._node_of, self._cell_of, self._reachable = belief

    def memory(self) -> tuple[Any, ...]:
        """A copy of what this walker carries from step to step (routes, targets, headings, stall
        counts, its random generator's state): :meth:`restore` of it replays the same moves from
        the same state (a rollout plays the walker ahead from a copy, :mod:`baselines.greedy_rollout`)."""
        return (
            [list(route) for route in self._route],
            self._target.copy(),
            self._heading.copy(),
            self._last_positions.copy(),
            self._last_actions.copy(),
            self._stalled.copy(),
            self.rng.bit_generator.state,
        )

    def restore(self, memory: tuple[Any, ...]) -> None:
        """Take back a :meth:`memory` (copied again, so one memory can be restored many times)."""
        routes, target, heading, last_positions, last_actions, stalled, rng_state = memory
        self._route = [list(route) for route in routes]
        self._target = target.copy()
        self._heading = heading.copy()
        self._last_positions = last_positions.copy()
        self._last_actions = last_actions.copy()
        self._stalled = stalled.copy()
        self.rng.bit_generator.state = rng_state  # type: ignore[assignment]

    def _read_executed_moves(self, view: EnvView) -> None:
        """Take the robots' last moves from the env (its headings: the last move's action), not
        from this policy's last actions: the same when this policy drives, and the right ones when
        another policy chose the moves (a DAgger round: a student drives, this policy labels the
        states it reaches), so headings, turn costs and routes are the robots' real ones."""
        self._last_actions = np.asarray(view.env.core.headings, dtype=np.int64)

    def _read_env(self, view: EnvView) -> None:
        """What a step starts from: the robots' executed moves (:meth:`_read_executed_moves`) and,
        on a sensed map, robot 0's known map (the team's when shared, :meth:`_use_belief`)."""
        self._read_executed_moves(view)
        if view.sensing:
            self._use_belief(view, 0)

    def robot_actions(self, view: EnvView) -> np.ndarray:
        """One action per robot, in index order: a stalled robot unsticks, else it steps onto an
        adjacent uncovered cell, else it follows its route to the nearest unclaimed one."""
        self._read_env(view)
        cols = view.grid_map.cols
        positions = view.positions
        covered = view.covered
        sensing = view.sensing
        uncovered = self._reachable & ~covered
        masks = view.action_masks().astype(bool)
        moved = (positions != self._last_positions).any(axis=1)
        self._stalled = np.where(moved, 0, self._stalled + 1)
        self._heading = np.where(moved, self._last_actions, self._heading)
        actions = np.zeros(view.n_robots, dtype=np.int64)
        if uncovered.any():
            claimed: set[int] = set()
            # Cells held now or already chosen as a target this step: moving there would be blocked.
            occupied = set((positions[:, 0] * cols + positions[:, 1]).tolist())
            for robot in range(view.n_robots):
                if sensing and robot and not view.env.core.known_map.shared:
                    self._use_belief(view, robot)
                    uncovered = self._reachable & ~covered
                r, c = (int(v) for v in positions[robot])
                if self._stalled[robot] >= 2:
                    actions[robot] = self._unstick(robot, r * cols + c, cols, masks[robot], occupied)
                else:
                    actions[robot] = self._adjacent_step(
                        robot, r, c, cols, masks[robot], uncovered, claimed, occupied
                    ) or self._route_step(robot, r * cols + c, cols, uncovered, claimed, occupied)
        self._remember(positions, actions)
        return actions

    def _unstick(self, robot: int, cell: int, cols: int, mask: np.ndarray, occupied: set[int]) -> int:
        """A random move into a free, unoccupied cell (0 when there is none); drops the route."""
        deltas = [int(ACTION_DELTAS[a, 0]) * cols + int(ACTION_DELTAS[a, 1]) for a in range(5)]
        options = [a for a in (1, 2, 3, 4) if mask[a] and cell + deltas[a] not in occupied]
        if not options:
            return 0
        action = int(self.rng.choice(options))
        occupied.add(cell + deltas[action])
        self._route[robot] = []
        return action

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
        """A step onto an adjacent uncovered cell, the current heading first, then the UF
        priority order (0 when there is none); claims the cell and drops the route."""
        order = [int(self._heading[robot])] if self._heading[robot] else []
        order += [a for a in (1, 2, 3, 4) if a not in order]
        for a in order:
            nr, nc = r + int(ACTION_DELTAS[a, 0]), c + int(ACTION_DELTAS[a, 1])
            if mask[a] and uncovered[nr, nc] and nr * cols + nc not in claimed | occupied:
                claimed.add(nr * cols + nc)
                occupied.add(nr * cols + nc)
                self._route[robot] = []
                return a
        return 0

    def _route_step(
        self, robot: int, cell: int, cols: int, uncovered: np.ndarray, claimed: set[int], occupied: set[int]
    ) -> int:
        """The next move of the robot's route (replanned when it is off the route or its target
        is covered or claimed); 0 to wait for a robot ahead or when no uncovered cell is reachable."""
        route = self._route[robot]
        target = int(self._target[robot])
        on_route = bool(route) and route[0] == cell
        if not on_route or target < 0 or not uncovered.flat[target] or target in claimed:
            route = self._plan_route(cell, uncovered, claimed)
            self._route[robot] = route
            self._target[robot] = route[-1] if route else -1
        if len(route) < 2:
            return 0
        claimed.add(route[-1])
        nxt = route[1]
        if nxt in occupied:  # wait for the robot ahead rather than bump into it
            return 0
        occupied.add(nxt)
        self._route[robot] = route[1:]
        return 1 + [(-1, 0), (0, -1), (1, 0), (0, 1)].index((nxt // cols - cell // cols, nxt % cols - cell % cols))

    def _remember(self, positions: np.ndarray, actions: np.ndarray) -> None:
        self._last_positions = positions.copy()
        self._last_actions = actions.copy()

    def _plan_route(self, source_cell: int, uncovered: np.ndarray, claimed: set[int]) -> list[int]:
        """Shortest route (flat cells, source first) to the nearest unclaimed uncovered cell."""
        source = int(self._node_of[source_cell])
        dist, pred = csgraph.dijkstra(self._graph, indices=source, unweighted=True, return_predecessors=True)
        candidates = uncovered.ravel()[self._cell_of] & np.isfinite(dist)
        if claimed:
            claimed_nodes = self._node_of[np.fromiter(claimed, dtype=np.int64)]
            candidates[claimed_nodes[claimed_nodes >= 0]] = False
        if not candidates.any():
            candidates = uncovered.ravel()[self._cell_of] & np.isfinite(dist)
            if not candidates.any():
                return []
        masked = np.where(candidates, dist, np.inf)
        node = int(masked.argmin())
        route = [node]
        while route[-1] != source:
            route.append(int(pred[route[-1]]))
        return [int(self._cell_of[n]) for n in reversed(route)]
