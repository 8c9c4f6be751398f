"""The shortcut searches of :func:`planners.walks.shortcuts.shorten_returns`, compiled.

The same A* searches over the same first-visit array, with the same heap keys (every key is
distinct, so the pops come in the same order as with :mod:`heapq`) and the same float
expressions: by length (cells, Manhattan estimate) and by turn-weighted time (``(cell,
heading)`` states; a heading is a flat step, 0 for none, stored at ``slot(step)``). Each search
marks what it touched with its own stamp instead of fresh dicts.
"""

from __future__ import annotations

import numpy as np

from planners.kernels.buffers import room
from planners.kernels.heap import pop, push
from planners.kernels.jit import kernel
from planners.kernels.steps import append_leg, heading_of

#: Cost slack below which a leg does not count as faster (as :data:`planners.walks.shortcuts.EPS`).
EPS = 1e-9


@kernel
def slot(step: int, width: int) -> int:
    """The state slot of a heading (a flat step; 0 = none): 0-3 for up, left, down, right, 4 for none."""
    heading = heading_of(step, width)
    return 4 if heading < 0 else heading


@kernel
def move_time(heading: int, step: int, t_s: float, t_t: float) -> float:
    """The time of a move by ``step`` after arriving along ``heading`` (0 = none)."""
    if heading == 0 or step == heading:
        return t_s
    return t_t + (t_t - t_s) if step == -heading else t_t


