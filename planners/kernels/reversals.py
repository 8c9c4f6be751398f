"""The turn-saving sub-walk reversals (:func:`planners.walks.walk_search.two_opt`), compiled.

The same search in the same order with the same work count: for each position ``i``, the
positions ``j > i`` of the four neighbours of ``path[i - 1]`` in increasing order, the first
reversal of ``path[i..j]`` that saves turns is made. The positions of each cell are kept in a
compressed table (``slots[first[c]:first[c + 1]]`` in increasing order); a reversal of
``i..j`` mirrors, per cell, the run of its positions inside ``i..j`` (which keeps them sorted).
"""

from __future__ import annotations

import numpy as np

from planners.kernels.jit import kernel
from planners.kernels.steps import heading_of


@kernel
def quarters(a: int, b: int) -> int:
    """Quarter turns from heading ``a`` to ``b`` (0 when either is -1: no move)."""
    if a < 0 or b < 0:
        return 0
    d = (b - a + 4) % 4
    return 2 if d == 2 else (1 if d else 0)


@kernel
def cell_slots(flat: np.ndarray, cells: int) -> tuple[np.ndarray, np.ndarray]:
    """The positions of each cell of ``flat`` in increasing order: ``(first, slots)``."""
    first = np.zeros(cells + 1, dtype=np.int64)
    for k in range(flat.size):
        first[flat[k] + 1] += 1
    for c in range(cells):
        first[c + 1] += first[c]
    fill = first[:-1].copy()
    slots = np.empty(flat.size, dtype=np.int64)
    for k in range(flat.size):
        slots[fill[flat[k]]] = k
        fill[flat[k]] += 1
    return first, slots


@kernel
def reverse(
    flat: np.ndarray,
    moves: np.ndarray,
    first: np.ndarray,
    slots: np.ndarray,
    seen: np.ndarray,
    i: int,
    j: int,
    width: int,
    tick: int,
) -> None:
    """Reverse positions ``i..j`` (``1 <= i < j``) of ``flat`` and bring ``moves`` and the
    position table up to date; ``seen[c] == tick`` marks the cells done in this reversal."""
    n = flat.size
    flat[i : j + 1] = flat[i : j + 1][::-1].copy()
    inner = moves[i + 1 : j + 1][::-1].copy()
    for k in range(inner.size):
        moves[i + 1 + k] = (inner[k] + 2) % 4
    moves[i] = heading_of(flat[i] - flat[i - 1], width)
    if j + 1 < n:
        moves[j + 1] = heading_of(flat[j + 1] - flat[j], width)
    for k in range(i, j + 1):
        c = flat[k]
        if seen[c] == tick:
            continue
        seen[c] = tick
        lo, hi = first[c], first[c + 1]
        while slots[lo] < i:
            lo += 1
        top = lo
        while top < hi and slots[top] <= j:
            top += 1
        run = slots[lo:top][::-1].copy()
        for t in range(run.size):
            slots[lo + t] = i + j - run[t]


@kernel
def two_opt_kernel(flat: np.ndarray, width: int, cells: int, keep_end: bool, budget: int) -> np.ndarray:
    """``flat`` (a walk of flat indices on a grid of row length ``width`` and ``cells`` cells;
    changed in place and returned) with the reversals made that save turns."""
    n = flat.size
    moves = np.empty(n, dtype=np.int64)
    moves[0] = -1
    for k in range(1, n):
        moves[k] = heading_of(flat[k] - flat[k - 1], width)
    first, slots = cell_slots(flat, cells)
    seen = np.full(cells, -1, dtype=np.int64)
    offsets = np.array([-width, -1, width, 1], dtype=np.int64)
    work = 0
    reversals = 0
    i = 1
    while i < n - 1 and work < budget:
        found = best_reversal(flat, moves, first, slots, offsets, i, keep_end, width)
        work += found[1]
        if found[0] < 0:
            i += 1
            continue
        reversals += 1
        reverse(flat, moves, first, slots, seen, i, found[0], width, reversals)
        work += n
    return flat


@kernel
def best_reversal(
    flat: np.ndarray,
    moves: np.ndarray,
    first: np.ndarray,
    slots: np.ndarray,
    offsets: np.ndarray,
    i: int,
    keep_end: bool,
    width: int,
) -> tuple[int, int]:
    """The first ``j`` whose reversal ``i..j`` saves turns (-1: none), and the candidates examined."""
    n = flat.size
    m = moves
    p = flat[i - 1]
    before = m[i - 1] if i >= 2 else -1
    work = 0
    for a in range(4):
        c = p + offsets[a]
        for s in range(first[c], first[c + 1]):
            j = slots[s]
            work += 1
            if j <= i:
                continue
            if j + 1 < n:
                b = heading_of(flat[j + 1] - flat[i], width)
                if b < 0:
                    continue
                after = m[j + 2] if j + 2 < n else -1
                back = (m[j] + 2) % 4
                last = (m[i + 1] + 2) % 4
                old = quarters(before, m[i]) + quarters(m[i], m[i + 1]) + quarters(m[j], m[j + 1])
                old += quarters(m[j + 1], after)
                new = quarters(before, a) + quarters(a, back) + quarters(last, b) + quarters(b, after)
            elif keep_end:
                continue
            else:
                old = quarters(before, m[i]) + quarters(m[i], m[i + 1])
                new = quarters(before, a) + quarters(a, (m[j] + 2) % 4)
            if new < old:
                return j, work
    return -1, work
