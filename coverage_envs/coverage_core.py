"""The coverage engine: robots, time, collisions, coverage and observations, vectorised with numpy.

:class:`CoverageCore` knows nothing of PettingZoo or Gymnasium; the parallel env
(:mod:`coverage_envs.grid_coverage`) and the Gym env (:mod:`coverage_envs.gym_env`) are thin
adapters around it, and a vectorised adapter (an SB3 ``VecEnv``) can drive several cores
directly::

    core = CoverageCore(EnvConfig(map="room-32-32-4", n_robots=4))
    source = EpisodeSource(core.config)           # coverage_envs.episode_source
    core.reset(*source.draw(np.random.default_rng(0)))
    result = core.step(np.array([4, 4, 1, 0]))   # StepResult
    obs = core.observations()                     # (4, C, H, W) float32

Rules (Huang, Li and Zhao, Section 4.1; the same accounting as :mod:`coverage_envs.metrics`):

* Actions ``0 stay, 1 up, 2 left, 3 down, 4 right`` (up is ``row - 1``).
* **Collisions.** A move is *blocked* (the robot stays) when its target is an obstacle or off
  the map, when a robot stands on the target at the start of the step, or when another robot
  targets the same cell in the same step. The rule is applied once, to all robots at the same
  time, so it is deterministic and symmetric (robot indices never matter): two robots heading
  for one cell are both blocked; a swap is blocked (each target is held); a robot following
  another into the cell it leaves is blocked too (the cell is held at the start of the step).
  No two robots ever share a cell.
* **Time.** A robot's heading is its last move's direction (none at the start). A move costs
  ``t_s`` when it keeps the heading or is the first move, ``t_t`` after a 90-degree change and
  ``t_s + 2 (t_t - t_s)`` after a reversal; a wait or a blocked move costs ``t_s`` and keeps
  the heading. ``T_i`` (in :meth:`CoverageCore.metrics`) is the clock at the last move.
* **Coverage.** A cell is covered once a robot stands on it (starts included). The goal is
  every free cell 4-connected to at least one start ("reachable"); other free cells are
  reported as unreachable and not counted.
* **Episode end.** ``terminated`` when every reachable cell is covered; otherwise
  ``truncated`` once ``steps == max_cycles``. Stepping a finished episode raises.
* **Faults** (only with the ``breakdowns`` / ``slip`` keywords, :mod:`coverage_envs.faults`):
  before the pipeline, a broken robot's action and a slipped move become "stay" (a slip costs
  ``t_s``, a broken robot's step costs 0); after it, the robots due to break break, and the
  episode terminates when every *coverable* cell (reachable from a working robot through free
  cells not held by broken robots) is covered.

Layout: the map is padded by the view radius once per episode (``r`` cells of obstacle
around it), positions are flat indices into the padded map, so a move is one addition,
obstacle and wall checks are one gather and the observation windows of all robots are one
gather from a strided view of the padded layers. Cores with at most ``SCALAR_MAX_ROBOTS``
robots step with Python scalars instead of numpy calls (identical results, fewer microseconds);
both forms of the step call the rules written once in :mod:`coverage_envs.step_rules`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.lib.stride_tricks import as_strided

from coverage_envs.actions import ACTION_DELTAS
from coverage_envs.env_config import REWARD_COMPONENTS, EnvConfig
from coverage_envs.faults import FaultState, ReplayedFaults
from coverage_envs.grid_map import Cell, GridMap
from coverage_envs.metrics import compute_metrics
from coverage_envs.observation_features import ExtraChannels, extra_channel_names, window_view
from coverage_envs.reward_shaping import WorkShaping
from coverage_envs.sensing import KnownMap
from coverage_envs.step_rules import blocked_moves, robot_rewards, sole_claimants, step_tables, team_reward

#: Channels of an observation window, in order (see :meth:`CoverageCore.observations`).
LOCAL_CHANNELS: tuple[str, ...] = ("obstacle", "covered", "other_robots")
HEADING_CHANNELS: tuple[str, ...] = ("heading_up", "heading_left", "heading_down", "heading_right")
GLOBAL_CHANNELS: tuple[str, ...] = (
    "global_uncovered",
    "global_obstacle",
    "global_robots",
    "global_self",
)
#: The last channel with ``sensing_radius``: 1 on the window's unknown cells.
SENSING_CHANNELS: tuple[str, ...] = ("unknown",)
#: Channels of :meth:`CoverageCore.state`, each ``(rows, cols)``.
STATE_CHANNELS: tuple[str, ...] = ("obstacle", "covered", "robots")

_N_LOCAL = len(LOCAL_CHANNELS)
#: Cores with at most this many robots step with Python scalars (fewer numpy calls, each of which
#: costs a microsecond on tiny arrays); larger ones step vectorised. Both give identical results.
SCALAR_MAX_ROBOTS = 4
_HEADING_ONE_HOT = np.vstack([np.zeros((1, 4)), np.eye(4)]).astype(np.float32)  # (5, 4), row 0 = none


def observation_channels(config: EnvConfig) -> tuple[str, ...]:
    """Names of the observation channels for ``config``, in order (the optional ones of
    :mod:`coverage_envs.observation_features` last)."""
    base = LOCAL_CHANNELS + HEADING_CHANNELS + (GLOBAL_CHANNELS if config.global_context else ())
    return base + extra_channel_names(config) + (SENSING_CHANNELS if config.sensing else ())


def _one_hot_planes(window: int) -> np.ndarray:
    """``(w * w, w, w)`` float32 read-only view: plane ``b`` is 1 on flat cell ``b`` only (the
    ``global_self`` channel by block), made from one line of ``2 w^2 - 1`` floats, not ``w^4``:
    plane ``b`` is the ``w^2`` floats of the line starting ``b`` before its single 1."""
    area = window * window
    line = np.zeros(2 * area - 1, dtype=np.float32)
    line[area - 1] = 1.0
    item = line.itemsize
    return as_strided(line[area - 1 :], (area, window, window), (-item, window * item, item), writeable=False)


class _ListOrArray:
    """A :class:`StepResult` field given as a Python list or an array: read as an array of
    ``dtype``, converted (once) at its first read."""

    def __init__(self, dtype: type) -> None:
        self.dtype = dtype

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = f"_{name}"

    def __get__(self, result: object, owner: type | None = None) -> np.ndarray:
        value = getattr(result, self.slot)
        if isinstance(value, list):
            value = np.array(value, dtype=self.dtype)
            setattr(result, self.slot, value)
        return value


class StepResult:
    """What one :meth:`CoverageCore.step` did; every array is new (safe to keep).

    The per-robot terms may be given as Python lists (the scalar step); each becomes an array
    the first time it is read, and :meth:`per_robot_terms` reads them without arrays.

    Attributes:
        rewards: ``(n,)`` float64 weighted reward per robot (the team reward when ``team_reward``).
        newly_covered: ``(n,)`` bool, the robot covered a new cell.
        step_time: ``(n,)`` float64 time the robot spent (``t_s``, ``t_t`` or a reversal).
        blocked: ``(n,)`` bool, the robot tried to move and stayed.
        terminated: Every reachable free cell is covered.
        truncated: ``max_cycles`` was reached before that.
    """

    __slots__ = ("_blocked", "_newly_covered", "_rewards", "_step_time", "terminated", "truncated")

    rewards = _ListOrArray(np.float64)
    newly_covered = _ListOrArray(bool)
    step_time = _ListOrArray(np.float64)
    blocked = _ListOrArray(bool)

    def __init__(
        self,
        rewards: np.ndarray | list[float],
        newly_covered: np.ndarray | list[bool],
        step_time: np.ndarray | list[float],
        blocked: np.ndarray | list[bool],
        terminated: bool,
        truncated: bool,
    ) -> None:
        self._rewards = rewards
        self._newly_covered = newly_covered
        self._step_time = step_time
        self._blocked = blocked
        self.terminated = terminated
        self.truncated = truncated

    def per_robot_terms(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """Per robot, as Python floats: the rewards, then the unweighted coverage, time and
        collision terms (the first three columns of :attr:`components`)."""
        newly, blocked = self._newly_covered, self._blocked
        if isinstance(newly, list) and isinstance(blocked, list):
            floats = (0.0, 1.0)
            return (
                list(self._rewards),
                [floats[f] for f in newly],
                list(self._step_time),
                [floats[b] for b in blocked],
            )
        return (
            self.rewards.tolist(),
            self.newly_covered.astype(np.float64).tolist(),
            self.step_time.tolist(),
            self.blocked.astype(np.float64).tolist(),
        )

    @property
    def components(self) -> np.ndarray:
        """``(n, 4)`` float64 unweighted reward terms per robot, in ``REWARD_COMPONENTS`` order."""
        completion = np.full(len(self.rewards), float(self.terminated))
        return np.column_stack([self.newly_covered, self.step_time, self.blocked, completion]).astype(np.float64)

    @property
    def team_components(self) -> np.ndarray:
        """``(4,)`` float64 team terms: sums over robots, completion counted once."""
        return np.array(
            [
                np.count_nonzero(self.newly_covered),
                float(self.step_time.sum()),
                np.count_nonzero(self.blocked),
                float(self.terminated),
            ]
        )

    def __repr__(self) -> str:
        return (
            f"StepResult(rewards={self.rewards!r}, newly_covered={self.newly_covered!r}, "
            f"step_time={self.step_time!r}, blocked={self.blocked!r}, terminated={self.terminated}, "
            f"truncated={self.truncated})"
        )


class _MapLayout:
    """Per-map arrays that do not change during an episode (cached while the map is reused)."""

    def __init__(self, grid_map: GridMap, radius: int, window: int) -> None:
        rows, cols = grid_map.shape
        self.grid_map = grid_map
        self.padded_cols = cols + 2 * radius
        padded = np.ones((rows + 2 * radius, self.padded_cols), dtype=bool)
        padded[radius : radius + rows, radius : radius + cols] = grid_map.obstacles
        #: (Hp * Wp,) bool: obstacle or outside the map.
        self.wall = padded.ravel()
        #: (5,) flat index offset of each action.
        self.deltas = ACTION_DELTAS[:, 0] * self.padded_cols + ACTION_DELTAS[:, 1]
        #: (Hp * Wp, 5) action mask of a robot on each cell (moves into walls are 0); int8, the
        #: dtype gymnasium's ``Discrete.sample(mask)`` requires.
        masks = np.ones((self.wall.size, 5), dtype=np.int8)
        for action in range(1, 5):
            masks[:, action] = ~np.roll(self.wall, -int(self.deltas[action]))
        self.masks = masks
        # Global context: the map pooled to window x window blocks of block_rows x block_cols.
        self.block_rows = -(-rows // window)
        self.block_cols = -(-cols // window)
        self.block_area = float(self.block_rows * self.block_cols)
        grid_r, grid_c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
        block = (grid_r // self.block_rows) * window + grid_c // self.block_cols
        block_of = np.zeros(padded.shape, dtype=np.intp)
        block_of[radius : radius + rows, radius : radius + cols] = block
        #: (Hp * Wp,) block index of each padded cell (0 for padding, never read).
        self.block_of = block_of.ravel()
        outside = np.ones((window * self.block_rows, window * self.block_cols), dtype=np.float32)
        outside[:rows, :cols] = grid_map.obstacles
        #: (window * window,) float32 share of obstacle/outside cells per block.
        self.obstacle_density = self._pool(outside, window) / self.block_area

    def _pool(self, array: np.ndarray, window: int) -> np.ndarray:
        return array.reshape(window, self.block_rows, window, self.block_cols).sum(axis=(1, 3)).ravel()

    def pool_counts(self, mask: np.ndarray, window: int) -> np.ndarray:
        """``(window * window,)`` float32 count of ``mask`` cells per block."""
        canvas = np.zeros((window * self.block_rows, window * self.block_cols), dtype=np.float32)
        canvas[: mask.shape[0], : mask.shape[1]] = mask
        return self._pool(canvas, window).astype(np.float32)


class CoverageCore:
    """The vectorised engine of one multi-robot coverage episode at a time.

    Args:
        config: The options (map source, reward weights, radius, ...); ``reset`` takes the
            episode's map and starts explicitly, so the caller owns the RNG.

    Attributes:
        config: The :class:`EnvConfig` (``max_cycles`` may be overridden per episode through
            :attr:`max_cycles`).
        n_robots: Number of robots.
        window: Observation side ``2 * view_radius + 1``.
        n_channels: Observation channels (:func:`observation_channels`).
        max_cycles: Truncation step of the current episode.
        started: True once ``reset`` has run.
        steps: Steps taken in the current episode.
        n_reachable: Free cells reachable from the starts (the coverage denominator).
        n_covered: Reachable cells covered so far.
    """

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.n_robots = config.n_robots
        self.radius = config.view_radius
        self.window = config.window
        self.channels = observation_channels(config)
        self.n_channels = len(self.channels)
        self._extras = ExtraChannels(config) if extra_channel_names(config) else None
        self._n_extra = len(self._extras.names) if self._extras is not None else 0
        self._n_base = self.n_channels - self._n_extra - (len(SENSING_CHANNELS) if config.sensing else 0)
        #: With ``sensing_radius``: what the robots know of the map (:mod:`coverage_envs.sensing`).
        self.known_map: KnownMap | None = (
            KnownMap(config.sensing_radius, config.shared_map, self.n_robots)
            if config.sensing_radius is not None
            else None
        )
        self.max_cycles = config.max_cycles or 1
        self.steps = 0
        self.n_reachable = 0
        self.n_covered = 0
        self._layout: _MapLayout | None = None
        self._done = True
        self.started = False
        self._ids = np.arange(self.n_robots, dtype=np.intp)
        self._ids16 = self._ids.astype(np.int16)  # the dtype of the owner map
        # 5 * heading -> (4, 1, 1) one-hot heading planes, broadcast over the window.
        self._heading_planes = np.zeros((21, 4, 1, 1), dtype=np.float32)
        for h in range(1, 5):
            self._heading_planes[5 * h, h - 1] = 1.0
        self._weight_list = [float(w) for w in config.reward_weights]
        self._team = config.team_reward
        # 5 * heading (0 none, 1..4) + effective action (0 stay or blocked) -> time of the step
        # and 5 * heading after it (the time and heading rules, step_rules.step_tables).
        self._time_table, self._heading_table = step_tables(config.t_s, config.t_t)
        self._deltas = np.zeros(5, dtype=np.intp)  # action -> flat move offset (set by reset)
        self._self_planes = _one_hot_planes(self.window)
        self._scalar = self.n_robots <= SCALAR_MAX_ROBOTS
        self._time_list: list[float] = self._time_table.tolist()
        self._heading_table_list: list[int] = self._heading_table.tolist()
        self._faults = FaultState(config.breakdowns, config.slip, self.n_robots) if config.faults else None
        self._shaping = (
            WorkShaping(config.work_shaping, config.work_shaping_gamma, config.team_reward)
            if config.work_shaping
            else None
        )

    def replay_faults(self) -> ReplayedFaults:
        """From the next :meth:`reset` on, take the faults another env reports instead of drawing
        them (for a core that mirrors that env's episode): record them in the returned
        :class:`~coverage_envs.faults.ReplayedFaults` before each step (and before ``reset``)."""
        self._faults = ReplayedFaults(self.n_robots)
        return self._faults

    # -- episode ---------------------------------------------------------------------------
    def reset(self, grid_map: GridMap, starts: Sequence[Sequence[int]], rng: np.random.Generator | None = None) -> None:
        """Start an episode on ``grid_map`` with robots at ``starts`` (validated here); with fault
        keywords, the faults are drawn from ``rng`` (the env's ``np_random``; a fresh unseeded
        generator when ``None``)."""
        cells = grid_map.validate_starts(starts)
        if len(cells) != self.n_robots:
            raise ValueError(f"the core has {self.n_robots} robots but {len(cells)} starts were given")
        layout = self._layout
        if layout is None or layout.grid_map is not grid_map:
            self.config.check_fits(grid_map.shape, grid_map.n_free)
            layout = self._layout = _MapLayout(grid_map, self.radius, self.window)
        start = np.asarray(cells, dtype=np.intp)
        self._place_robots(layout, start)
        self._reset_coverage(layout, grid_map, cells, start)
        self._reset_history()
        if self._scalar:
            self._reset_scalar_mirrors()
        self._done = False
        self.started = True
        self.grid_map = grid_map
        self.starts: list[Cell] = cells
        if self.known_map is not None:
            self._reset_sensing(layout, grid_map, start)
        if self._extras is not None:
            self._extras.reset(self)
        if self._shaping is not None:
            self._shaping.reset(self)
        if self._faults is not None:
            self._faults.reset(rng if rng is not None else np.random.default_rng(), self.n_reachable, self.n_covered)
            self._broken_cell = np.zeros(layout.wall.size, dtype=bool)  # (Hp * Wp,) cells of broken robots
            self._break_down()

    def _place_robots(self, layout: _MapLayout, start: np.ndarray) -> None:
        """Robots on their ``(n, 2)`` start cells: positions, the local layers and the move scratch."""
        r, w = self.radius, self.window
        cols = layout.padded_cols
        self._wall = layout.wall
        self._deltas = layout.deltas
        self._pos = (start[:, 0] + r) * cols + start[:, 1] + r  # (n,) padded flat
        # (3, Hp * Wp) float32 local layers: obstacle/outside, covered, robots.
        layers = np.zeros((3, layout.wall.size), dtype=np.float32)
        layers[0] = layout.wall
        layers[1, self._pos] = 1.0
        layers[2, self._pos] = 1.0
        self._layers = layers
        self._covered = layers[1]
        self._robots = layers[2]
        # (Hp * Wp - span, 3, w, w) read-only strided view: entry p is the 3-layer window whose
        # top-left corner is padded flat index p, so a robot's window is entry pos - corner.
        self._windows = window_view(layers, cols, w)
        self._corner = r * cols + r
        self._open = ~layout.wall  # (Hp * Wp,) bool: no obstacle and no robot
        self._open[self._pos] = False
        self._owner = np.full(layout.wall.size, -1, dtype=np.int16)  # robot that covered each cell
        self._owner[self._pos] = self._ids
        self._claim = np.zeros(layout.wall.size, dtype=np.intp)  # scratch for contested targets
        self._contested = np.zeros(layout.wall.size, dtype=bool)  # scratch, all False between steps
        self._heading5 = np.zeros(self.n_robots, dtype=np.intp)  # 5 * heading (0 none, 1..4)

    def _reset_coverage(self, layout: _MapLayout, grid_map: GridMap, cells: list[Cell], start: np.ndarray) -> None:
        """The reachable cells (the goal), the starts covered, the pooled global channels."""
        w = self.window
        reachable = grid_map.reachable_mask(cells)
        self.n_reachable = int(reachable.sum())
        self.n_covered = len(cells)
        uncovered = reachable.copy()
        uncovered[start[:, 0], start[:, 1]] = False
        self._uncovered_counts = layout.pool_counts(uncovered, w)
        # (2, w, w) float32 global_uncovered (refreshed when coverage changed), global_obstacle.
        self._shared = np.zeros((2, w, w), dtype=np.float32)
        self._shared[1] = layout.obstacle_density.reshape(w, w)
        self._global_dirty = True
        self._block_of = layout.block_of
        self._inv_area = 1.0 / layout.block_area

    def _reset_sensing(self, layout: _MapLayout, grid_map: GridMap, start: np.ndarray) -> None:
        """The known maps (the starts' windows sensed), their window view and the pooled counts of
        the cells outside the map (obstacles in ``global_obstacle``, known from the start)."""
        assert self.known_map is not None
        known = self.known_map
        known.reset(grid_map.obstacles, start, self.radius)
        self._unknown_windows = window_view(
            known.unknown_padded.reshape(known.n_maps, -1), layout.padded_cols, self.window
        )
        w = self.window
        self._outside_counts = layout.obstacle_density * layout.block_area - layout.pool_counts(grid_map.obstacles, w)

    def _reset_history(self) -> None:
        """The episode's step budget and the position / action history (grown as needed)."""
        self.max_cycles = self.config.episode_max_cycles(self.n_reachable)
        self.steps = 0
        self._history = np.empty((min(self.max_cycles, 4096) + 1, self.n_robots), dtype=np.intp)
        self._history[0] = self._pos
        self._actions = np.empty((self._history.shape[0], self.n_robots), dtype=np.intp)

    def _reset_scalar_mirrors(self) -> None:
        """Python mirrors of the state the scalar step reads (the numpy arrays stay current)."""
        w = self.window
        self._pos_list: list[int] = self._pos.tolist()
        self._heading_list: list[int] = [0] * self.n_robots
        self._open_bytes = bytearray(self._open.tobytes())
        self._covered_bytes = bytearray(self._covered.astype(bool).tobytes())
        self._delta_list: list[int] = self._deltas.tolist()
        self._block_list: list[int] = self._block_of.tolist()
        # global_robots kept up to date as robots change blocks: counts and the plane.
        own = self._block_of[self._pos]
        self._robot_counts: list[int] = np.bincount(own, minlength=w * w).tolist()
        self._robot_plane = (np.bincount(own, minlength=w * w) * self._inv_area).astype(np.float32).reshape(w, w)

    # -- step pipeline ---------------------------------------------------------------------
    # One pipeline for every core: validate, move, turn, mark, finish. Each stage has two forms
    # side by side: with Python scalars for cores of at most SCALAR_MAX_ROBOTS robots (fewer numpy
    # calls, each a microsecond on tiny arrays) and vectorised for larger ones. The rules are not
    # written in the stages but once, in coverage_envs.step_rules, which both forms call; the
    # stages keep only the state up to date. Both forms give identical results
    # (tests/coverage_envs/test_env_fast_paths.py).
    def step(self, actions: np.ndarray) -> StepResult:
        """Advance every robot by one action.

        Args:
            actions: ``(n_robots,)`` integer array of actions ``0..4``.

        Raises:
            ValueError: when the shape, the dtype or a value is wrong.
            RuntimeError: when the episode has ended (call ``reset``).
        """
        acts = self._validate(actions)
        faults = self._faults
        if faults is not None:  # broken robots and slipped moves stay
            broken = faults.broken.copy()
            acts = faults.effective_actions(acts)
        if self._scalar:
            actions_list: list[int] = acts.tolist()
            moved_list, new_list = self._move_scalar(actions_list)
            time_list = self._turn_scalar(actions_list, moved_list)
            if faults is not None and broken.any():  # a broken robot's clock has stopped
                time_list = [0.0 if b else t for t, b in zip(time_list, broken.tolist())]
            newly_list = self._mark_scalar(new_list)
            result = self._finish_scalar(acts, actions_list, moved_list, newly_list, time_list)
        else:
            moved, new_pos = self._move(acts)
            step_time = self._turn(acts, moved)
            if faults is not None and broken.any():
                step_time[broken] = 0.0
            newly = self._mark(new_pos)
            result = self._finish(acts, moved, newly, step_time)
        if self.known_map is not None:  # sensing_radius: the robots sense their new windows
            self.known_map.sense(self.positions)
        if self._shaping is not None:  # work_shaping: the potential-based term on top
            terms = self._shaping.terms(self, result.newly_covered.tolist())
            result._rewards = result.rewards + np.asarray(terms)
        return result

    def _break_down(self) -> None:
        """Break the robots due to break now; recount the coverable cells if any did."""
        faults = self._faults
        assert faults is not None
        new = faults.break_down(self.steps)
        if new.any():
            self._broken_cell[self._pos[new]] = True
            faults.recount(self.grid_map, self.positions, self.covered, self.n_covered)

    def _validate(self, actions: np.ndarray) -> np.ndarray:
        """Check the action array and return it as intp."""
        if self._done:
            raise RuntimeError("the episode has ended (or never started): call reset() first")
        acts = np.asarray(actions)
        if acts.shape != (self.n_robots,):
            raise ValueError(f"expected {self.n_robots} actions (shape ({self.n_robots},)), got shape {acts.shape}")
        if acts.dtype.kind not in "iu":
            raise ValueError(f"actions must be integers 0..4, got dtype {acts.dtype}")
        acts = acts.astype(np.intp, copy=False)
        if self._scalar:
            in_range = 0 <= min(acts.tolist()) and max(acts.tolist()) <= 4
        else:
            try:
                in_range = len(np.bincount(acts, minlength=5)) == 5  # raises on negatives
            except ValueError:
                in_range = False
        if not in_range:
            bad = int(np.flatnonzero((acts < 0) | (acts > 4))[0])
            raise ValueError(f"robot_{bad}: action {int(acts[bad])} is outside 0..4 (Discrete(5))")
        return acts

    # Rule "collisions": a move needs a target with no obstacle and no robot at the start of the
    # step (a staying robot "targets" its own cell, which it holds); a target wanted by two robots
    # blocks both.
    def _move(self, acts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Resolve collisions and move the robots that may (vectorised)."""
        pos = self._pos
        target = pos + self._deltas[acts]
        free = self._open[target]
        moved = free & sole_claimants(np.where(free, target, pos), self._ids, self._claim, self._contested)
        if not np.count_nonzero(moved):
            return moved, pos
        new_pos = np.where(moved, target, pos)
        self._open[pos] = True
        self._open[new_pos] = False
        self._robots[pos] = 0.0
        self._robots[new_pos] = 1.0
        self._pos = new_pos
        return moved, new_pos

    def _move_scalar(self, actions: list[int]) -> tuple[list[bool], list[int]]:
        """:meth:`_move` with Python scalars (and the ``global_robots`` plane kept current)."""
        pos = self._pos_list
        opened = self._open_bytes
        target = [p + d for p, d in zip(pos, map(self._delta_list.__getitem__, actions))]
        free = [opened[t] == 1 for t in target]
        wanted = [t if f else p for t, f, p in zip(target, free, pos)]
        if len(set(wanted)) == len(wanted):  # no cell claimed twice: every free target is the robot's
            moved = free
        else:
            sole = sole_claimants(np.array(wanted, dtype=np.intp), self._ids, self._claim, self._contested)
            moved = [f and s for f, s in zip(free, sole.tolist())]
        if not any(moved):
            return moved, pos
        new = [t if m else p for t, m, p in zip(target, moved, pos)]
        robots = self._robots
        for old, m in zip(pos, moved):
            if m:
                opened[old] = 1
                robots[old] = 0.0
        blocks = self._block_list
        counts, plane, inv_area = self._robot_counts, self._robot_plane.reshape(-1), self._inv_area
        for old, cell, m in zip(pos, new, moved):
            if m:
                opened[cell] = 0
                robots[cell] = 1.0
                before, after = blocks[old], blocks[cell]
                if before != after:
                    counts[before] -= 1
                    counts[after] += 1
                    plane[before] = counts[before] * inv_area
                    plane[after] = counts[after] * inv_area
        self._pos_list = new
        self._pos = np.array(new, dtype=np.intp)
        return moved, new

    # Rules "time" and "heading": the step_tables entries of (heading, effective action), a
    # blocked move counting as a wait.
    def _turn(self, acts: np.ndarray, moved: np.ndarray) -> np.ndarray:
        """Time of the step per robot; moved robots take the move's heading (vectorised)."""
        index = self._heading5 + acts * moved
        self._heading5 = self._heading_table[index]
        return self._time_table[index]

    def _turn_scalar(self, actions: list[int], moved: list[bool]) -> list[float]:
        """:meth:`_turn` with Python scalars."""
        index = [h + a * m for h, a, m in zip(self._heading_list, actions, moved)]
        if any(moved):
            heading = self._heading_table_list
            self._heading_list = [heading[i] for i in index]
            self._heading5 = np.array(self._heading_list, dtype=np.intp)
        times = self._time_list
        return [times[i] for i in index]

    # Rule "coverage": a robot covers the cell it stands on after the move.
    def _mark(self, pos: np.ndarray) -> np.ndarray:
        """Cover the robots' cells; return which robots covered a new one (vectorised)."""
        newly = self._covered[pos] == 0.0
        count = int(np.count_nonzero(newly))
        if count:
            cells = pos[newly]
            self._covered[cells] = 1.0
            self._owner[cells] = self._ids16[newly]
            blocks = self._block_of[cells]
            if count == 1:
                self._uncovered_counts[blocks] -= 1.0
            else:
                self._uncovered_counts -= np.bincount(blocks, minlength=self._uncovered_counts.size)
            self.n_covered += count
            self._global_dirty = True
        return newly

    def _mark_scalar(self, new: list[int]) -> list[bool]:
        """:meth:`_mark` with Python scalars."""
        covered = self._covered_bytes
        newly = [not covered[cell] for cell in new]
        if any(newly):
            blocks = self._block_list
            for robot, (cell, fresh) in enumerate(zip(new, newly)):
                if fresh:
                    covered[cell] = 1
                    self._covered[cell] = 1.0
                    self._owner[cell] = robot
                    self._uncovered_counts[blocks[cell]] -= 1.0
                    self.n_covered += 1
            self._global_dirty = True
        return newly

    # Rule "rewards": the weighted terms per robot (or the team's sums, completion once); a
    # blocked move is an action other than stay that did not move.
    def _finish(self, acts: np.ndarray, moved: np.ndarray, newly: np.ndarray, step_time: np.ndarray) -> StepResult:
        """Record the step, compute the rewards and the episode flags (vectorised)."""
        terminated, truncated = self._record(acts)
        blocked = blocked_moves(acts, moved)
        weights = self._weight_list
        if self._team:
            n_newly, n_blocked = int(np.count_nonzero(newly)), int(np.count_nonzero(blocked))
            team = team_reward(weights, n_newly, float(step_time.sum()), n_blocked, terminated)
            rewards = np.full(self.n_robots, team)
        else:
            rewards = robot_rewards(weights, step_time, newly, blocked, terminated)
        return StepResult(rewards, newly, step_time, blocked, terminated, truncated)

    def _finish_scalar(
        self, acts: np.ndarray, actions: list[int], moved: list[bool], newly: list[bool], step_time: list[float]
    ) -> StepResult:
        """:meth:`_finish` with Python scalars: the same float operations, in the same order."""
        terminated, truncated = self._record(acts)
        blocked: list[bool] = [blocked_moves(a, m) for a, m in zip(actions, moved)]
        weights = self._weight_list
        if self._team:
            rewards = [team_reward(weights, sum(newly), sum(step_time), sum(blocked), terminated)] * len(actions)
        else:
            rewards = [robot_rewards(weights, t, f, b, terminated) for t, f, b in zip(step_time, newly, blocked)]
        return StepResult(rewards, newly, step_time, blocked, terminated, truncated)

    def _record(self, acts: np.ndarray) -> tuple[bool, bool]:
        """Count the step, append the positions and actions to the history; the episode flags."""
        self.steps += 1
        steps = self.steps
        if steps >= self._history.shape[0]:
            self._grow_history()
        self._history[steps] = self._pos
        self._actions[steps - 1] = acts
        if self._faults is None:
            terminated = self.n_covered >= self.n_reachable
        else:
            self._break_down()
            terminated = self._faults.uncovered(self.n_covered) <= 0
        truncated = not terminated and steps >= self.max_cycles
        self._done = terminated or truncated
        return terminated, truncated

    def _grow_history(self) -> None:
        size = self._history.shape[0]
        self._history = np.concatenate([self._history, np.empty_like(self._history[:size])])
        self._actions = np.concatenate([self._actions, np.empty_like(self._actions[:size])])

    # -- views -----------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """True once the episode terminated or truncated (and before the first reset)."""
        return self._done

    def observations(self) -> np.ndarray:
        """A new ``(n_robots, C, window, window)`` float32 array, one egocentric view per robot.

        Channels (``observation_channels(config)``), each a ``window x window`` plane, row 0 the
        top (``row - view_radius``) and the robot at the centre:

        * 0 ``obstacle``: obstacle or outside the map; 1 ``covered``; 2 ``other_robots``
          (the robot itself is not marked). These equal a crop of :meth:`state` padded by the
          radius (obstacle padding 1, others 0).
        * 3-6 ``heading_up/left/down/right``: constant planes, one-hot heading (all 0 before
          the first move).
        * with ``global_context``, the whole map pooled to ``window x window`` blocks of
          ``ceil(rows / window) x ceil(cols / window)`` cells (blocks past the map's edge count
          as obstacle): 7 ``global_uncovered`` (share of the block's cells that are reachable and
          uncovered), 8 ``global_obstacle`` (share blocked or outside), 9 ``global_robots``
          (share holding a robot, this one included), 10 ``global_self`` (1 on the robot's own
          block).
        """
        n, w, r = self.n_robots, self.window, self.radius
        out = np.empty((n, self.n_channels, w, w), dtype=np.float32)
        pos = self._pos
        out[:, :_N_LOCAL] = self._windows[pos - self._corner]
        out[:, 2, r, r] = 0.0
        out[:, _N_LOCAL : _N_LOCAL + 4] = self._heading_planes[self._heading5]
        if self.config.global_context:
            if self._global_dirty:
                self._shared[0] = (self._uncovered_counts * self._inv_area).reshape(w, w)
                self._global_dirty = False
            own = self._block_of[pos]
            out[:, _N_LOCAL + 4 : _N_LOCAL + 6] = self._shared
            if self._scalar:
                out[:, _N_LOCAL + 6] = self._robot_plane
            else:
                out[:, _N_LOCAL + 6] = (np.bincount(own, minlength=w * w) * self._inv_area).reshape(w, w)
            out[:, _N_LOCAL + 7] = self._self_planes[own]
        if self._extras is not None:
            self._extras.fill(self, out[:, self._n_base : self._n_base + self._n_extra])
        if self.known_map is not None:
            self._observe_known(out)
        return out

    def _observe_known(self, out: np.ndarray) -> None:
        """With ``sensing_radius``: the map channels of ``out`` limited to what each robot knows
        (unknown cells assumed free) and the last channel ``unknown``."""
        known = self.known_map
        assert known is not None
        map_of = known.map_of
        unknown = self._unknown_windows[self._pos - self._corner, map_of]  # (n, w, w)
        out[:, 0] *= 1.0 - unknown
        out[:, -1] = unknown
        if self.config.global_context:
            assert self._layout is not None
            w, layout = self.window, self._layout
            covered = self.covered
            planes = np.empty((known.n_maps, 2, w, w), dtype=np.float32)
            for k in range(known.n_maps):
                obstacles = known.known_obstacles(k)
                planes[k, 0] = (layout.pool_counts(~obstacles & ~covered, w) * self._inv_area).reshape(w, w)
                planes[k, 1] = ((layout.pool_counts(obstacles, w) + self._outside_counts) * self._inv_area).reshape(
                    w, w
                )
            out[:, _N_LOCAL + 4 : _N_LOCAL + 6] = planes[map_of]

    def known_cells(self) -> np.ndarray:
        """``(n_robots,)`` int64: cells of the map the robot knows (its team's with ``shared_map``);
        every cell without ``sensing_radius``."""
        if self.known_map is None:
            return np.full(self.n_robots, self.grid_map.obstacles.size, dtype=np.int64)
        return self.known_map.known_cells()[self.known_map.map_of]

    def frontier_cells(self) -> np.ndarray:
        """``(n_robots,)`` int64: known free cells next to an unknown cell, on the robot's known map
        (0 without ``sensing_radius``)."""
        if self.known_map is None:
            return np.zeros(self.n_robots, dtype=np.int64)
        return self.known_map.frontier_cells()[self.known_map.map_of]

    def last_blocked(self) -> np.ndarray:
        """``(n_robots,)`` bool: the robot's last action was a move that was blocked."""
        steps = self.steps
        if not steps:
            return np.zeros(self.n_robots, dtype=bool)
        return (self._actions[steps - 1] != 0) & (self._history[steps] == self._history[steps - 1])

    def action_masks(self) -> np.ndarray:
        """A new ``(n_robots, 5)`` int8 array: 1 for stay and for moves not into an obstacle or wall
        (with faults, nor into a broken robot's cell; a broken robot may only stay)."""
        masks = self._masks_table()[self._pos]
        faults = self._faults
        if faults is not None and faults.broken.any():
            into_broken = self._broken_cell[self._pos[:, None] + self._deltas[1:]]
            masks[:, 1:] &= ~into_broken
            masks[faults.broken, 1:] = 0
        return masks

    @property
    def broken(self) -> np.ndarray:
        """``(n_robots,)`` bool: the robot has broken down (always False without fault keywords)."""
        if self._faults is None:
            return np.zeros(self.n_robots, dtype=bool)
        return self._faults.broken.copy()

    @property
    def slipped(self) -> np.ndarray:
        """``(n_robots,)`` bool: the robot's move in the last step slipped (did not happen)."""
        if self._faults is None:
            return np.zeros(self.n_robots, dtype=bool)
        return self._faults.slipped.copy()

    @property
    def coverable_cells(self) -> int:
        """Free cells reachable from a working robot through cells not held by broken robots
        (the reachable cells without fault keywords)."""
        return self.n_reachable if self._faults is None else self._faults.n_coverable

    def _masks_table(self) -> np.ndarray:
        assert self._layout is not None
        return self._layout.masks

    def state(self) -> np.ndarray:
        """A new ``(3, rows, cols)`` float32 array: obstacles, covered cells, robots."""
        assert self._layout is not None
        rows, cols = self.grid_map.shape
        r = self.radius
        layers = self._layers.reshape(3, -1, self._layout.padded_cols)
        return layers[:, r : r + rows, r : r + cols].copy()

    # -- episode accessors -----------------------------------------------------------------
    def _unpad(self, flat: np.ndarray) -> np.ndarray:
        assert self._layout is not None
        cols = self._layout.padded_cols
        return np.stack([flat // cols - self.radius, flat % cols - self.radius], axis=-1)

    @property
    def positions(self) -> np.ndarray:
        """``(n_robots, 2)`` int64 ``(row, col)`` of each robot (a copy)."""
        return self._unpad(self._pos).astype(np.int64)

    @property
    def headings(self) -> np.ndarray:
        """``(n_robots,)`` int64 heading: 0 none, else the last move's action (1 up .. 4 right)."""
        return (self._heading5 // 5).astype(np.int64)

    @property
    def covered(self) -> np.ndarray:
        """``(rows, cols)`` bool mask of covered cells (a copy)."""
        return self.state()[1].astype(bool)

    @property
    def covered_by(self) -> np.ndarray:
        """``(rows, cols)`` int16: the robot that covered each cell first, -1 if none."""
        assert self._layout is not None
        rows, cols = self.grid_map.shape
        r = self.radius
        return self._owner.reshape(-1, self._layout.padded_cols)[r : r + rows, r : r + cols].copy()

    @property
    def coverage_rate(self) -> float:
        """Covered share of the reachable free cells."""
        return self.n_covered / self.n_reachable if self.n_reachable else 1.0

    @property
    def history(self) -> np.ndarray:
        """``(steps + 1, n_robots, 2)`` int64 ``(row, col)`` of every robot after each step."""
        return self._unpad(self._history[: self.steps + 1]).astype(np.int64)

    @property
    def trajectories(self) -> list[list[Cell]]:
        """Per robot, the ``(row, col)`` after every step, starting with the start."""
        hist = self.history
        return [list(zip(hist[:, i, 0].tolist(), hist[:, i, 1].tolist())) for i in range(self.n_robots)]

    @property
    def collisions(self) -> int:
        """Blocked moves so far (all robots)."""
        acts = self._actions[: self.steps]
        stayed = self._history[1 : self.steps + 1] == self._history[: self.steps]
        return int(np.count_nonzero((acts != 0) & stayed))

    def metrics(self) -> dict[str, object]:
        """:func:`~coverage_envs.metrics.compute_metrics` of the episode so far."""
        hist = self.history
        metrics = compute_metrics(
            [hist[:, i] for i in range(self.n_robots)],  # (steps + 1, 2) arrays: the trajectories
            self.grid_map,
            t_s=self.config.t_s,
            t_t=self.config.t_t,
            steps=self.steps,
            collisions=self.collisions,
        )
        faults = self._faults
        if faults is not None:  # only with fault keywords: the published metrics keep their keys
            coverable = faults.n_coverable
            metrics["coverable_cells"] = coverable
            metrics["coverable_rate"] = (coverable - faults.uncovered(self.n_covered)) / coverable if coverable else 1.0
        return metrics


__all__ = [
    "GLOBAL_CHANNELS",
    "HEADING_CHANNELS",
    "LOCAL_CHANNELS",
    "REWARD_COMPONENTS",
    "STATE_CHANNELS",
    "CoverageCore",
    "StepResult",
    "observation_channels",
]
