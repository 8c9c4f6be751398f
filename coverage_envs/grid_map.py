"""The grid map value type shared by the environments, planners and baselines.

Coordinates are ``(row, col)`` everywhere; ``row`` grows downwards (row 0 is the top of the
map as it is printed). Arrays have shape ``(rows, cols)``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from scipy import ndimage

from coverage_envs.map_text import ascii_obstacles

Cell = tuple[int, int]

#: 4-connectivity structuring element for :func:`scipy.ndimage.label`.
FOUR_CONNECTED = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def as_cell(value: Any) -> Cell | None:
    """``value`` as an int ``(row, col)`` tuple, or ``None`` when it is not a pair of integers
    (``int()`` would truncate 0.5 to 0, and a ``bool`` is no coordinate: neither is one)."""
    try:
        if len(value) != 2 or any(isinstance(v, (bool, np.bool_)) or int(v) != v for v in value):
            return None
        return (int(value[0]), int(value[1]))
    except (TypeError, ValueError, OverflowError):
        return None


@dataclass(frozen=True, eq=False)
class GridMap:
    """An occupancy grid of robot-sized cells.

    Attributes:
        obstacles: Boolean array of shape ``(rows, cols)``; ``True`` marks a blocked cell.
            Stored as a read-only copy.
        name: A human-readable name (the bundled map name or the file stem), may be empty.
    """

    obstacles: np.ndarray
    name: str = field(default="")

    def __post_init__(self) -> None:
        array = np.asarray(self.obstacles)
        if array.ndim != 2:
            raise ValueError(f"obstacles must be a 2-D array (rows, cols), got shape {array.shape}")
        if array.shape[0] == 0 or array.shape[1] == 0:
            raise ValueError(f"a map needs at least one row and one column, got shape {array.shape}")
        if array.dtype != np.bool_:
            if not np.isin(array, (0, 1)).all():
                raise ValueError("obstacles must be boolean (or 0/1), got other values")
            array = array.astype(bool)
        array = np.array(array, dtype=bool, copy=True)
        array.setflags(write=False)
        object.__setattr__(self, "obstacles", array)

    # -- shape -----------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return (int(self.obstacles.shape[0]), int(self.obstacles.shape[1]))

    @property
    def rows(self) -> int:
        return self.shape[0]

    @property
    def cols(self) -> int:
        return self.shape[1]

    # -- derived masks ---------------------------------------------------------------------
    @cached_property
    def free(self) -> np.ndarray:
        """Boolean ``(rows, cols)`` mask of passable cells (read-only)."""
        mask = ~self.obstacles
        mask.setflags(write=False)
        return mask

    @property
    def n_free(self) -> int:
        return int(self.free.sum())

    @property
    def obstacle_ratio(self) -> float:
        """Share of blocked cells among all cells."""
        return float(self.obstacles.mean())

    @cached_property
    def _components(self) -> tuple[np.ndarray, int]:
        labels, count = ndimage.label(self.free, structure=FOUR_CONNECTED)
        labels.setflags(write=False)
        return labels, int(count)

    @property
    def component_labels(self) -> np.ndarray:
        """``(rows, cols)`` int array: 0 for obstacles, 1..n for the 4-connected free components."""
        return self._components[0]

    @property
    def n_components(self) -> int:
        """Number of 4-connected free components."""
        return self._components[1]

    # -- queries ---------------------------------------------------------------------------
    def in_bounds(self, cell: Sequence[int]) -> bool:
        row, col = int(cell[0]), int(cell[1])
        return 0 <= row < self.rows and 0 <= col < self.cols

    def is_free(self, cell: Sequence[int]) -> bool:
        """True when ``cell`` is inside the map and not an obstacle."""
        return self.in_bounds(cell) and not bool(self.obstacles[int(cell[0]), int(cell[1])])

    def reachable_mask(self, starts: Iterable[Sequence[int]]) -> np.ndarray:
        """Free cells 4-connected to at least one of ``starts`` (which must be free)."""
        labels = self.component_labels
        ids = {int(labels[int(r), int(c)]) for r, c in starts}
        ids.discard(0)
        if not ids:
            return np.zeros(self.shape, dtype=bool)
        return np.isin(labels, sorted(ids))

    def validate_starts(self, starts: Iterable[Sequence[int]]) -> list[Cell]:
        """Check robot start cells and return them as ``(row, col)`` int tuples.

        Raises:
            ValueError: naming the robot, when a start is malformed, off the map, on an
                obstacle or shared with another robot, or when there are more robots than
                free cells.
        """
        if isinstance(starts, (str, bytes)) or not isinstance(starts, Iterable):
            raise ValueError(f"starts must be a sequence of (row, col) cells, got {starts!r}")
        cells: list[Cell] = []
        seen: dict[Cell, int] = {}
        for robot, start in enumerate(starts):
            cell = as_cell(start)
            if cell is None:
                raise ValueError(f"robot {robot}: start {start!r} is not a (row, col) pair of integers")
            row, col = cell
            if not self.in_bounds((row, col)):
                raise ValueError(
                    f"robot {robot}: start (row={row}, col={col}) is off the map "
                    f"of {self.rows} rows x {self.cols} cols"
                )
            if self.obstacles[row, col]:
                raise ValueError(f"robot {robot}: start (row={row}, col={col}) is on an obstacle")
            if (row, col) in seen:
                raise ValueError(
                    f"robots {seen[(row, col)]} and {robot} share the start (row={row}, col={col})"
                )
            seen[(row, col)] = robot
            cells.append((row, col))
        if not cells:
            raise ValueError("at least one robot start is needed")
        if len(cells) > self.n_free:
            raise ValueError(f"{len(cells)} robots but the map has only {self.n_free} free cells")
        return cells

    # -- text form -------------------------------------------------------------------------
    def to_ascii(self) -> str:
        """``.`` for free and ``@`` for blocked cells, one line per row."""
        table = np.array([".", "@"])
        return "\n".join("".join(row) for row in table[self.obstacles.astype(np.intp)])

    @classmethod
    def from_ascii(cls, text: str, name: str = "") -> GridMap:
        """Parse a plain ASCII map (:func:`coverage_envs.map_text.ascii_obstacles`)."""
        return cls(ascii_obstacles(text, source=name or "<string>"), name=name)

    # -- value semantics -------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GridMap):
            return NotImplemented
        return self.shape == other.shape and bool(np.array_equal(self.obstacles, other.obstacles))

    def __hash__(self) -> int:
        return hash((self.shape, self.obstacles.tobytes()))

    def __repr__(self) -> str:
        label = f"{self.name!r}, " if self.name else ""
        return (
            f"GridMap({label}{self.rows}x{self.cols}, obstacle_ratio={self.obstacle_ratio:.3f}, "
            f"components={self.n_components})"
        )

    def __getstate__(self) -> dict[str, object]:
        return {"obstacles": np.array(self.obstacles), "name": self.name}

    def __setstate__(self, state: dict[str, object]) -> None:
        array = np.array(state["obstacles"], dtype=bool)
        array.setflags(write=False)
        object.__setattr__(self, "obstacles", array)
        object.__setattr__(self, "name", state["name"])
