"""The configuration shared by the coverage environments and their engine.

:class:`EnvConfig` is a frozen dataclass checked in ``__post_init__``: every keyword argument of
``grid_coverage_v0.parallel_env(...)`` and ``gym.make("GridCoverage-v0", ...)`` is one of its
fields, so a bad value fails when the environment is built, with a message naming the field.
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Literal

import numpy as np

from coverage_envs.faults import check_breakdowns, check_slip
from coverage_envs.grid_map import GridMap, as_cell
from coverage_envs.map_generators import generator_from_spec
from coverage_envs.metrics import MAX_STEP_TIME, check_number
from coverage_envs.sensing import check_sensing
from coverage_envs.starts import START_MODES

MapGenerator = Callable[[np.random.Generator], GridMap]
RenderMode = Literal["human", "rgb_array", "ansi"]
ObsLayout = Literal["channels_first", "channels_last", "flat"]

#: Values of ``obs_layout``.
OBS_LAYOUTS: tuple[str, ...] = ("channels_first", "channels_last", "flat")

#: The on/off keywords of the extra observation channels and formats (all off by default).
BOOL_OBSERVATION_KEYWORDS: tuple[str, ...] = (
    "work_distance",
    "work_relative",
    "region_distance",
    "teammates",
    "teammates_ahead",
    "last_blocked",
    "action_mask_in_obs",
)

#: Every keyword that shapes what a policy sees: a model trained with some values needs the same
#: ones back (:meth:`EnvConfig.observation_kwargs`); of ``sensing_radius`` only whether it is set
#: (the ``unknown`` channel and the known-map channels), any radius plays a sensed model
#: (:func:`same_observations`).
OBSERVATION_KEYWORDS: tuple[str, ...] = (
    "view_radius",
    "global_context",
    "work_distance",
    "work_relative",
    "region_distance",
    "pooled_scales",
    "teammates",
    "teammates_ahead",
    "last_blocked",
    "obs_layout",
    "action_mask_in_obs",
    "sensing_radius",
)

def same_observations(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Two observation settings (:meth:`EnvConfig.observation_kwargs`) give the same channels:
    equal keywords, except that two sensing radii count as the same (a model trained on sensed
    maps plays at any radius; a radius and ``None`` differ)."""

    def key(settings: dict[str, Any]) -> dict[str, Any]:
        return {**settings, "sensing_radius": settings.get("sensing_radius") is not None}

    return key(a) == key(b)


#: At most this many ``pooled_scales``, each at most ``max(rows, cols)`` of the map, or this
#: value on smaller maps.
MAX_POOLED_SCALES = 4
POOLED_SCALE_FLOOR = 9

#: Render modes of every environment in this package.
RENDER_MODES: tuple[str, ...] = ("human", "rgb_array", "ansi")

#: Generator used when neither ``map`` nor ``generator`` is given (a new map every episode).
DEFAULT_GENERATOR = "random-16-16-10"

#: Robots when neither ``n_robots`` nor an explicit ``starts`` list is given (the paper uses 3-5).
DEFAULT_N_ROBOTS = 3

#: With ``max_cycles=None`` an episode truncates after
#: ``max(ceil(MAX_CYCLES_FACTOR * reachable_cells / n_robots), 2 * reachable_cells)`` steps.
MAX_CYCLES_FACTOR = 4.0

#: Names of the reward terms, in the column order of ``StepResult.components``; each term is
#: multiplied by the :class:`EnvConfig` field of the same name (HighwayEnv style).
REWARD_COMPONENTS: tuple[str, ...] = ("coverage_reward", "time_reward", "collision_reward", "completion_reward")

#: Largest magnitude of a reward weight (larger ones overflow an episode's reward sums).
MAX_REWARD_WEIGHT = 1e6

#: ``view_radius`` is accepted up to ``max(rows, cols)`` of the map (a window that wide sees the
#: whole map from any cell), and always up to this value (the default), on any map.
VIEW_RADIUS_FLOOR = 5


