"""A light, copyable copy of a coverage episode's state, stepped by the env's own rules.

:class:`RolloutSim` holds what a scripted walker reads (the robots' cells and headings, the
covered set, the action masks) and what a rollout scores (each robot's clock and its time at its
last move, ``T_i``), and steps it by the rules of :mod:`coverage_envs.step_rules` (the time and
heading tables, the collision rule of :func:`~coverage_envs.step_rules.sole_claimants`), so it
gives the same episode as :class:`~coverage_envs.coverage_core.CoverageCore` without observations,
rewards or history. :meth:`RolloutSim.copy` costs a few microseconds, so a policy can try a move
and play a base policy to the end of the episode from it (:mod:`baselines.greedy_rollout`).

It quacks like an env for :class:`~baselines.policy.EnvView` (``grid_map``, ``starts``,
``positions``, ``covered``, ``core.headings``, ``core.action_masks()``, ``config.t_s`` / ``t_t``),
so the greedy walkers act on it unchanged. Faults (``breakdowns`` / ``slip``) are not modelled.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from coverage_envs.actions import ACTION_DELTAS
from coverage_envs.grid_map import GridMap
from coverage_envs.step_rules import sole_claimants, step_tables


class _Layout:
    """Per-episode constants shared by a sim and its copies."""

    def __init__(self, grid_map: GridMap, reachable: np.ndarray, t_s: float, t_t: float) -> None:
        rows, cols = grid_map.shape
        self.grid_map = grid_map
        self.cols = cols
        self.free = grid_map.free.ravel().copy()
        self.reachable = reachable.ravel().copy()
        self.n_reachable = int(self.reachable.sum())
        # (rows * cols, 5) action mask of each cell, and each move's target (-1 off the map).
        r, c = np.divmod(np.arange(rows * cols), cols)
        self.target = np.full((rows * cols, 5), -1, dtype=np.int64)
        for a in range(5):
            nr, nc = r + ACTION_DELTAS[a, 0], c + ACTION_DELTAS[a, 1]
            inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
            target = np.where(inside, nr * cols + nc, -1)
            target[inside] = np.where(self.free[target[inside]], target[inside], -1)
            self.target[:, a] = target
        self.masks = (self.target >= 0).astype(np.uint8)
        self.target_list: list[list[int]] = self.target.tolist()
        times, headings = step_tables(t_s, t_t)
        self.time_list: list[float] = times.tolist()
        self.heading_list: list[int] = (headings // 5).tolist()
        self.config = SimpleNamespace(t_s=t_s, t_t=t_t)


class RolloutSim:
    """A coverage episode's state without observations (see the module docstring).

    Attributes:
        steps: Steps taken since the episode started.
        max_cycles: The episode's truncation step.
    """

    def __init__(self, layout: _Layout) -> None:
        self._layout = layout
        self.grid_map = layout.grid_map
        self.config = layout.config
        self.core = self
        self.starts: list[tuple[int, int]] = []

    @classmethod
    def from_env(cls, env: Any) -> RolloutSim:
        """A sim in the state of the coverage ``env`` (PettingZoo or Gym, or a
        :class:`~coverage_envs.coverage_core.CoverageCore`) now."""
        core = getattr(getattr(env, "unwrapped", env), "core", env)
        t_s, t_t = float(core.config.t_s), float(core.config.t_t)
        reachable = core.grid_map.reachable_mask(core.starts)
        sim = cls(_Layout(core.grid_map, reachable, t_s, t_t))
        sim.starts = [(int(r), int(c)) for r, c in core.starts]
        sim.sync(core)
        return sim

    def sync(self, core: Any) -> None:
        """Take the state of ``core`` (same episode) now: cells, headings, covered set, clocks."""
        layout = self._layout
        positions = np.asarray(core.positions, dtype=np.int64)
        self._pos: list[int] = (positions[:, 0] * layout.cols + positions[:, 1]).tolist()
        self._heading: list[int] = np.asarray(core.headings, dtype=np.int64).tolist()
        self._covered = np.asarray(core.covered, dtype=bool).ravel().copy()
        self.n_covered = int(np.count_nonzero(self._covered & layout.reachable))
        metrics = core.metrics()
        t_s, t_t = layout.config.t_s, layout.config.t_t
        self.steps = int(core.steps)
        self.max_cycles = int(core.max_cycles)
        self._last_move: list[float] = [float(t) for t in metrics["times"]]
        self._clock: list[float] = [self.steps * t_s + int(k) * (t_t - t_s) for k in metrics["turns"]]

    def copy(self) -> RolloutSim:
        """An independent copy of the state (the constants shared)."""
        other = RolloutSim.__new__(RolloutSim)
        other.__dict__.update(self.__dict__)
        other.core = other
        other._pos = list(self._pos)
        other._heading = list(self._heading)
        other._covered = self._covered.copy()
        other._last_move = list(self._last_move)
        other._clock = list(self._clock)
        return other

    # -- what EnvView reads ----------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """``(n_robots, 2)`` int64 ``(row, col)``."""
        return np.array([divmod(p, self._layout.cols) for p in self._pos], dtype=np.int64)

    @property
    def covered(self) -> np.ndarray:
        """``(rows, cols)`` bool covered cells (a view: do not write)."""
        return self._covered.reshape(self.grid_map.shape)

    @property
    def headings(self) -> np.ndarray:
        """``(n_robots,)`` int64 heading: 0 none, else the last move's action."""
        return np.array(self._heading, dtype=np.int64)

    def action_masks(self) -> np.ndarray:
        """``(n_robots, 5)`` uint8: 1 for stay and the moves that stay on the map and off obstacles."""
        return self._layout.masks[self._pos]

    # -- episode ---------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """Every reachable cell is covered, or the episode reached ``max_cycles``."""
        return self.n_covered >= self._layout.n_reachable or self.steps >= self.max_cycles

    @property
    def complete(self) -> bool:
        """Every reachable cell is covered."""
        return self.n_covered >= self._layout.n_reachable

    @property
    def uncovered_count(self) -> int:
        """Reachable cells still uncovered."""
        return self._layout.n_reachable - self.n_covered

    @property
    def times(self) -> list[float]:
        """Each robot's time at its last move, ``T_i`` (as :func:`~coverage_envs.metrics.compute_metrics`)."""
        return list(self._last_move)

    @property
    def cell_positions(self) -> tuple[int, ...]:
        """The robots' flat cells (``row * cols + col``)."""
        return tuple(self._pos)

    @property
    def state_key(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """The robots' flat cells and headings (with the covered set, the state a move leads to)."""
        return tuple(self._pos), tuple(self._heading)

    @property
    def snapshot(self) -> tuple[Any, ...]:
        """Everything a play from this state depends on (cells, headings, covered set, step count,
        clocks and last-move times), hashable: equal snapshots play the same episode ahead."""
        return (
            tuple(self._pos),
            tuple(self._heading),
            self._covered.tobytes(),
            self.steps,
            tuple(self._clock),
            tuple(self._last_move),
        )

    def step(self, actions: Any) -> None:
        """Advance every robot by one action (``0..4`` each), by the env's rules."""
        layout = self._layout
        pos = self._pos
        acts = [int(a) for a in actions]
        occupied = set(pos)
        target = [layout.target_list[p][a] for p, a in zip(pos, acts)]
        free = [t >= 0 and t not in occupied for t in target]
        wanted = [t if f else p for t, f, p in zip(target, free, pos)]
        if len(set(wanted)) == len(wanted):
            moved = free
        else:
            won = _sole(wanted)
            moved = [f and w for f, w in zip(free, won)]
        times, headings = layout.time_list, layout.heading_list
        covered = self._covered
        for robot, (a, m) in enumerate(zip(acts, moved)):
            index = 5 * self._heading[robot] + (a if m else 0)
            self._clock[robot] += times[index]
            if m:
                self._heading[robot] = headings[index]
                cell = wanted[robot]
                pos[robot] = cell
                self._last_move[robot] = self._clock[robot]
                if not covered[cell]:
                    covered[cell] = True
                    if layout.reachable[cell]:
                        self.n_covered += 1
        self.steps += 1


def _sole(wanted: list[int]) -> list[bool]:
    """Per robot: the only one wanting its cell (the collision rule of
    :func:`~coverage_envs.step_rules.sole_claimants`, on Python lists)."""
    size = max(wanted) + 1
    won = sole_claimants(
        np.array(wanted, dtype=np.intp),
        np.arange(len(wanted), dtype=np.intp),
        np.zeros(size, dtype=np.intp),
        np.zeros(size, dtype=bool),
    )
    return [bool(w) for w in won]
