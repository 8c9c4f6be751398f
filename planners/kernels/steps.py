"""Shared pieces of the kernels: the heading of a flat step, a leg read off a search tree."""

from __future__ import annotations

import numpy as np

from planners.kernels.buffers import room
from planners.kernels.jit import kernel


@kernel
def heading_of(step: int, width: int) -> int:
    """The heading (up, left, down, right = 0-3) of a flat ``step`` on rows of ``width``, or -1."""
    if step == -width:
        return 0
    if step == -1:
        return 1
    if step == width:
        return 2
    return 3 if step == 1 else -1


@kernel
def append_leg(walk: np.ndarray, used: int, parent: np.ndarray, pos: int, goal: int) -> tuple[np.ndarray, int]:
    """``walk`` (``used`` entries) extended by the cells after ``pos`` up to ``goal`` along the
    search tree ``parent``; the buffer (perhaps grown) and its new length."""
    length = 0
    node = goal
    while node != pos:
        length += 1
        node = parent[node]
    walk = room(walk, used, length)
    node = goal
    for k in range(length - 1, -1, -1):
        walk[used + k] = node
        node = parent[node]
    return walk, used + length


@kernel
def walk_start(todo: np.ndarray, start: int) -> tuple[np.ndarray, int]:
    """A walk buffer holding ``start``, and the cells of ``todo`` left once ``start`` is covered
    (``todo[start]`` is cleared)."""
    left = 0
    for i in range(todo.size):
        left += todo[i] != 0
    left -= todo[start] != 0
    todo[start] = 0
    walk = np.empty(max(16, 2 * left + 1), dtype=np.int64)
    walk[0] = start
    return walk, left