@kernel
def by_length(
    first: np.ndarray,
    width: int,
    a: int,
    b: int,
    before: int,
    limit: int,
    parent: np.ndarray,
    stamp: np.ndarray,
    tick: int,
    heap: np.ndarray,
) -> tuple[bool, np.ndarray]:
    """Whether a path ``a`` -> ``b`` of fewer than ``limit`` moves through cells first visited at or
    before ``before`` exists (then ``parent`` holds it), and the heap (perhaps grown)."""
    br, bc = b // width, b % width
    ar, ac = a // width, a % width
    if abs(ar - br) + abs(ac - bc) >= limit:
        return False, heap
    stamp[a] = tick
    heap = push(heap, 0, abs(ar - br) + abs(ac - bc), 0, a, a, 0)
    size = 1
    while size:
        row = pop(heap, size)
        size -= 1
        f, x = row[0], int(row[3])
        if f >= limit:
            return False, heap
        if x == b:
            return True, heap
        g = 1 - int(row[1])
        for d in (-width, -1, width, 1):
            y = x + d
            if stamp[y] == tick:
                continue
            fy = first[y]
            if fy < 0 or (fy > before and y != b):
                continue
            stamp[y] = tick
            parent[y] = x
            heap = push(heap, size, g + abs(y // width - br) + abs(y % width - bc), -g, y, y, 0)
            size += 1
    return False, heap


@kernel
def estimate(x: int, br: int, bc: int, width: int, t_s: float, turn: float, tail: float) -> float:
    """The time estimate from ``x`` to the goal ``(br, bc)`` (as in the Python search)."""
    dr, dc = abs(x // width - br), abs(x % width - bc)
    return t_s * (dr + dc) + (turn if dr and dc else 0.0) + tail


@kernel
def by_time(
    first: np.ndarray,
    width: int,
    a: int,
    b: int,
    before: int,
    heading_in: int,
    heading_out: int,
    old: float,
    t_s: float,
    t_t: float,
    state: np.ndarray,
    stamp: np.ndarray,
    tick: int,
    heap: np.ndarray,
) -> tuple[int, np.ndarray]:
    """The final state (``cell * 5 + slot``, -1: none) of a leg ``a`` -> ``b`` faster than ``old``
    (see :func:`planners.walks.shortcuts._Search.by_time`); ``state[s]`` holds the best time and
    the parent state of each state ``s`` reached (``stamp[s] == tick``)."""
    turn = t_t - t_s
    br, bc = b // width, b % width
    tail = t_s if heading_out else 0.0
    bound = old - EPS
    if estimate(a, br, bc, width, t_s, turn, tail) >= bound:
        return -1, heap
    start = a * 5 + slot(heading_in, width)
    stamp[start] = tick
    state[start, 0], state[start, 1] = 0.0, -1.0
    heap = push(heap, 0, estimate(a, br, bc, width, t_s, turn, tail), 0.0, 0, a, heading_in)
    size = 1
    count = 0
    found = -1
    while size:
        row = pop(heap, size)
        size -= 1
        f, g, x, heading = row[0], -row[1], int(row[3]), int(row[4])
        if f >= bound:
            break
        if g > state[x * 5 + slot(heading, width), 0]:
            continue
        if x == b:
            total = g + (move_time(heading, heading_out, t_s, t_t) if heading_out else 0.0)
            if total < bound:
                bound, found = total, x * 5 + slot(heading, width)
            continue
        for d in (-width, -1, width, 1):
            y = x + d
            fy = first[y]
            if fy < 0 or (fy > before and y != b):
                continue
            cost = g + move_time(heading, d, t_s, t_t)
            key = y * 5 + slot(d, width)
            if stamp[key] != tick or cost < state[key, 0] - 1e-12:
                stamp[key] = tick
                state[key, 0], state[key, 1] = cost, x * 5 + slot(heading, width)
                count += 1
                heap = push(heap, size, cost + estimate(y, br, bc, width, t_s, turn, tail), -cost, count, y, d)
                size += 1
    return found, heap


@kernel
def shortened_walk(
    flat: np.ndarray,
    first: np.ndarray,
    news: np.ndarray,
    elapsed: np.ndarray,
    turns: bool,
    width: int,
    t_s: float,
    t_t: float,
) -> np.ndarray:
    """The walk ``flat`` with each stretch between first visits (``news``) replaced by a faster leg
    where one exists (``elapsed``: the time up to each position, used with ``turns``)."""
    n = flat.size
    cells = first.size
    parent = np.empty(cells, dtype=np.int64)
    stamp = np.zeros(cells, dtype=np.int64)
    state = np.empty((5 * cells if turns else 1, 2), dtype=np.float64)
    state_stamp = np.zeros(5 * cells if turns else 1, dtype=np.int64)
    heap = np.empty((64, 5), dtype=np.float64)
    out = np.empty(n, dtype=np.int64)
    out[0] = flat[0]
    used = 1
    i = 0
    tick = 0
    for t in range(1, news.size):
        j = news[t]
        replaced = False
        if j > i + 1:
            tick += 1
            a, b = flat[i], flat[j]
            if turns:
                heading_in = flat[i] - flat[i - 1] if i > 0 else 0
                heading_out = flat[j + 1] - flat[j] if j + 1 < n else 0
                old = (elapsed[j + 1] if j + 1 < n else elapsed[j]) - elapsed[i]
                found, heap = by_time(
                    first, width, a, b, i, heading_in, heading_out, old, t_s, t_t, state, state_stamp, tick, heap
                )
                if found >= 0:
                    length = 0
                    node = found
                    while node != a * 5 + slot(heading_in, width):
                        length += 1
                        node = int(state[node, 1])
                    out = room(out, used, length)
                    node = found
                    for k in range(length - 1, -1, -1):
                        out[used + k] = node // 5
                        node = int(state[node, 1])
                    used += length
                    replaced = True
            else:
                ok, heap = by_length(first, width, a, b, i, j - i, parent, stamp, tick, heap)
                if ok:
                    out, used = append_leg(out, used, parent, a, b)
                    replaced = True
        if not replaced:
            out = room(out, used, j - i)
            out[used : used + j - i] = flat[i + 1 : j + 1]
            used += j - i
        i = j
    out = room(out, used, n - 1 - i)
    out[used : used + n - 1 - i] = flat[i + 1 :]
    used += n - 1 - i
    return out[:used]
