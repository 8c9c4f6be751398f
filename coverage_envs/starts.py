"""Robot start positions: explicit cells, ``"spread"`` over the free space, or ``"random"``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from coverage_envs.grid_map import Cell, GridMap

START_MODES = ("spread", "random")


def _main_component(grid_map: GridMap) -> np.ndarray:
    """Mask of the largest 4-connected free component."""
    labels = grid_map.component_labels
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(sizes.argmax())


#: The last map's main-component cells and their k-d tree (maps are reused episode after episode).
_CELLS_CACHE: list[tuple[GridMap, np.ndarray, cKDTree]] = []


def _main_cells(grid_map: GridMap) -> tuple[np.ndarray, cKDTree]:
    """``(cells, 2)`` float (row, col) of the main component, read-only, and a k-d tree of them."""
    if _CELLS_CACHE and _CELLS_CACHE[0][0] is grid_map:
        return _CELLS_CACHE[0][1], _CELLS_CACHE[0][2]
    cells = np.argwhere(_main_component(grid_map)).astype(float)
    cells.setflags(write=False)
    tree = cKDTree(cells)
    _CELLS_CACHE[:] = [(grid_map, cells, tree)]
    return cells, tree


#: Spread starts run k-means on at most this many free cells, drawn from the RNG (maps whose
#: main component is no larger use every cell, exactly as before the cap existed).
KMEANS_MAX_POINTS = 1500
#: On a subsample, Lloyd's iterations stop once no centre moves by this many cells (or after
#: ``KMEANS_SUBSAMPLE_ITERATIONS``).
KMEANS_TOLERANCE = 0.1
KMEANS_SUBSAMPLE_ITERATIONS = 12


def spread_starts(grid_map: GridMap, n_robots: int, rng: np.random.Generator) -> list[Cell]:
    """Starts spread uniformly over the largest free component (the paper's set-up).

    Runs Lloyd's k-means on the coordinates of the free cells (k-means++ seeding from ``rng``),
    so each robot sits near the centre of an equal-area patch, then snaps each centre to the
    nearest distinct free cell. On a component of more than :data:`KMEANS_MAX_POINTS` cells the
    k-means runs on that many cells drawn from ``rng`` (a uniform subsample has the same
    equal-area patches, up to sampling noise), for at most
    :data:`KMEANS_SUBSAMPLE_ITERATIONS` iterations; the snapping still considers every cell.
    """
    cells, tree = _main_cells(grid_map)
    if n_robots > len(cells):
        raise ValueError(f"{n_robots} robots but the largest free component has only {len(cells)} cells")
    subsample = len(cells) > KMEANS_MAX_POINTS
    if subsample:
        chosen = np.sort(rng.choice(len(cells), size=KMEANS_MAX_POINTS, replace=False))
        points = cells[chosen]
        centres = _kmeans_sampled(points, n_robots, rng)
    else:
        centres = _kmeans(cells, n_robots, rng)
    taken = np.zeros(len(cells), dtype=bool)
    k = min(len(cells), n_robots + 1)
    if subsample:
        # One batched query (the same neighbours as one query per centre).
        orders = np.asarray(tree.query(centres, k=k)[1]).reshape(n_robots, -1)
    starts: list[Cell] = []
    for index, centre in enumerate(centres):
        if subsample:
            order = orders[index]
        else:
            _, order = tree.query(centre, k=k)
            order = np.atleast_1d(order)
        free_choice = next((int(i) for i in order if not taken[i]), None)
        if free_choice is None:
            free_choice = int(np.flatnonzero(~taken)[0])
        taken[free_choice] = True
        starts.append((int(cells[free_choice, 0]), int(cells[free_choice, 1])))
    return starts


def _kmeans_sampled(points: np.ndarray, n_robots: int, rng: np.random.Generator) -> np.ndarray:
    """``(n_robots, 2)`` Lloyd's k-means centres of a subsample ``points`` (k-means++ seeding
    from ``rng``), at most :data:`KMEANS_SUBSAMPLE_ITERATIONS` iterations, stopping once no
    centre moves by :data:`KMEANS_TOLERANCE` cells."""
    rows, cols = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
    first = int(rng.integers(len(points)))
    picks = [first]
    closest = (rows - rows[first]) ** 2 + (cols - cols[first]) ** 2
    for _ in range(1, n_robots):
        # k-means++: draw a point with probability proportional to ``closest`` (zero-weight
        # points, the centres already picked among them, cannot be drawn).
        cdf = np.cumsum(closest)
        total = float(cdf[-1])
        if total > 0:
            index = min(int(np.searchsorted(cdf, rng.random() * total, side="right")), len(points) - 1)
        else:
            index = int(rng.integers(len(points)))
        picks.append(index)
        np.minimum(closest, (rows - rows[index]) ** 2 + (cols - cols[index]) ** 2, out=closest)
    centres = points[picks]
    # Nearest centre by |x|^2 - 2 x.c + |c|^2, dropping |x|^2 (the same for every centre), in
    # elementwise float32 operations: a matrix product (BLAS) rounds in a CPU-dependent way
    # (fused multiply-adds or not), which could move a near-tie and the starts between machines.
    rows32, cols32 = rows.astype(np.float32)[:, None], cols.astype(np.float32)[:, None]
    for _ in range(KMEANS_SUBSAMPLE_ITERATIONS):
        twice = (-2.0 * centres).astype(np.float32)
        distance = rows32 * twice[:, 0]
        distance += cols32 * twice[:, 1]
        distance += (centres**2).sum(axis=1).astype(np.float32)
        owner = distance.argmin(axis=1)
        counts = np.bincount(owner, minlength=n_robots)
        sums = np.stack([np.bincount(owner, rows, n_robots), np.bincount(owner, cols, n_robots)], axis=1)
        moved = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], centres)
        shift = float(np.abs(moved - centres).max())
        centres = moved
        if shift < KMEANS_TOLERANCE:
            break
    return centres


def _kmeans(cells: np.ndarray, n_robots: int, rng: np.random.Generator) -> np.ndarray:
    """``(n_robots, 2)`` Lloyd's k-means centres of ``cells`` (k-means++ seeding from ``rng``),
    up to 30 iterations, stopping once the centres no longer move (``np.allclose``)."""
    centres = np.empty((n_robots, 2))
    centres[0] = cells[int(rng.integers(len(cells)))]
    closest = ((cells - centres[0]) ** 2).sum(axis=1)
    for k in range(1, n_robots):
        total = closest.sum()
        index = int(rng.choice(len(cells), p=closest / total)) if total > 0 else int(rng.integers(len(cells)))
        centres[k] = cells[index]
        closest = np.minimum(closest, ((cells - centres[k]) ** 2).sum(axis=1))
    rows, cols = np.ascontiguousarray(cells[:, 0]), np.ascontiguousarray(cells[:, 1])
    rows32, cols32 = rows.astype(np.float32), cols.astype(np.float32)
    distance = np.empty((len(cells), n_robots), dtype=np.float32)
    scratch = np.empty_like(distance)
    for _ in range(30):
        # Nearest centre of each cell (a dense (cells, robots) distance table: faster than a
        # k-d tree for these sizes; float32 is exact enough for grid coordinates).
        np.subtract.outer(rows32, centres[:, 0].astype(np.float32), out=distance)
        np.square(distance, out=distance)
        np.subtract.outer(cols32, centres[:, 1].astype(np.float32), out=scratch)
        np.square(scratch, out=scratch)
        distance += scratch
        owner = distance.argmin(axis=1)
        counts = np.bincount(owner, minlength=n_robots)
        sums = np.stack([np.bincount(owner, rows, n_robots), np.bincount(owner, cols, n_robots)], axis=1)
        moved = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], centres)
        if np.allclose(moved, centres):
            break
        centres = moved
    return centres


def random_starts(grid_map: GridMap, n_robots: int, rng: np.random.Generator) -> list[Cell]:
    """Distinct starts drawn uniformly from the largest free component."""
    cells = np.argwhere(_main_component(grid_map))
    if n_robots > len(cells):
        raise ValueError(f"{n_robots} robots but the largest free component has only {len(cells)} cells")
    chosen = rng.choice(len(cells), size=n_robots, replace=False)
    return [(int(cells[i, 0]), int(cells[i, 1])) for i in chosen]


def resolve_starts(
    grid_map: GridMap,
    starts: str | Sequence[Sequence[int]],
    n_robots: int | None,
    rng: np.random.Generator,
) -> list[Cell]:
    """Turn a starts specification into validated ``(row, col)`` cells.

    Args:
        grid_map: The map.
        starts: ``"spread"``, ``"random"`` or an explicit list of ``(row, col)`` cells.
        n_robots: Number of robots; required for the named modes, checked against an explicit
            list when given.
        rng: Random generator used by the named modes.

    Raises:
        ValueError: for an unknown mode, bad cells, or an ``n_robots`` that is not a positive
            integer (``bool`` and ``float`` are not robot counts) or does not match the list.
        TypeError: when a named mode gets an ``rng`` that is not a ``numpy.random.Generator``.
    """
    if n_robots is not None and (isinstance(n_robots, (bool, np.bool_)) or not isinstance(n_robots, (int, np.integer))):
        raise ValueError(f"n_robots must be a positive integer, got {n_robots!r}")
    if isinstance(starts, str):
        if starts not in START_MODES:
            raise ValueError(f"unknown starts mode {starts!r}; use one of {START_MODES} or a list of (row, col)")
        if n_robots is None or n_robots < 1:
            raise ValueError(f"n_robots must be a positive integer, got {n_robots!r}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(
                f"rng must be a numpy.random.Generator (e.g. np.random.default_rng(seed)), got {type(rng).__name__}"
            )
        if n_robots > grid_map.n_free:
            raise ValueError(f"{n_robots} robots but the map has only {grid_map.n_free} free cells")
        make = spread_starts if starts == "spread" else random_starts
        return grid_map.validate_starts(make(grid_map, n_robots, rng))
    cells = grid_map.validate_starts(starts)
    if n_robots is not None and n_robots != len(cells):
        raise ValueError(f"n_robots={n_robots} but {len(cells)} starts were given")
    return cells
