"""A territory mask padded by one blocked cell on every side, addressed by flat indices.

The walks step through Python lists of flat indices (no numpy scalar indexing per step, no
bounds checks: every neighbour of a territory cell exists in the padded grid). Cell
``(r, c)`` is index ``(r + 1) * width + c + 1`` with ``width = cols + 2``; the four moves are
the offsets up, left, down, right (the UF priority order, :data:`planners.paper.distances.NEIGHBOURS`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from coverage_envs.grid_map import Cell


@dataclass(frozen=True)
class PaddedGrid:
    """The padded territory: ``inside[i]`` per flat index ``i``, and the index arithmetic."""

    rows: int
    cols: int
    padded: np.ndarray

    @classmethod
    def of(cls, territory: np.ndarray) -> PaddedGrid:
        """The padded grid of the ``(rows, cols)`` bool mask ``territory``."""
        territory = np.asarray(territory, dtype=bool)
        rows, cols = territory.shape
        return cls(rows, cols, framed(territory))

    @property
    def width(self) -> int:
        return self.cols + 2

    @property
    def inside(self) -> list[bool]:
        """Per flat padded index: whether the cell is in the territory (a new list)."""
        return self.padded.ravel().tolist()

    def offsets(self, priority: int = 0) -> tuple[int, int, int, int]:
        """The flat offsets up, left, down, right, rotated by ``priority`` places."""
        w = self.width
        base = (-w, -1, w, 1)
        p = priority % 4
        return base[p:] + base[:p]  # type: ignore[return-value]

    def index(self, cell: Cell) -> int:
        return (cell[0] + 1) * self.width + cell[1] + 1

    def start_index(self, start: Cell) -> int:
        """The index of ``start``; ``ValueError`` when it is not in the territory."""
        pos = self.index(start)
        if not self.padded.ravel()[pos]:
            raise ValueError(f"start {start} is not in the territory")
        return pos

    def cells(self, indices: Iterable[int]) -> list[Cell]:
        """The ``(row, col)`` cells of flat padded ``indices``."""
        w = self.width
        return [(i // w - 1, i % w - 1) for i in indices]


def framed(mask: np.ndarray) -> np.ndarray:
    """``np.pad(mask, 1)`` (a frame of zeros / ``False``), without np.pad's set-up cost."""
    out = np.zeros((mask.shape[0] + 2, mask.shape[1] + 2), dtype=mask.dtype)
    out[1:-1, 1:-1] = mask
    return out
