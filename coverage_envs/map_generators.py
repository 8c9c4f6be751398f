"""Seedable map generators: each is a pure function of an :class:`numpy.random.Generator`.

Every generator returns a :class:`~coverage_envs.grid_map.GridMap` whose free space is one
4-connected component. :func:`generator_from_spec` turns a MovingAI-style name such as
``"random-16-16-10"`` (kind-rows-cols-parameter) into a ``rng -> GridMap`` callable, which is
what the environments accept as ``generator=``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
from scipy import ndimage

from coverage_envs.grid_map import FOUR_CONNECTED, GridMap

MapGenerator = Callable[[np.random.Generator], GridMap]

# Ring of the 8 neighbours in cyclic order: N, NE, E, SE, S, SW, W, NW (as (d_row, d_col)).
_RING = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))
_FOUR_IN_RING = (0, 2, 4, 6)


def _build_safe_table() -> np.ndarray:
    """``table[mask]`` is True when blocking a cell whose free ring is ``mask`` keeps its free
    4-neighbours connected to each other through the ring (a sufficient condition for the free
    space to stay connected)."""
    table = np.zeros(256, dtype=bool)
    for mask in range(256):
        free = [bool(mask >> i & 1) for i in range(8)]
        targets = [i for i in _FOUR_IN_RING if free[i]]
        if len(targets) <= 1:
            table[mask] = True
            continue
        # Walk the cycle; consecutive ring cells are 4-adjacent (N-NE, NE-E, ...).
        seen = {targets[0]}
        stack = [targets[0]]
        while stack:
            i = stack.pop()
            for j in ((i + 1) % 8, (i - 1) % 8):
                if free[j] and j not in seen:
                    seen.add(j)
                    stack.append(j)
        table[mask] = all(t in seen for t in targets)
    return table


_SAFE_TO_BLOCK = _build_safe_table()


def _ring_mask(free: np.ndarray, row: int, col: int) -> int:
    rows, cols = free.shape
    mask = 0
    for bit, (dr, dc) in enumerate(_RING):
        r, c = row + dr, col + dc
        if 0 <= r < rows and 0 <= c < cols and free[r, c]:
            mask |= 1 << bit
    return mask


def _target_count(rows: int, cols: int, ratio: float) -> int:
    if not 0.0 <= ratio < 1.0:
        raise ValueError(f"obstacle ratio must be in [0, 1), got {ratio}")
    return round(ratio * rows * cols)


def _check_size(rows: int, cols: int) -> None:
    if rows < 1 or cols < 1:
        raise ValueError(f"map size must be positive, got {rows} x {cols}")


def _is_connected(free: np.ndarray) -> bool:
    _, count = ndimage.label(free, structure=FOUR_CONNECTED)
    return bool(count <= 1)


def _add_single_obstacles(rng: np.random.Generator, obstacles: np.ndarray, count: int) -> None:
    """Block ``count`` more cells, one at a time, never splitting the free space (in place).

    A cheap local test (the cell's free 4-neighbours stay linked through its 8-neighbour ring)
    accepts most cells; when a whole pass finds none, cells are tried with an exact global
    connectivity check instead (cells on cycles around obstacles pass only that one).
    """
    free = ~obstacles
    n_free = int(free.sum())
    added = 0
    exact = False
    while added < count and n_free > 1:
        progress = False
        for flat in rng.permutation(np.flatnonzero(free)):
            row, col = divmod(int(flat), free.shape[1])
            if n_free <= 1:
                break
            if not _SAFE_TO_BLOCK[_ring_mask(free, row, col)]:
                if not exact:
                    continue
                free[row, col] = False
                if not _is_connected(free):
                    free[row, col] = True
                    continue
            free[row, col] = False
            obstacles[row, col] = True
            n_free -= 1
            added += 1
            progress = True
            if added == count:
                return
        if not progress:
            if exact:
                break
            exact = True
    if added < count:
        raise ValueError(
            f"could not place {count} obstacles keeping the free space connected (placed {added})"
        )


def empty(rng: np.random.Generator, rows: int, cols: int) -> GridMap:
    """A map with no obstacles (``rng`` is unused, kept for a uniform signature)."""
    del rng
    _check_size(rows, cols)
    return GridMap(np.zeros((rows, cols), dtype=bool), name=f"empty-{rows}-{cols}")


def random_obstacles(rng: np.random.Generator, rows: int, cols: int, ratio: float) -> GridMap:
    """Single-cell obstacles at exactly ``round(ratio * rows * cols)`` cells, free space connected."""
    _check_size(rows, cols)
    obstacles = np.zeros((rows, cols), dtype=bool)
    _add_single_obstacles(rng, obstacles, _target_count(rows, cols, ratio))
    return GridMap(obstacles, name=f"random-{rows}-{cols}-{round(ratio * 100)}")


def blobs(
    rng: np.random.Generator,
    rows: int,
    cols: int,
    ratio: float,
    max_size: int = 6,
    single_share: float = 0.0,
    aligned: bool = False,
) -> GridMap:
    """Rectangular obstacles of side 1..``max_size`` plus a share of single-cell obstacles.

    The obstacle count is exactly ``round(ratio * rows * cols)``; ``single_share`` of it is
    placed as scattered single cells (which make mixed 2 x 2 blocks, the paper's "small
    cells"). With ``aligned`` the rectangles have even sides on even coordinates, so they fill
    whole 2 x 2 blocks and only the single cells make mixed blocks. Free space stays 4-connected.
    """
    _check_size(rows, cols)
    if max_size < 1:
        raise ValueError(f"max_size must be at least 1, got {max_size}")
    target = _target_count(rows, cols, ratio)
    rect_target = target - round(single_share * target)
    obstacles = np.zeros((rows, cols), dtype=bool)
    placed = 0
    failures = 0
    while placed < rect_target and failures < 200:
        step = 2 if aligned else 1
        height = step * int(rng.integers(1, max(1, max_size // step) + 1))
        width = step * int(rng.integers(1, max(1, max_size // step) + 1))
        row = step * int(rng.integers(0, max(1, (rows - height) // step + 1)))
        col = step * int(rng.integers(0, max(1, (cols - width) // step + 1)))
        trial = obstacles.copy()
        trial[row : row + height, col : col + width] = True
        new_count = int(trial.sum())
        if new_count == placed or new_count > rect_target or not _is_connected(~trial):
            failures += 1
            continue
        obstacles = trial
        placed = new_count
        failures = 0
    _add_single_obstacles(rng, obstacles, target - placed)
    return GridMap(obstacles, name=f"blobs-{rows}-{cols}-{round(ratio * 100)}")


def _random_tree_edges(
    rng: np.random.Generator, n_r: int, n_c: int
) -> tuple[tuple[int, int], list[tuple[tuple[int, int], tuple[int, int]]]]:
    """A random spanning tree of the ``n_r x n_c`` lattice by randomised depth-first search
    (iterative): its root and its ``(parent, child)`` edges in discovery order."""
    visited = np.zeros((n_r, n_c), dtype=bool)
    root = (int(rng.integers(n_r)), int(rng.integers(n_c)))
    visited[root] = True
    stack = [root]
    edges: list[tuple[tuple[int, int], tuple[int, int]]] = []
    while stack:
        r, c = stack[-1]
        options = [
            (r + dr, c + dc)
            for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))
            if 0 <= r + dr < n_r and 0 <= c + dc < n_c and not visited[r + dr, c + dc]
        ]
        if not options:
            stack.pop()
            continue
        nxt = options[int(rng.integers(len(options)))]
        visited[nxt] = True
        edges.append(((r, c), nxt))
        stack.append(nxt)
    return root, edges


def rooms(
    rng: np.random.Generator, rows: int, cols: int, room_size: int = 7, extra_door_p: float = 0.5
) -> GridMap:
    """Square rooms of side ``room_size`` behind 1-cell walls, joined by 1-cell doors.

    The doors form a random spanning tree over the rooms (so every room is reachable), and each
    other wall between two rooms gets a door with probability ``extra_door_p``.
    """
    _check_size(rows, cols)
    if room_size < 1:
        raise ValueError(f"room_size must be at least 1, got {room_size}")
    pitch = room_size + 1
    obstacles = np.zeros((rows, cols), dtype=bool)
    obstacles[room_size::pitch, :] = True
    obstacles[:, room_size::pitch] = True
    n_r = -(-rows // pitch)
    n_c = -(-cols // pitch)

    def door(a: tuple[int, int], b: tuple[int, int]) -> None:
        (ra, ca), (rb, _cb) = sorted((a, b))
        if ra != rb:  # wall row below room a
            wall = ra * pitch + room_size
            lo, hi = ca * pitch, min(cols, ca * pitch + room_size)
            if wall < rows and hi > lo:
                obstacles[wall, int(rng.integers(lo, hi))] = False
        else:
            wall = ca * pitch + room_size
            lo, hi = ra * pitch, min(rows, ra * pitch + room_size)
            if wall < cols and hi > lo:
                obstacles[int(rng.integers(lo, hi)), wall] = False

    # Doors along a random spanning tree over the rooms, then extra doors.
    _, edges = _random_tree_edges(rng, n_r, n_c)
    tree = {tuple(sorted(edge)) for edge in edges}
    for a, b in edges:
        door(a, b)
    for r in range(n_r):
        for c in range(n_c):
            for nxt in ((r + 1, c), (r, c + 1)):
                if nxt[0] < n_r and nxt[1] < n_c and ((r, c), nxt) not in tree:
                    if rng.random() < extra_door_p:
                        door((r, c), nxt)
    free = ~obstacles
    labels, count = ndimage.label(free, structure=FOUR_CONNECTED)
    if count > 1:  # rooms cut by the map edge can lose their doors: keep the largest part
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        obstacles |= labels != int(sizes.argmax())
    return GridMap(obstacles, name=f"rooms-{rows}-{cols}-{room_size}")


def maze(rng: np.random.Generator, rows: int, cols: int, corridor: int = 1) -> GridMap:
    """A perfect maze (randomised depth-first search) with corridors ``corridor`` cells wide."""
    _check_size(rows, cols)
    if corridor < 1:
        raise ValueError(f"corridor must be at least 1, got {corridor}")
    pitch = corridor + 1
    n_r = max(1, (rows - 1) // pitch) if rows > corridor else 1
    n_c = max(1, (cols - 1) // pitch) if cols > corridor else 1
    obstacles = np.ones((rows, cols), dtype=bool)

    def origin(r: int, c: int) -> tuple[int, int]:
        return (
            min(1 + r * pitch, rows - 1) if rows > corridor else 0,
            min(1 + c * pitch, cols - 1) if cols > corridor else 0,
        )

    def carve(r0: int, c0: int, r1: int, c1: int) -> None:
        obstacles[max(0, r0) : min(rows, r1), max(0, c0) : min(cols, c1)] = False

    root, edges = _random_tree_edges(rng, n_r, n_c)
    r0, c0 = origin(*root)
    carve(r0, c0, r0 + corridor, c0 + corridor)
    for a, b in edges:
        (ar, ac), (br, bc) = origin(*a), origin(*b)
        carve(min(ar, br), min(ac, bc), max(ar, br) + corridor, max(ac, bc) + corridor)
    return GridMap(obstacles, name=f"maze-{rows}-{cols}-{corridor}")


_KINDS: dict[str, Callable[..., GridMap]] = {
    "empty": empty,
    "random": random_obstacles,
    "blobs": blobs,
    "rooms": rooms,
    "maze": maze,
}


def generator_from_spec(spec: str) -> MapGenerator:
    """A generator from a name ``kind-rows-cols[-param]``.

    Kinds: ``empty-R-C``; ``random-R-C-P`` (P % single-cell obstacles); ``blobs-R-C-P``
    (P % rectangles); ``rooms-R-C-S`` (rooms of side S); ``maze-R-C-W`` (corridors W wide).

    Examples:
        >>> gen = generator_from_spec("random-16-16-10")
        >>> gen(np.random.default_rng(0)).shape
        (16, 16)
    """
    parts = spec.split("-")
    kind = parts[0]
    if kind not in _KINDS:
        raise ValueError(f"unknown generator kind {kind!r} in {spec!r}; kinds: {', '.join(_KINDS)}")
    try:
        numbers = [int(p) for p in parts[1:]]
    except ValueError:
        raise ValueError(
            f"generator spec {spec!r}: expected {kind}-ROWS-COLS[-PARAM] with integers"
        ) from None
    expected = 2 if kind == "empty" else 3
    if len(numbers) != expected:
        raise ValueError(f"generator spec {spec!r}: expected {expected} numbers after {kind!r}")
    rows, cols = numbers[0], numbers[1]
    if rows < 1 or cols < 1:
        raise ValueError(f"generator spec {spec!r}: the map size must be positive, got {rows} x {cols}")
    # The parameter is checked here, not first when a map is generated (at an env's reset).
    if kind in ("random", "blobs") and not 0 <= numbers[2] < 100:
        raise ValueError(f"generator spec {spec!r}: the obstacle percentage must be in [0, 100), got {numbers[2]}")
    if kind in ("rooms", "maze") and numbers[2] < 1:
        raise ValueError(f"generator spec {spec!r}: the {kind} parameter must be at least 1, got {numbers[2]}")
    func = _KINDS[kind]
    if kind == "empty":
        return functools.partial(func, rows=rows, cols=cols)
    if kind in ("random", "blobs"):
        return functools.partial(func, rows=rows, cols=cols, ratio=numbers[2] / 100.0)
    if kind == "rooms":
        return functools.partial(func, rows=rows, cols=cols, room_size=numbers[2])
    return functools.partial(func, rows=rows, cols=cols, corridor=numbers[2])


#: The paper's maps (Huang, Li, Zhao; Sections 4.1 and 4.2), regenerated with fixed seeds.
PAPER_MAPS: dict[str, tuple[int, Callable[[np.random.Generator], GridMap]]] = {
    "paper-a": (101, functools.partial(blobs, rows=64, cols=64, ratio=0.101, max_size=8, aligned=True)),
    "paper-b": (296, functools.partial(blobs, rows=64, cols=64, ratio=0.296, max_size=8, aligned=True)),
    "paper-c": (435, functools.partial(blobs, rows=64, cols=64, ratio=0.435, max_size=8, aligned=True)),
    "paper-d": (
        138,
        functools.partial(blobs, rows=32, cols=32, ratio=0.138, max_size=4, single_share=0.06, aligned=True),
    ),
    "paper-e": (
        223,
        functools.partial(blobs, rows=32, cols=32, ratio=0.223, max_size=4, single_share=0.1, aligned=True),
    ),
}


def paper_map(name: str) -> GridMap:
    """Regenerate one of the paper's maps (``paper-a`` ... ``paper-e``) from its fixed seed."""
    if name not in PAPER_MAPS:
        raise ValueError(f"unknown paper map {name!r}; choose from {', '.join(PAPER_MAPS)}")
    seed, make = PAPER_MAPS[name]
    grid = make(np.random.default_rng(seed))
    return GridMap(grid.obstacles, name=name)
