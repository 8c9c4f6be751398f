"""The two-level map model: robot-sized fine cells and 2 x 2 mega cells.

Huang, Li and Zhao (Section 2.1.1) and Gabriely and Rimon ("Spanning-tree based coverage of
continuous areas by a mobile robot", AMAI 31, 2001) divide and plan on mega cells made of four
adjacent fine cells. A mega cell is free only when all four sub-cells are free; odd map sizes
are padded with obstacles. Free fine cells that belong to no free mega cell are the paper's
"small cells" (Section 3.2), which plain STC cannot cover.

Mega cell ``(R, C)`` holds the fine cells ``(2R + a, 2C + b)`` for ``a, b`` in ``{0, 1}``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def pad_even(mask: np.ndarray, value: bool) -> np.ndarray:
    """Pad a ``(rows, cols)`` mask at the bottom / right to even sizes with ``value``."""
    rows, cols = mask.shape
    # np.pad's set-up costs more than the copy on the small crops this is called for (thousands per plan).
    padded = np.full((rows + rows % 2, cols + cols % 2), value, dtype=mask.dtype)
    padded[:rows, :cols] = mask
    return padded


def mega_free_mask(free: np.ndarray) -> np.ndarray:
    """``(ceil(rows/2), ceil(cols/2))`` mask: True where all four sub-cells are free."""
    padded = pad_even(np.asarray(free, dtype=bool), False)
    return padded[0::2, 0::2] & padded[0::2, 1::2] & padded[1::2, 0::2] & padded[1::2, 1::2]


def to_fine(mega: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Upsample a mega-cell array to the fine grid (each value repeated 2 x 2), cropped to ``shape``."""
    return from_blocks(mega, 2, shape)


def full_mega_cells(territory: np.ndarray) -> np.ndarray:
    """Mega cells whose four sub-cells all lie in the fine mask ``territory``."""
    return mega_free_mask(territory)


def partial_mega_cells(territory: np.ndarray, min_cells: int = 3) -> np.ndarray:
    """Mega cells with at least ``min_cells`` of their four sub-cells in the fine mask ``territory``."""
    padded = pad_even(np.asarray(territory, dtype=bool), False).astype(np.int8)
    count = padded[0::2, 0::2] + padded[0::2, 1::2] + padded[1::2, 0::2] + padded[1::2, 1::2]
    return count >= min_cells


@dataclass(frozen=True)
class MegaGrid:
    """Mega-cell view of a fine free mask.

    Attributes:
        fine_free: ``(rows, cols)`` free fine cells considered (e.g. the reachable ones).
        mega_free: ``(ceil(rows/2), ceil(cols/2))`` free mega cells.
        small_cells: ``(rows, cols)`` free fine cells in no free mega cell.
    """

    fine_free: np.ndarray
    mega_free: np.ndarray
    small_cells: np.ndarray

    @classmethod
    def from_free(cls, free: np.ndarray) -> MegaGrid:
        free = np.asarray(free, dtype=bool)
        mega = mega_free_mask(free)
        small = free & ~to_fine(mega, free.shape)
        return cls(fine_free=free, mega_free=mega, small_cells=small)

    @property
    def shape(self) -> tuple[int, int]:
        """Mega grid shape ``(ceil(rows/2), ceil(cols/2))``."""
        return (int(self.mega_free.shape[0]), int(self.mega_free.shape[1]))


def block_sums(mask: np.ndarray, values: np.ndarray, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """Blocks of ``factor x factor`` cells (the last ones cut by the map's edge): per block
    whether it holds a True cell of ``mask``, and the sum of ``values`` over those cells.

    With ``mask`` the free mega cells this is the grid of "mega cells of mega cells" on which
    DARP divides large maps (:func:`planners.paper.darp.darp`).
    """
    if factor < 1:
        raise ValueError(f"factor must be a positive integer, got {factor}")
    rows, cols = mask.shape
    blocks = (-(-rows // factor), -(-cols // factor))
    padded = np.zeros((blocks[0] * factor, blocks[1] * factor))
    padded[:rows, :cols] = np.where(mask, values, 0.0)
    occupied = np.zeros(padded.shape, dtype=bool)
    occupied[:rows, :cols] = mask
    shape4 = (blocks[0], factor, blocks[1], factor)
    return np.asarray(occupied.reshape(shape4).any(axis=(1, 3))), padded.reshape(shape4).sum(axis=(1, 3))


def from_blocks(blocks: np.ndarray, factor: int, shape: tuple[int, int]) -> np.ndarray:
    """Each block's value repeated over its ``factor x factor`` cells, cropped to ``shape``."""
    return np.repeat(np.repeat(blocks, factor, axis=0), factor, axis=1)[: shape[0], : shape[1]]
