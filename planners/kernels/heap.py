"""A binary min-heap of rows ``(k1, k2, k3, p1, p2)`` in a float64 array, ordered by ``(k1, k2, k3)``.

Where every pushed key is distinct (the searches here make ``k3`` unique), the order of pops is
the sorted order of the keys, whatever the heap's layout: the same as Python's :mod:`heapq` on
the same tuples. Integers are stored exactly (all are below 2**53).
"""

from __future__ import annotations

import numpy as np

from planners.kernels.jit import kernel


@kernel
def less(heap: np.ndarray, a: int, b: int) -> bool:
    """Whether row ``a``'s key is below row ``b``'s."""
    for k in range(3):
        if heap[a, k] != heap[b, k]:
            return bool(heap[a, k] < heap[b, k])
    return False


@kernel
def swap(heap: np.ndarray, a: int, b: int) -> None:
    """Exchange rows ``a`` and ``b``."""
    for k in range(5):
        heap[a, k], heap[b, k] = heap[b, k], heap[a, k]


@kernel
def push(heap: np.ndarray, size: int, k1: float, k2: float, k3: float, p1: float, p2: float) -> np.ndarray:
    """``heap`` (``size`` rows used) with the row pushed; grown (a copy) when full."""
    if size == heap.shape[0]:
        bigger = np.empty((2 * size + 16, 5), dtype=np.float64)
        bigger[:size] = heap[:size]
        heap = bigger
    heap[size, 0], heap[size, 1], heap[size, 2], heap[size, 3], heap[size, 4] = k1, k2, k3, p1, p2
    child = size
    while child > 0:
        up = (child - 1) // 2
        if not less(heap, child, up):
            break
        swap(heap, child, up)
        child = up
    return heap


@kernel
def pop(heap: np.ndarray, size: int) -> np.ndarray:
    """Remove the least row of ``heap`` (``size`` rows used, ``size >= 1``) and return a copy of it."""
    top = heap[0].copy()
    size -= 1
    heap[0] = heap[size]
    node = 0
    while True:
        child = 2 * node + 1
        if child >= size:
            break
        if child + 1 < size and less(heap, child + 1, child):
            child += 1
        if not less(heap, child, node):
            break
        swap(heap, child, node)
        node = child
    return top
