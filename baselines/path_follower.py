"""A policy that walks precomputed per-robot paths, one cell per step."""

from __future__ import annotations

import numpy as np

from baselines.policy import EnvView, ScriptedPolicy
from coverage_envs.actions import ACTION_DELTAS, Action
from coverage_envs.grid_map import Cell


def path_actions(path: list[Cell] | np.ndarray) -> np.ndarray:
    """The actions that walk ``path`` (one per step; a repeated cell is a wait)."""
    array = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    delta = np.diff(array, axis=0)
    # Match each step against the action deltas: (L-1, 5) boolean table.
    match = (delta[:, None, :] == ACTION_DELTAS[None, :, :]).all(axis=2)
    if not match.any(axis=1).all():
        step = int(np.flatnonzero(~match.any(axis=1))[0])
        raise ValueError(
            f"path step {step} from {array[step].tolist()} to {array[step + 1].tolist()} is not a move"
        )
    return match.argmax(axis=1).astype(np.int64)


class PathFollowerPolicy(ScriptedPolicy):
    """Follows ``self.paths`` (set by :meth:`plan_paths`); stays once a path is done.

    A robot advances along its path only when the environment actually moved it, so a blocked
    move is retried on the next step instead of desynchronising the robot from its plan.
    """

    name = "path-follower"

    def __init__(self) -> None:
        super().__init__()
        self.paths: list[np.ndarray] = []
        self._actions: list[np.ndarray] = []
        self._index = np.zeros(0, dtype=np.int64)

    def plan_paths(self, view: EnvView) -> list[list[Cell]]:
        """One path per robot, each starting at the robot's start."""
        raise NotImplementedError

    def on_reset(self, view: EnvView) -> None:
        paths = self.plan_paths(view)
        if len(paths) != view.n_robots:
            raise ValueError(f"{self.name}: planned {len(paths)} paths for {view.n_robots} robots")
        self.paths = [np.asarray(p, dtype=np.int64).reshape(-1, 2) for p in paths]
        for robot, (path, start) in enumerate(zip(self.paths, view.starts)):
            if tuple(path[0]) != tuple(start):
                raise ValueError(
                    f"{self.name}: robot {robot}'s path starts at {path[0].tolist()}, not {start}"
                )
        self._actions = [path_actions(p) for p in self.paths]
        self._index = np.zeros(view.n_robots, dtype=np.int64)

    def robot_actions(self, view: EnvView) -> np.ndarray:
        positions = view.positions
        actions = np.full(view.n_robots, int(Action.STAY), dtype=np.int64)
        for robot, path in enumerate(self.paths):
            k = int(self._index[robot])
            # Advance past every step the robot has completed (a wait completes at once).
            while k + 1 < len(path) and (positions[robot] == path[k + 1]).all():
                k += 1
            self._index[robot] = k
            if k + 1 < len(path):
                actions[robot] = self._actions[robot][k]
        return actions
