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


def spread_starts(grid_map: GridMap, n_robots: int, rng: np.random.Generator) -> list[Cell]:
    """Starts spread uniformly over the largest free component (the paper's set-up).

    Runs Lloyd's k-means on the coordinates of the free cells (k-means++ seeding from ``rng``),
    so each robot sits near the centre of an equal-area patch, then snaps each centre to the
    nearest distinct free cell.
    """
    cells = np.argwhere(_main_component(grid_map)).astype(float)
    if n_robots > len(cells):
        raise ValueError(f"{n_robots} robots but the largest free component has only {len(cells)} cells")
    # k-means++ seeding.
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
        sums = np.stack(
            [np.bincount(owner, rows, n_robots), np.bincount(owner, cols, n_robots)], axis=1
        )
        moved = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], centres)
        if np.allclose(moved, centres):
            break
        centres = moved
    taken = np.zeros(len(cells), dtype=bool)
    tree = cKDTree(cells)
    starts: list[Cell] = []
    for centre in centres:
        k = min(len(cells), n_robots + 1)
        _, order = tree.query(centre, k=k)
        order = np.atleast_1d(order)
        free_choice = next((int(i) for i in order if not taken[i]), None)
        if free_choice is None:
            free_choice = int(np.flatnonzero(~taken)[0])
        taken[free_choice] = True
        starts.append((int(cells[free_choice, 0]), int(cells[free_choice, 1])))
    return starts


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
    """
    if isinstance(starts, str):
        if starts not in START_MODES:
            raise ValueError(
                f"unknown starts mode {starts!r}; use one of {START_MODES} or a list of (row, col)"
            )
        if n_robots is None or n_robots < 1:
            raise ValueError(f"n_robots must be a positive integer, got {n_robots!r}")
        if n_robots > grid_map.n_free:
            raise ValueError(f"{n_robots} robots but the map has only {grid_map.n_free} free cells")
        make = spread_starts if starts == "spread" else random_starts
        return grid_map.validate_starts(make(grid_map, n_robots, rng))
    cells = grid_map.validate_starts(starts)
    if n_robots is not None and n_robots != len(cells):
        raise ValueError(f"n_robots={n_robots} but {len(cells)} starts were given")
    return cells
