"""The greedy frontier baseline: each robot heads for its nearest uncovered cell.

A classic reactive coverage strategy (nearest-frontier exploration, Yamauchi 1997, applied to
coverage): a robot next to an uncovered cell steps onto it (keeping its heading when it can,
else in the UF priority order up, left, down, right); otherwise it walks a shortest path to the
nearest uncovered cell that no other robot is heading for, recomputed when that target gets
covered or the robot is pushed off its path. A robot whose next cell is held by another robot
waits instead of bumping into it; one that has not moved for two steps in a row takes a random
move into a free, unoccupied cell, which breaks face-to-face deadlocks in corridors.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csgraph

from baselines.policy import EnvView, ScriptedPolicy
from coverage_envs.actions import ACTION_DELTAS
from coverage_envs.grid_graph import grid_graph


class GreedyPolicy(ScriptedPolicy):
    """Nearest-uncovered-cell walker with distinct targets per robot."""

    name = "greedy"

    def on_reset(self, view: EnvView) -> None:
        self._graph = grid_graph(view.grid_map.free)
        cols = view.grid_map.cols
        free_flat = np.flatnonzero(view.grid_map.free.ravel())
        self._node_of = np.full(view.grid_map.rows * cols, -1, dtype=np.int64)
        self._node_of[free_flat] = np.arange(free_flat.size)
        self._cell_of = free_flat
        self._reachable = view.grid_map.reachable_mask(view.starts)
        n = view.n_robots
        self._route: list[list[int]] = [[] for _ in range(n)]  # flat cell indices still to visit
        self._target = np.full(n, -1, dtype=np.int64)
        self._heading = np.zeros(n, dtype=np.int64)
        self._last_positions = view.positions.copy()
        self._last_actions = np.zeros(n, dtype=np.int64)
        self._stalled = np.zeros(n, dtype=np.int64)

    def robot_actions(self, view: EnvView) -> np.ndarray:
        grid = view.grid_map
        cols = grid.cols
        positions = view.positions
        uncovered = self._reachable & ~view.covered
        masks = view.action_masks().astype(bool)
        moved = (positions != self._last_positions).any(axis=1)
        self._stalled = np.where(moved, 0, self._stalled + 1)
        step_dirs = self._last_actions.copy()
        self._heading = np.where(moved, step_dirs, self._heading)

        actions = np.zeros(view.n_robots, dtype=np.int64)
        if not uncovered.any():
            self._remember(positions, actions)
            return actions
        claimed: set[int] = set()
        # Cells held now or already chosen as a target this step: moving there would be blocked.
        occupied = set((positions[:, 0] * cols + positions[:, 1]).tolist())
        for robot in range(view.n_robots):
            r, c = (int(v) for v in positions[robot])
            if self._stalled[robot] >= 2:
                options = [
                    a
                    for a in (1, 2, 3, 4)
                    if masks[robot, a]
                    and (r + int(ACTION_DELTAS[a, 0])) * cols + c + int(ACTION_DELTAS[a, 1]) not in occupied
                ]
                if options:
                    actions[robot] = int(self.rng.choice(options))
                    occupied.add(
                        (r + int(ACTION_DELTAS[actions[robot], 0])) * cols + c + int(ACTION_DELTAS[actions[robot], 1])
                    )
                    self._route[robot] = []
                continue
            # Adjacent uncovered cell: prefer the current heading, then UF priority order.
            order = [int(self._heading[robot])] if self._heading[robot] else []
            order += [a for a in (1, 2, 3, 4) if a not in order]
            step = None
            for a in order:
                nr, nc = r + int(ACTION_DELTAS[a, 0]), c + int(ACTION_DELTAS[a, 1])
                if masks[robot, a] and uncovered[nr, nc] and nr * cols + nc not in claimed | occupied:
                    step = a
                    claimed.add(nr * cols + nc)
                    occupied.add(nr * cols + nc)
                    break
            if step is not None:
                actions[robot] = step
                self._route[robot] = []
                continue
            route = self._route[robot]
            target = int(self._target[robot])
            on_route = bool(route) and route[0] == r * cols + c
            if not on_route or target < 0 or not uncovered.flat[target] or target in claimed:
                route = self._plan_route(r * cols + c, uncovered, claimed)
                self._route[robot] = route
                self._target[robot] = route[-1] if route else -1
            if len(route) >= 2:
                claimed.add(route[-1])
                nxt = route[1]
                if nxt in occupied:  # wait for the robot ahead rather than bump into it
                    continue
                occupied.add(nxt)
                d_row, d_col = nxt // cols - r, nxt % cols - c
                actions[robot] = 1 + [(-1, 0), (0, -1), (1, 0), (0, 1)].index((d_row, d_col))
                self._route[robot] = route[1:]
        self._remember(positions, actions)
        return actions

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
