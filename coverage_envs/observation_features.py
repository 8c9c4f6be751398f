"""The optional observation channels a policy can learn from (``EnvConfig`` keywords, all off by default).

:class:`ExtraChannels` reads a :class:`~coverage_envs.coverage_core.CoverageCore`'s state (the
:class:`CoreState` it reads: the engine's padded flat layers, positions, headings and history) and fills the
channels after the core's own ones, in this order:

* ``work_distance`` (``work_distance=True``): BFS distance from each window cell to the nearest
  reachable uncovered cell over the whole map, ``min(d, rows + cols) / (rows + cols)``; 1 on
  obstacles, outside the map and where no uncovered cell is reachable. One multi-source BFS for
  all robots of the core over the padded flat grid, on bitsets (:func:`bit_distances`), rerun only
  when the coverage changed since the last observation.
* ``work_relative`` (``work_relative=True``): the same BFS distance ``d`` to work, relative to
  the robot's own cell and scaled by the view radius ``r``: ``clip(d(cell) - d(own), -r, r) / r``
  (:func:`relative_work`), so a step towards work is -1/r at the neighbour it enters, whatever
  the distance (``work_distance`` changes by ``1 / (rows + cols)`` per step); 1 on obstacles,
  outside the map and where no uncovered cell is reachable, and on the whole window when none is
  reachable from the robot's own cell.
* ``region_distance`` (``region_distance=True``): as ``work_distance``, to the nearest uncovered
  cell of the robot's own balanced work region (:func:`coverage_envs.work_regions.balanced_owner`
  of the robots' cells, headings and the covered set: the regions the ``greedy-sweep`` teacher
  routes in), or of the whole map when its region holds none. One BFS per robot, rerun when a
  robot moved or turned or the coverage changed.
* per scale ``s`` of ``pooled_scales``: ``pooled{s}_obstacle``, ``pooled{s}_uncovered``,
  ``pooled{s}_robots``: pixel ``(i, j)`` is the ``s x s`` block centred on
  ``(row + s (i - r), col + s (j - r))``, holding its share of obstacle/outside cells, of
  reachable uncovered cells and of other robots. Box counts live on a grid padded by
  ``r s + s // 2`` and are updated cell by cell as coverage and robots change; a window is one
  gather from a view with stride ``s``.
* ``teammates`` + ``teammate_heading_up/left/down/right`` (``teammates=True``): share of the
  other robots on each window cell (each coordinate of the offset clipped to the window, so a
  far robot sits on the edge towards it), and the same split by their heading.
* ``teammates_ahead`` (``teammates_ahead=True``): as ``teammates``, only the robots of a lower
  index than this one (the scripted team walkers choose in index order, so a robot's move depends
  on those before it); shares of the ``n - 1`` others, all 0 for robot 0.
* ``last_move_blocked`` (``last_blocked=True``): 1 everywhere when the robot's last action was
  a move that was blocked.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.lib.stride_tricks import as_strided

from coverage_envs.env_config import EnvConfig
from coverage_envs.grid_map import Cell, GridMap
from coverage_envs.sensing import KnownMap
from coverage_envs.work_regions import balanced_owner, heading_graph


class CoreState(Protocol):
    """What these channels read of the engine (:class:`~coverage_envs.coverage_core.CoverageCore`):
    its public episode state and its padded flat layers (``r`` cells of obstacle around the map)."""

    grid_map: GridMap
    starts: list[Cell]
    radius: int
    window: int
    n_robots: int
    n_covered: int
    _wall: np.ndarray  # (Hp * Wp,) bool obstacle or outside
    _covered: np.ndarray  # (Hp * Wp,) float32 covered
    _pos: np.ndarray  # (n,) padded flat positions
    _corner: int  # flat offset from a window's top-left cell to its centre
    _heading5: np.ndarray  # (n,) 5 * heading
    known_map: KnownMap | None  # with sensing_radius: what the robots know of the map

    @property
    def covered(self) -> np.ndarray: ...

    def last_blocked(self) -> np.ndarray: ...


TEAMMATE_CHANNELS: tuple[str, ...] = (
    "teammates",
    "teammate_heading_up",
    "teammate_heading_left",
    "teammate_heading_down",
    "teammate_heading_right",
)


def pooled_channels(scale: int) -> tuple[str, str, str]:
    """The three channel names of one pooled scale."""
    return (f"pooled{scale}_obstacle", f"pooled{scale}_uncovered", f"pooled{scale}_robots")


def extra_channel_names(config: EnvConfig) -> tuple[str, ...]:
    """Names of the optional channels ``config`` asks for, in order."""
    names: list[str] = []
    if config.work_distance:
        names.append("work_distance")
    if config.work_relative:
        names.append("work_relative")
    if config.region_distance:
        names.append("region_distance")
    for scale in config.pooled_scales:
        names.extend(pooled_channels(scale))
    if config.teammates:
        names.extend(TEAMMATE_CHANNELS)
    if config.teammates_ahead:
        names.append("teammates_ahead")
    if config.last_blocked:
        names.append("last_move_blocked")
    return tuple(names)


def observation_low(config: EnvConfig) -> float:
    """The least value of any observation channel of ``config``: -1 with ``work_relative``
    (its cells closer to work than the robot's own), else 0 (every other channel is in [0, 1])."""
    return -1.0 if config.work_relative else 0.0


def window_view(layers: np.ndarray, padded_cols: int, window: int, stride: int = 1) -> np.ndarray:
    """``(size - span, k, w, w)`` read-only strided view of ``(k, size)`` padded flat layers:
    entry ``p`` is the window whose top-left cell is flat index ``p``, taking every ``stride``-th
    row and column; a robot's window is one gather (``view[corner_index]``)."""
    span = (window - 1) * stride * (padded_cols + 1)
    item = layers.itemsize
    return as_strided(
        layers,
        (layers.shape[1] - span, layers.shape[0], window, window),
        (item, layers.strides[0], stride * padded_cols * item, stride * item),
        writeable=False,
    )


def as_bits(mask: np.ndarray) -> int:
    """A flat bool array as a Python int: bit ``i`` is ``mask[i]``."""
    return int.from_bytes(np.packbits(mask, bitorder="little").tobytes(), "little")


def bit_distances(open_bits: int, source_bits: int, size: int, deltas: Sequence[int]) -> np.ndarray:
    """``(size,)`` int32 BFS steps from each cell of a padded flat grid of ``size`` cells to the
    nearest source (-1 where none is reachable or the cell is closed), on bitsets (Python ints,
    bit ``i`` cell ``i``): each BFS level is a few shifts and masks of the whole grid at once.
    ``open_bits`` must be 0 on the border so that ``cell + delta`` stays inside; ``deltas`` are the
    four flat neighbour offsets. The level of a cell is kept as bit planes (plane ``j`` holds the
    cells whose level has bit ``j``), so only ``1 + log2(levels)`` bitsets are unpacked."""
    reached = front = source_bits & open_bits
    planes: list[int] = []
    level = 0
    while front:
        grown = 0
        for delta in deltas:
            grown |= front << delta if delta > 0 else front >> -delta
        front = grown & open_bits & ~reached
        reached |= front
        level += 1
        if level.bit_length() > len(planes):
            planes.append(0)
        for j in range(level.bit_length()):
            if level >> j & 1:
                planes[j] |= front
    n_bytes = (size + 7) // 8
    words = [reached, *planes]
    packed = np.frombuffer(b"".join(word.to_bytes(n_bytes, "little") for word in words), dtype=np.uint8)
    bits = np.unpackbits(packed.reshape(len(words), n_bytes), axis=1, count=size, bitorder="little")
    weights = (1 << np.arange(len(planes), dtype=np.int32))[:, None]
    dist = (bits[1:].astype(np.int32) * weights).sum(axis=0, dtype=np.int32)
    dist[bits[0] == 0] = -1
    return dist


def distance_to_sources(open_cells: np.ndarray, sources: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """``(size,)`` int32 BFS steps from each cell of a padded flat grid to the nearest source
    (-1 where none is reachable or the cell is closed; a closed source counts as none).
    ``open_cells`` must be False on the border so that ``cell + delta`` stays inside; ``deltas`` are
    the four flat neighbour offsets. (:func:`bit_distances` on these arrays.)"""
    source_mask = np.zeros(open_cells.size, dtype=bool)
    source_mask[sources] = True
    return bit_distances(as_bits(open_cells), as_bits(source_mask), open_cells.size, [int(d) for d in deltas])


def relative_work(windows: np.ndarray, own: np.ndarray, radius: int) -> np.ndarray:
    """``(n, w, w)`` float32 ``work_relative`` planes from ``(n, w, w)`` int BFS distances to work
    of the robots' windows (-1: closed or no work reachable) and ``(n,)`` the distances of their own
    cells: ``clip(d - own, -radius, radius) / radius``, 1 where ``d < 0`` and on every window whose
    ``own < 0``."""
    diff = np.clip(windows - own[:, None, None], -radius, radius).astype(np.float32) * np.float32(1.0 / radius)
    diff[(windows < 0) | (own < 0)[:, None, None]] = 1.0
    return diff


def box_counts(mask: np.ndarray, half: int) -> np.ndarray:
    """``(rows, cols)`` float32 count of ``mask`` cells in the ``(2 half + 1)``-square box
    centred on each cell (cells outside the array count 0); exact, from an integral image."""
    size = 2 * half + 1
    padded = np.pad(mask.astype(np.int64), half + 1)
    integral = padded.cumsum(axis=0).cumsum(axis=1)
    rows, cols = mask.shape
    top, left = integral[:rows, :cols], integral[:rows, size : size + cols]
    bottom, right = integral[size : size + rows, :cols], integral[size : size + rows, size : size + cols]
    return (right - left - bottom + top).astype(np.float32)


class _PooledScale:
    """Box counts of one scale on a grid padded by ``r s + s // 2`` (outside is obstacle)."""

    def __init__(self, scale: int, radius: int, obstacles: np.ndarray, uncovered: np.ndarray) -> None:
        self.scale = scale
        self.half = scale // 2
        pad = radius * scale + self.half
        self.pad = pad
        self.cols = obstacles.shape[1] + 2 * pad
        wall = np.pad(obstacles, pad, constant_values=True)
        # (2, Hq * Wq) float32 box counts: obstacle/outside, reachable uncovered.
        layers = np.zeros((2, wall.size), dtype=np.float32)
        layers[0] = box_counts(wall, self.half).ravel()
        layers[1] = box_counts(np.pad(uncovered, pad), self.half).ravel()
        self.layers = layers
        self.windows = window_view(layers, self.cols, 2 * radius + 1, scale)
        self.corner = radius * scale * (self.cols + 1)
        offsets = np.arange(-self.half, self.half + 1)
        #: (s * s,) flat offsets of a box around a cell.
        self.box = (offsets[:, None] * self.cols + offsets[None, :]).ravel()
        self.inverse_area = np.float32(1.0 / (scale * scale))

    def flat(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        return (rows + self.pad) * self.cols + cols + self.pad

    def uncover(self, cells: np.ndarray) -> None:
        """Take newly covered ``cells`` (flat, this grid) out of the uncovered counts."""
        self.layers[1] -= np.bincount((cells[:, None] + self.box).ravel(), minlength=self.layers.shape[1])


class _Belief:
    """One map as its robots believe it: the true map, or with ``sensing_radius`` the known map
    with the unknown cells assumed free; the cells reachable from the starts through its free
    cells and the layers built on them.

    Attributes:
        open_bits: The padded flat free cells as a bitset (:func:`as_bits`).
        reachable: ``(Hp * Wp,)`` bool, the padded flat cells reachable from the starts.
        scales: The pooled scales' box counts on this map.
        graph, free_padded, node_of_padded, free_reachable: The heading graph of the free cells and
            its node numbering (``region_distance`` only).
    """

    def __init__(
        self, config: EnvConfig, core: CoreState, obstacles: np.ndarray, start_mask: np.ndarray,
        reachable: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """``reachable``: the ``(rows, cols)`` cells reachable from the starts (``start_mask``,
        padded flat) through the free cells; ``None``: found here by a BFS on ``obstacles``."""
        r = core.radius
        rows, cols = obstacles.shape
        padded_cols = cols + 2 * r
        open_cells = ~np.pad(obstacles, r, constant_values=True).ravel()
        self.open_bits = as_bits(open_cells)
        if reachable is None:
            deltas = (-padded_cols, -1, padded_cols, 1)
            self.reachable = bit_distances(self.open_bits, as_bits(start_mask), open_cells.size, deltas) >= 0
            reachable = self.reachable.reshape(rows + 2 * r, padded_cols)[r : r + rows, r : r + cols]
        else:
            padded = np.zeros((rows + 2 * r, padded_cols), dtype=bool)
            padded[r : r + rows, r : r + cols] = reachable
            self.reachable = padded.ravel()
        uncovered = reachable & ~core.covered
        self.scales = [_PooledScale(s, r, obstacles, uncovered) for s in config.pooled_scales]
        if config.region_distance:
            free = ~obstacles
            self.graph = heading_graph(free, config.t_s, config.t_t)
            free_rows, free_cols = np.nonzero(free)
            self.free_padded = (free_rows + r) * padded_cols + free_cols + r
            self.node_of_padded = np.full(self.reachable.size, -1, dtype=np.int64)
            self.node_of_padded[self.free_padded] = np.arange(free_rows.size)
            self.free_reachable = reachable[free_rows, free_cols]


class ExtraChannels:
    """Fills the optional channels of ``config`` for one core (see the module docstring).

    With ``sensing_radius`` every channel reads the robot's known map (its team's when shared),
    unknown cells assumed free: the BFS distances run through them, the regions and pooled blocks
    count them as free, and a cell is work when it is uncovered and reachable on that map. The
    layers of a known map are rebuilt when it gains an obstacle.
    """

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.names = extra_channel_names(config)
        self._covered_at = -1  # the core's n_covered when the coverage-based channels were made

    def reset(self, core: CoreState) -> None:
        """Per-episode state, made from the core right after its ``reset`` (and its known map's)."""
        grid_map = core.grid_map
        rows, cols = grid_map.shape
        r = core.radius
        self._padded_cols = cols + 2 * r
        size = (rows + 2 * r) * self._padded_cols
        self._deltas = (-self._padded_cols, -1, self._padded_cols, 1)
        self._known = core.known_map
        n_maps = 1 if self._known is None else self._known.n_maps
        #: The map each robot reads, and the robots of each map (all of them on one map).
        self._map_of = np.zeros(core.n_robots, dtype=np.intp) if self._known is None else self._known.map_of
        self._robots_of: list[slice | np.ndarray] = (
            [slice(None)] if n_maps == 1 else [np.flatnonzero(self._map_of == k) for k in range(n_maps)]
        )
        starts = np.asarray(core.starts, dtype=np.intp).reshape(-1, 2)
        self._start_mask = np.zeros(size, dtype=bool)
        self._start_mask[(starts[:, 0] + r) * self._padded_cols + starts[:, 1] + r] = True
        self._covered = core._covered.astype(bool)
        self._norm = float(rows + cols)
        self._work = np.ones((n_maps, size), dtype=np.float32)
        self._work_windows = window_view(self._work, self._padded_cols, core.window)
        self._dist = np.full((n_maps, size), -1, dtype=np.int32)
        self._dist_windows = window_view(self._dist, self._padded_cols, core.window)
        self._me, self._other = np.nonzero(~np.eye(core.n_robots, dtype=bool))  # ordered pairs of robots
        self._beliefs = [self._believe(core, k) for k in range(n_maps)]
        self._seen = None if self._known is None else self._known.obstacle_counts.copy()
        if self.config.region_distance:
            self._region = np.ones((core.n_robots, size), dtype=np.float32)
            self._region_windows = window_view(self._region, self._padded_cols, core.window)
            self._region_key: tuple[int, bytes, bytes, bytes] | None = None
        self._update_work(core)

    def _believe(self, core: CoreState, index: int) -> _Belief:
        """The belief of map ``index``: the true map, or the known map ``index``."""
        grid_map = core.grid_map
        if self._known is None:
            reachable = grid_map.reachable_mask(core.starts)
            return _Belief(self.config, core, grid_map.obstacles, self._start_mask, reachable)
        return _Belief(self.config, core, self._known.known_obstacles(index), self._start_mask)

    def _update_beliefs(self, core: CoreState) -> set[int]:
        """Rebuild the beliefs of the known maps that gained an obstacle; their indices."""
        known, seen = self._known, self._seen
        if known is None or seen is None:
            return set()
        changed = np.flatnonzero(known.obstacle_counts != seen).tolist()
        for k in changed:
            self._beliefs[k] = self._believe(core, k)
        self._seen = known.obstacle_counts.copy()
        return set(changed)

    def _update_regions(self, core: CoreState) -> None:
        """The ``region_distance`` layers of every robot, for the core's cells, headings and coverage."""
        headings = core._heading5 // 5
        seen = b"" if self._seen is None else self._seen.tobytes()
        key = (core.n_covered, core._pos.tobytes(), headings.tobytes(), seen)
        if key == self._region_key:
            return
        self._region_key = key
        covered = core._covered.astype(bool)
        size = self._dist.shape[1]
        for belief, robots in zip(self._beliefs, self._robots_of):
            uncovered = belief.free_reachable & ~covered[belief.free_padded]
            owner = balanced_owner(belief.graph, belief.node_of_padded[core._pos], headings, uncovered)
            for robot in np.arange(core.n_robots)[robots].tolist():
                mine = uncovered & (owner == robot)
                targets = belief.free_padded[mine if mine.any() else uncovered]
                source_mask = np.zeros(size, dtype=bool)
                source_mask[targets] = True
                dist = bit_distances(belief.open_bits, as_bits(source_mask), size, self._deltas)
                layer = np.minimum(dist, self._norm).astype(np.float32) / np.float32(self._norm)
                layer[dist < 0] = 1.0
                self._region[robot] = layer

    def _update_work(self, core: CoreState) -> None:
        if self.config.work_distance or self.config.work_relative:
            size = self._dist.shape[1]
            for k, belief in enumerate(self._beliefs):
                sources = as_bits(belief.reachable & ~self._covered)
                dist = bit_distances(belief.open_bits, sources, size, self._deltas)
                self._dist[k] = dist
                if self.config.work_distance:
                    work = np.minimum(dist, self._norm).astype(np.float32) / np.float32(self._norm)
                    work[dist < 0] = 1.0
                    self._work[k] = work
        self._covered_at = core.n_covered

    def _update_coverage(self, core: CoreState, rebuilt: set[int]) -> None:
        """Bring the uncovered counts and the work distances up to the core's coverage (the
        beliefs just ``rebuilt`` count the core's coverage already)."""
        covered = core._covered.astype(bool)
        if self.config.pooled_scales:
            rows, cols = divmod(np.flatnonzero(covered & ~self._covered), self._padded_cols)
            for k, belief in enumerate(self._beliefs):
                if k not in rebuilt:
                    for scale in belief.scales:
                        scale.uncover(scale.flat(rows - core.radius, cols - core.radius))
        self._covered = covered
        self._update_work(core)

    def fill(self, core: CoreState, out: np.ndarray) -> None:
        """Write the channels into ``out``, ``(n_robots, len(names), w, w)`` float32."""
        rebuilt = self._update_beliefs(core)
        if rebuilt or core.n_covered != self._covered_at:
            self._update_coverage(core, rebuilt)
        pos = core._pos
        corner = pos - core._corner
        k = 0
        if self.config.work_distance:
            out[:, 0] = self._work_windows[corner, self._map_of]
            k = 1
        if self.config.work_relative:
            own = self._dist[self._map_of, pos]
            out[:, k] = relative_work(self._dist_windows[corner, self._map_of], own, core.radius)
            k += 1
        if self.config.region_distance:
            self._update_regions(core)
            out[:, k] = self._region_windows[corner, np.arange(core.n_robots)]
            k += 1
        if self.config.pooled_scales or self.config.teammates or self.config.teammates_ahead:
            self._fill_robots(core, out[:, k:])
        if self.config.last_blocked:
            out[:, -1] = core.last_blocked()[:, None, None]

    def _fill_robots(self, core: CoreState, out: np.ndarray) -> None:
        """The pooled and the teammate channels (the ones that depend on where the robots are)."""
        r = core.radius
        rows, cols = divmod(core._pos, self._padded_cols)
        rows -= r
        cols -= r
        n, w = core.n_robots, core.window
        me, other = self._me, self._other
        d_row, d_col = rows[other] - rows[me], cols[other] - cols[me]  # offsets of every ordered pair
        k = 0
        for index, scale in enumerate(self._beliefs[0].scales):
            block = out[:, k : k + 3]
            for belief, robots in zip(self._beliefs, self._robots_of):
                own = belief.scales[index]
                block[robots, :2] = own.windows[own.flat(rows[robots], cols[robots]) - own.corner]
            # Other robots: robot j is in robot i's pixel ((d + s // 2) // s + r) on both axes.
            i, j = (d_row + scale.half) // scale.scale + r, (d_col + scale.half) // scale.scale + r
            seen = (i >= 0) & (i < w) & (j >= 0) & (j < w)
            block[:, 2] = _counts(me[seen] * (w * w) + i[seen] * w + j[seen], n, w)
            block *= scale.inverse_area
            k += 3
        if self.config.teammates or self.config.teammates_ahead:
            # The window cell of each other robot, each coordinate of its offset clipped to the
            # window (np.minimum / np.maximum: np.clip costs more than the rest on these few pairs).
            r, w = core.radius, core.window
            cell = (np.maximum(np.minimum(d_row, r), -r) + r) * w + np.maximum(np.minimum(d_col, r), -r) + r
        if self.config.teammates:
            self._teammates(core, cell, out[:, k : k + 5])
            k += 5
        if self.config.teammates_ahead:
            self._teammates_ahead(core, cell, out[:, k])

    def _teammates(self, core: CoreState, cell: np.ndarray, out: np.ndarray) -> None:
        n, w = core.n_robots, core.window
        if n == 1:
            out[:] = 0.0
            return
        me, other = self._me, self._other
        out[:, 0] = _counts(me * (w * w) + cell, n, w)
        heading = core._heading5[other] // 5  # 0 none, 1..4 the channel after ``teammates``
        moved = heading > 0
        flat = (me[moved] * 5 + heading[moved]) * (w * w) + cell[moved]
        out[:, 1:] = np.bincount(flat, minlength=n * 5 * w * w).reshape(n, 5, w, w)[:, 1:]
        out *= np.float32(1.0 / (n - 1))

    def _teammates_ahead(self, core: CoreState, cell: np.ndarray, out: np.ndarray) -> None:
        """``(n, w, w)``: the robots of a lower index on the window (``cell``: every ordered pair's)."""
        n, w = core.n_robots, core.window
        if n == 1:
            out[:] = 0.0
            return
        ahead = self._other < self._me
        out[:] = _counts(self._me[ahead] * (w * w) + cell[ahead], n, w)
        out *= np.float32(1.0 / (n - 1))


def _counts(flat: np.ndarray, n: int, w: int) -> np.ndarray:
    """``(n, w, w)`` counts of the flat indices ``robot * w * w + row * w + col``."""
    return np.bincount(flat, minlength=n * w * w).reshape(n, w, w)
