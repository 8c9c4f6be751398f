"""What the robots know of the map when they sense it as they go (``sensing_radius``).

Each robot senses the cells within Chebyshev distance ``R`` of its cell (a ``(2R + 1)`` square
window, clipped to the map) at the start and after every step. With ``shared_map=True`` the team
shares one known map (the union of every robot's windows so far); with ``shared_map=False``
each robot keeps its own. A sensed cell is known as free or obstacle; every other cell of the map
is unknown. The map's shape is known from the start, so cells outside the map are never unknown.

:class:`KnownMap` keeps the known maps padded by ``pad`` cells (known, for the observation
windows' gathers): one window sensed is one slice assignment per robot per step.
"""

from __future__ import annotations

import numpy as np


def check_sensing(sensing_radius: object, shared_map: object) -> tuple[int | None, bool]:
    """The ``sensing_radius`` / ``shared_map`` keywords, checked: ``ValueError`` naming the keyword."""
    if sensing_radius is not None:
        if isinstance(sensing_radius, (bool, np.bool_)) or not isinstance(sensing_radius, (int, np.integer)):
            raise ValueError(f"sensing_radius must be None or an integer >= 0, got {sensing_radius!r}")
        if int(sensing_radius) < 0:
            raise ValueError(f"sensing_radius must be None or an integer >= 0, got {sensing_radius}")
        sensing_radius = int(sensing_radius)
    if not isinstance(shared_map, (bool, np.bool_)):
        raise ValueError(f"shared_map must be True or False, got {shared_map!r}")
    return sensing_radius, bool(shared_map)


class KnownMap:
    """The known cells of one episode: one map for the team (shared) or one per robot.

    Args:
        radius: The sensing radius ``R >= 0``.
        shared: One map for the whole team (else one per robot).
        n_robots: Robots of the team.

    Attributes:
        known_padded: ``(maps, rows + 2 pad, cols + 2 pad)`` bool, True where known (the padding
            is known: outside the map).
        unknown_padded: ``(maps, rows + 2 pad, cols + 2 pad)`` float32, ``1 - known_padded``
            (the ``unknown`` observation channel's layers).
        map_of: ``(n_robots,)`` the map index of each robot (all 0 when shared).
        obstacle_counts: ``(maps,)`` int64 known obstacle cells of the map per map (grows as
            obstacles are sensed: what the channels that read the known map refresh on).
    """

    def __init__(self, radius: int, shared: bool, n_robots: int) -> None:
        self.radius = radius
        self.shared = shared
        self.n_robots = n_robots
        self.n_maps = 1 if shared else n_robots
        self.map_of = np.zeros(n_robots, dtype=np.intp) if shared else np.arange(n_robots, dtype=np.intp)
        self.pad = 0
        self.known_padded = np.zeros((self.n_maps, 0, 0), dtype=bool)
        self.unknown_padded = np.zeros((self.n_maps, 0, 0), dtype=np.float32)
        self.obstacles = np.zeros((0, 0), dtype=bool)
        self.obstacle_counts = np.zeros(self.n_maps, dtype=np.int64)
        self._obstacles_padded = np.zeros((0, 0), dtype=bool)

    def reset(self, obstacles: np.ndarray, positions: np.ndarray, pad: int) -> None:
        """A new episode on a map of true ``obstacles`` (``(rows, cols)`` bool), the robots at
        ``positions`` (``(n, 2)`` row, col), known maps padded by ``pad``; senses the starts."""
        rows, cols = obstacles.shape
        self.pad = pad
        self.obstacles = obstacles
        self.known_padded = np.ones((self.n_maps, rows + 2 * pad, cols + 2 * pad), dtype=bool)
        self.known_padded[:, pad : pad + rows, pad : pad + cols] = False
        self.unknown_padded = (~self.known_padded).astype(np.float32)
        self._obstacles_padded = np.pad(obstacles, pad)
        self.obstacle_counts = np.zeros(self.n_maps, dtype=np.int64)
        self.sense(positions)

    @property
    def known(self) -> np.ndarray:
        """``(maps, rows, cols)`` bool view: the known cells of the map."""
        rows, cols = self.obstacles.shape
        p = self.pad
        return self.known_padded[:, p : p + rows, p : p + cols]

    def sense(self, positions: np.ndarray) -> None:
        """Mark the window of every robot at ``positions`` (``(n, 2)``) known on its map."""
        rows, cols = self.obstacles.shape
        r, p = self.radius, self.pad
        known, unknown, obstacles = self.known_padded, self.unknown_padded, self._obstacles_padded
        counts = self.obstacle_counts
        for k, (row, col) in zip(self.map_of.tolist(), np.asarray(positions).tolist()):
            rows_in = slice(p + max(row - r, 0), p + min(row + r + 1, rows))
            cols_in = slice(p + max(col - r, 0), p + min(col + r + 1, cols))
            window = (k, rows_in, cols_in)
            counts[k] += np.count_nonzero(obstacles[rows_in, cols_in] & ~known[window])
            known[window] = True
            unknown[window] = 0.0

    def known_obstacles(self, index: int) -> np.ndarray:
        """``(rows, cols)`` bool: the known obstacles of map ``index`` (all true obstacles); the
        obstacles of the map as believed with unknown cells assumed free."""
        return self.known[index] & self.obstacles

    def known_cells(self) -> np.ndarray:
        """``(maps,)`` int64: known cells of the map (free or obstacle) per map."""
        return self.known.sum(axis=(1, 2)).astype(np.int64)

    def frontier_cells(self) -> np.ndarray:
        """``(maps,)`` int64: known free cells with an unknown 4-neighbour on the map, per map."""
        known = self.known
        unknown = ~known
        near = np.zeros_like(known)
        near[:, 1:] |= unknown[:, :-1]
        near[:, :-1] |= unknown[:, 1:]
        near[:, :, 1:] |= unknown[:, :, :-1]
        near[:, :, :-1] |= unknown[:, :, 1:]
        return (near & known & ~self.obstacles).sum(axis=(1, 2)).astype(np.int64)


__all__ = ["KnownMap", "check_sensing"]