def _check_int(name: str, value: object, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {value}")
    return int(value)


def _check_scales(value: object) -> tuple[int, ...]:
    """``pooled_scales`` as a tuple of distinct odd ints >= 3 (a list, e.g. from JSON, is fine)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list)):
        raise ValueError(f"pooled_scales must be a tuple of odd block sizes such as (3, 9), got {value!r}")
    scales = tuple(_check_int("pooled_scales", s, 3) for s in value)
    if any(s % 2 == 0 for s in scales):
        raise ValueError(f"pooled_scales must be odd (a block centred on the robot), got {scales}")
    if len(set(scales)) != len(scales) or len(scales) > MAX_POOLED_SCALES:
        raise ValueError(f"pooled_scales must be at most {MAX_POOLED_SCALES} distinct sizes, got {scales}")
    return scales


@dataclass(frozen=True)
class EnvConfig:
    """Every option of the coverage environments (all keyword arguments of the env constructors).

    Attributes:
        map: A fixed map for every episode: a bundled map name (``"room-32-32-4"``), a file
            path (MovingAI ``.map``, ASCII, ``.npy``) or a :class:`GridMap`. Exclusive with
            ``generator``.
        generator: A new map each episode, drawn from the env's ``np_random``: a callable
            ``rng -> GridMap`` or a spec string for
            :func:`~coverage_envs.map_generators.generator_from_spec` (``"random-16-16-10"``).
            Every map it makes must have the same shape (the state space depends on it). When
            neither ``map`` nor ``generator`` is given, ``DEFAULT_GENERATOR`` is used.
        n_robots: Number of robots, agents ``robot_0 .. robot_{n-1}``. Defaults to the length
            of an explicit ``starts`` list, else ``DEFAULT_N_ROBOTS``.
        starts: ``"spread"`` (spread over the largest free component, the paper's set-up),
            ``"random"`` (distinct uniform cells), or an explicit list of ``(row, col)`` cells.
            The named modes draw new starts every episode from the env's ``np_random``.
        max_cycles: Steps after which every agent truncates. ``None`` scales with the map:
            ``max(ceil(MAX_CYCLES_FACTOR * reachable_cells / n_robots), 2 * reachable_cells)``:
            four times the steps a perfectly balanced team without turns would need, and never
            less than a depth-first tour of the whole reachable space (at most
            ``2 * reachable_cells`` moves), so a complete plan always fits, even when robots
            boxed in by others leave one robot to cover nearly everything.
        render_mode: ``None``, ``"human"`` (pygame window), ``"rgb_array"`` or ``"ansi"``.
        t_s: Time of a straight move, of a robot's first move and of a wait or blocked move;
            positive, at most ``MAX_STEP_TIME`` (1e6).
        t_t: Time of a 90-degree turn and a move; a reversal costs ``t_s + 2 (t_t - t_s)``.
            Must be at least ``t_s`` (and at most 1e6).
        view_radius: Radius ``r`` of the egocentric window; observations are
            ``(2r + 1) x (2r + 1)`` per channel. At least 1, at most ``max(rows, cols)`` of the
            map (that window sees the whole map from any cell), or 5 on smaller maps.
        global_context: Add four channels with the whole map pooled to the window size
            (uncovered cells, obstacles, robots, own position), so a policy can find
            uncovered cells beyond the window.
        team_reward: Give every agent the team reward (the weighted sum of the team's terms:
            cells covered by anyone, time spent by everyone, all blocked moves, completion once)
            instead of its own.
        coverage_reward: Weight of ``coverage_reward``: 1 per cell this robot newly covers.
        time_reward: Weight of ``time_reward``: the time this robot spent this step (``t_s``,
            ``t_t`` or the reversal cost), so turns cost more than straight moves.
        collision_reward: Weight of ``collision_reward``: 1 when this robot's move was blocked.
        completion_reward: Weight of ``completion_reward``: 1 for every robot at the step when
            every reachable free cell is covered.
        render_tile_size: Pixels per cell side in ``rgb_array`` and ``human`` rendering.
        work_distance: Add the ``work_distance`` channel: per window cell, the BFS distance
            (4-connected, over free cells, through the whole map) to the nearest reachable
            uncovered cell, as ``min(d, rows + cols) / (rows + cols)``; 1 on obstacles, outside
            the map and where no uncovered cell can be reached.
        work_relative: Add the ``work_relative`` channel (after ``work_distance``): the same BFS
            distance ``d`` to the nearest reachable uncovered cell, relative to the robot's own
            cell and scaled by the view radius ``r``, ``clip(d(cell) - d(own), -r, r) / r``, so
            the neighbour one step closer to work reads ``-1 / r`` however far the work is; 1 on
            obstacles, outside the map and where no uncovered cell can be reached (the whole
            window when none can be reached from the robot's cell).
        region_distance: Add the ``region_distance`` channel (after ``work_distance`` and
            ``work_relative``): as ``work_distance``, to the nearest uncovered cell of this robot's balanced work region
            (:func:`coverage_envs.work_regions.balanced_owner`, recomputed every step from the
            robots' cells and headings and the covered set; the regions the ``greedy-sweep``
            teacher routes in), or to the nearest uncovered cell anywhere when its region has none.
        pooled_scales: Odd block sizes ``s >= 3`` (at most 4, distinct, each at most
            ``max(rows, cols)`` of the map, or 9): per scale three channels ``pooled{s}_obstacle``,
            ``pooled{s}_uncovered``, ``pooled{s}_robots``, the window's ``w x w`` pixels each
            an ``s x s`` block centred on the robot's cell plus ``s`` times the pixel's offset
            (so the view spans ``s w`` cells), holding the block's share of obstacle/outside
            cells, of reachable uncovered cells and of other robots.
        teammates: Add five channels: ``teammates`` (share of the other robots on each window
            cell; a robot outside the window is drawn on the window's edge, each coordinate
            clipped to the window) and ``teammate_heading_up/left/down/right`` (the same, per
            heading of those robots).
        teammates_ahead: Add the channel ``teammates_ahead``: as ``teammates``, only the other
            robots of a lower index (the ones the scripted team walkers let choose first in a step:
            a robot's move there depends on theirs), all 0 for robot 0; shares of the ``n - 1``
            others.
        last_blocked: Add the constant plane ``last_move_blocked``: 1 when this robot's last
            action was a move that was blocked.
        obs_layout: Layout of each agent's observation in the parallel env (and of each
            robot's view in the Gym env): ``"channels_first"`` ``(C, w, w)`` (the default),
            ``"channels_last"`` ``(w, w, C)`` (RLlib's convolution layout) or ``"flat"``
            ``(C * w * w,)``.
        action_mask_in_obs: Give each observation as a Dict
            ``{"observations": ..., "action_mask": (5,) int8}`` (what RLlib's masking
            modules read; the mask also stays in the infos).
        breakdowns: Robot breakdowns (:mod:`coverage_envs.faults`): ``None`` (none, the
            default), a list of ``(robot_index, step)`` (the robot breaks once ``step`` steps
            were taken) or a probability in [0, 1] that each working robot breaks after a step.
            A broken robot stays for the rest of the episode, its actions are ignored and its
            cell is an obstacle to the others.
        slip: Probability in [0, 1] (default 0) that a robot's move does not happen (it stays,
            the step costs ``t_s``, its heading is unchanged).
        work_shaping: Weight ``w >= 0`` of a potential-based shaping term
            (:mod:`coverage_envs.reward_shaping`; 0, the default, turns it off): each step adds
            ``w (d_i(s) - work_shaping_gamma * d_i(s'))`` to robot ``i``'s reward (the team's sum
            with ``team_reward``), ``d_i`` the BFS distance from the robot to the nearest uncovered
            cell it can reach (0 when none is left). It leaves the optimal policies unchanged
            (Ng et al. 1999) and is not one of ``REWARD_COMPONENTS``.
        work_shaping_gamma: The discount ``gamma`` in [0, 1] of the shaping term (default 1; set it
            to the learner's discount for exact policy invariance).
        sensing_radius: ``None`` (the default): the map is known from the start. An int ``R >= 0``:
            the map is unknown at first and each robot senses the cells within Chebyshev distance
            ``R`` of it (a ``(2R + 1)`` square) at the start and after every step
            (:mod:`coverage_envs.sensing`, docs/online.md). The observations then show only
            what is known: ``obstacle`` and ``global_obstacle`` the known obstacles,
            ``global_uncovered`` the uncovered cells not known to be obstacles (unknown cells
            are assumed free, the optimistic assumption), and a last channel ``unknown``; the
            channels that read the whole map (``work_distance``, ``work_relative``,
            ``region_distance``, ``pooled_scales``) read the known map, unknown cells free. The
            infos gain ``known_cells`` and ``frontier_cells``. The score is unchanged (coverage of
            the true reachable free cells).
        shared_map: With ``sensing_radius``: the team shares what it has sensed (True, the
            default) or each robot knows only what it sensed itself (False).

    Each reward weight is a finite number in ``[-MAX_REWARD_WEIGHT, MAX_REWARD_WEIGHT]`` (1e6).
    """

    map: str | os.PathLike[str] | GridMap | None = None
    generator: MapGenerator | str | None = None
    # ``None`` (the default) resolves in ``__post_init__`` to ``len(starts)`` or DEFAULT_N_ROBOTS, so
    # after construction ``n_robots`` is always an int: one name for the keyword and the value.
    n_robots: int = None  # type: ignore[assignment]
    starts: str | Sequence[Sequence[int]] = "spread"
    max_cycles: int | None = None
    render_mode: RenderMode | None = None
    t_s: float = 1.0
    t_t: float = 1.5
    view_radius: int = 5
    global_context: bool = True
    team_reward: bool = False
    coverage_reward: float = 1.0
    time_reward: float = -0.1
    collision_reward: float = -0.5
    completion_reward: float = 10.0
    render_tile_size: int = field(default=16)
    work_distance: bool = False
    work_relative: bool = False
    region_distance: bool = False
    pooled_scales: tuple[int, ...] = ()
    teammates: bool = False
    teammates_ahead: bool = False
    last_blocked: bool = False
    obs_layout: ObsLayout = "channels_first"
    action_mask_in_obs: bool = False
    breakdowns: Sequence[Sequence[int]] | float | None = None
    slip: float = 0.0
    work_shaping: float = 0.0
    work_shaping_gamma: float = 1.0
    sensing_radius: int | None = None
    shared_map: bool = True

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.map is not None and self.generator is not None:
            raise ValueError("give either map or generator, not both")
        if self.map is not None and not isinstance(self.map, (str, os.PathLike, GridMap)):
            raise ValueError(f"map must be a bundled name, a path or a GridMap, got {type(self.map).__name__}")
        if isinstance(self.generator, str):
            generator_from_spec(self.generator)  # raises ValueError on a bad spec
        elif self.generator is not None and not callable(self.generator):
            raise ValueError(f"generator must be a callable rng -> GridMap or a spec string, got {self.generator!r}")
        if isinstance(self.starts, str):
            if self.starts not in START_MODES:
                raise ValueError(
                    f"unknown starts mode {self.starts!r}; use one of {START_MODES} or a list of (row, col)"
                )
        else:
            try:
                parsed = [as_cell(tuple(cell)) for cell in self.starts]
            except TypeError:  # not iterable
                parsed = [None]
            if any(cell is None for cell in parsed):
                raise ValueError(
                    f"starts must be a mode name or a list of (row, col) pairs of integers, got {self.starts!r}"
                )
            cells = tuple(cell for cell in parsed if cell is not None)
            if not cells:
                raise ValueError("starts is an empty list; give at least one (row, col)")
            set_(self, "starts", cells)
        if self.n_robots is None:
            set_(self, "n_robots", DEFAULT_N_ROBOTS if isinstance(self.starts, str) else len(self.starts))
        n_robots = _check_int("n_robots", self.n_robots, 1)
        set_(self, "n_robots", n_robots)
        if not isinstance(self.starts, str) and len(self.starts) != n_robots:
            raise ValueError(f"n_robots={n_robots} but {len(self.starts)} starts were given")
        if self.max_cycles is not None:
            set_(self, "max_cycles", _check_int("max_cycles", self.max_cycles, 1))
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(f"unknown render_mode {self.render_mode!r}; use one of {RENDER_MODES} or None")
        t_s = check_number("t_s", self.t_s, -math.inf, MAX_STEP_TIME)
        t_t = check_number("t_t", self.t_t, -math.inf, MAX_STEP_TIME)
        if t_s <= 0:
            raise ValueError(f"t_s must be positive, got {t_s}")
        if t_t < t_s:
            raise ValueError(f"t_t must be at least t_s (a turn cannot be faster), got t_t={t_t} < t_s={t_s}")
        set_(self, "t_s", t_s)
        set_(self, "t_t", t_t)
        set_(self, "view_radius", _check_int("view_radius", self.view_radius, 1))
        set_(self, "render_tile_size", _check_int("render_tile_size", self.render_tile_size, 4))
        set_(self, "pooled_scales", _check_scales(self.pooled_scales))
        if self.obs_layout not in OBS_LAYOUTS:
            raise ValueError(f"unknown obs_layout {self.obs_layout!r}; use one of {OBS_LAYOUTS}")
        for name in ("global_context", "team_reward", *BOOL_OBSERVATION_KEYWORDS):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
            set_(self, name, bool(getattr(self, name)))
        for name in REWARD_COMPONENTS:
            set_(self, name, check_number(name, getattr(self, name), -MAX_REWARD_WEIGHT, MAX_REWARD_WEIGHT))
        set_(self, "breakdowns", check_breakdowns(self.breakdowns, n_robots))
        set_(self, "slip", check_slip(self.slip))
        set_(self, "work_shaping", check_number("work_shaping", self.work_shaping, 0.0, MAX_REWARD_WEIGHT))
        set_(self, "work_shaping_gamma", check_number("work_shaping_gamma", self.work_shaping_gamma, 0.0, 1.0))
        sensing_radius, shared_map = check_sensing(self.sensing_radius, self.shared_map)
        set_(self, "sensing_radius", sensing_radius)
        set_(self, "shared_map", shared_map)

    # -- derived values --------------------------------------------------------------------
    @property
    def faults(self) -> bool:
        """True when a fault keyword is set (``breakdowns`` not ``None`` or ``slip > 0``): the
        engine then reports ``broken`` / ``slipped`` and the coverable metrics."""
        return self.breakdowns is not None or self.slip > 0.0

    @property
    def sensing(self) -> bool:
        """True when the map is sensed as the robots go (``sensing_radius`` is not ``None``)."""
        return self.sensing_radius is not None

    @property
    def window(self) -> int:
        """Side of the egocentric window, ``2 * view_radius + 1``."""
        return 2 * self.view_radius + 1

    @property
    def reward_weights(self) -> np.ndarray:
        """``(len(REWARD_COMPONENTS),)`` float64 weights in component order."""
        return np.array([getattr(self, name) for name in REWARD_COMPONENTS], dtype=np.float64)

    def check_fits(self, shape: tuple[int, int], free_cells: int) -> None:
        """``ValueError`` naming the keyword when ``n_robots`` or ``view_radius`` cannot serve a
        map of ``shape`` with (at most) ``free_cells`` free cells; cheap, run before any
        per-robot or per-window array is built."""
        rows, cols = shape
        if self.n_robots > free_cells:
            raise ValueError(
                f"n_robots={self.n_robots} but the {rows} x {cols} map has at most {free_cells} free cells "
                "(one robot per cell)"
            )
        limit = max(rows, cols, VIEW_RADIUS_FLOOR)
        if self.view_radius > limit:
            raise ValueError(
                f"view_radius={self.view_radius} is more than a {rows} x {cols} map needs: at most {limit} "
                "(a window of radius max(rows, cols) already sees the whole map from any cell)"
            )
        scale_limit = max(rows, cols, POOLED_SCALE_FLOOR)
        if self.pooled_scales and max(self.pooled_scales) > scale_limit:
            raise ValueError(
                f"pooled_scales={self.pooled_scales}: a block of {max(self.pooled_scales)} is larger than "
                f"a {rows} x {cols} map needs; use sizes up to {scale_limit}"
            )

    def observation_kwargs(self) -> dict[str, Any]:
        """The keywords that shape the observations (``OBSERVATION_KEYWORDS``), as plain JSON
        values: store them with a trained model and pass them back
        (``parallel_env(**kwargs)``, ``EnvConfig(**kwargs)``) to see what it was trained on."""
        return {
            name: list(value) if isinstance(value := getattr(self, name), tuple) else value
            for name in OBSERVATION_KEYWORDS
        }

    def map_generator(self) -> MapGenerator | None:
        """The generator as a callable (``None`` for a fixed map)."""
        if self.map is not None:
            return None
        source = self.generator if self.generator is not None else DEFAULT_GENERATOR
        return generator_from_spec(source) if isinstance(source, str) else source

    def episode_max_cycles(self, reachable_cells: int) -> int:
        """``max_cycles``, or its default for an episode with ``reachable_cells``."""
        if self.max_cycles is not None:
            return self.max_cycles
        balanced = math.ceil(MAX_CYCLES_FACTOR * reachable_cells / self.n_robots)
        return max(1, balanced, 2 * reachable_cells)

    @classmethod
    def from_kwargs(cls, owner: str = "EnvConfig", extra: Sequence[str] = (), /, **kwargs: Any) -> EnvConfig:
        """Build a config from env keyword arguments.

        An unknown keyword raises ``TypeError`` in Python's own wording,
        ``<owner>.__init__() got an unexpected keyword argument 'frameskip'`` (clients such as
        TorchRL's ``GymEnv`` retry without the keyword on exactly that text), followed by a close
        match and the known keywords (the fields, plus ``extra``: the owner's own parameters).
        """
        known = {f.name for f in fields(cls)}
        unknown = [name for name in kwargs if name not in known]
        if unknown:
            raise TypeError(unknown_keyword_message(f"{owner}.__init__", unknown, sorted(known | set(extra))))
        return cls(**kwargs)


def unknown_keyword_message(function: str, unknown: Sequence[str], known: Sequence[str]) -> str:
    """``"f() got an unexpected keyword argument 'x'"`` (Python's text) + a hint + the known names."""
    first, *others = unknown
    message = f"{function}() got an unexpected keyword argument {first!r}"
    if others:
        message += f" (and {', '.join(map(repr, others))})"
    close = difflib.get_close_matches(first, known, n=1)
    if close:
        message += f"; did you mean {close[0]!r}?"
    return f"{message}; known keywords: {', '.join(known)}"
