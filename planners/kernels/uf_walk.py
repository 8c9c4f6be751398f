"""The UF walk of a territory (:class:`planners.paper.uf_compensation._UpFirstWalk`), compiled.

The same depth-first walk on flat indices of the territory padded by one cell: branch into the
first open neighbour up, left, down, right; entering a loop unit runs its whole STC cycle
(:func:`planners.kernels.unit_cycles.unit_cycle_kernel`, with the repair of
:func:`planners.paper.uf_compensation.repair_cycle` for partial units: the cells outside the
territory left out, each gap bridged by the diagonal's free corner or by the same A* as
:func:`planners.paper.distances.astar`); else follow the cycle, else return. The random weights
of the units' trees are drawn by the caller at once (a generator's doubles come in the same
order however many are drawn per call) and read here in the order the walk enters the units.
"""

from __future__ import annotations

import numpy as np

from planners.kernels.buffers import room
from planners.kernels.heap import pop, push
from planners.kernels.jit import kernel
from planners.kernels.unit_cycles import BROKEN, OK, unit_cycle_kernel


@kernel
def astar_inner(
    inside: np.ndarray,
    width: int,
    a: int,
    b: int,
    best: np.ndarray,
    parent: np.ndarray,
    stamp: np.ndarray,
    tick: int,
    heap: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The cells strictly between ``a`` and ``b`` on :func:`planners.paper.distances.astar`'s
    path through ``inside`` (the same heap keys: estimate, cost, push count; neighbours up,
    left, down, right), and the heap (perhaps grown); an empty array with ``b`` unreachable
    reports that in ``best[b] < 0``."""
    br, bc = b // width, b % width
    # stamp: tick = seen (best valid), tick + 1 = closed.
    stamp[a] = tick
    best[a] = 0
    best[b] = -1
    heap = push(heap, 0, abs(a // width - br) + abs(a % width - bc), 0, 0, a, 0)
    size = 1
    counter = 0
    while size:
        row = pop(heap, size)
        size -= 1
        x, cost = int(row[3]), int(row[1])
        if stamp[x] == tick + 1:
            continue
        if x == b:
            length = 0
            node = parent[b]
            while node != a:
                length += 1
                node = parent[node]
            inner = np.empty(length, dtype=np.int64)
            node = parent[b]
            for k in range(length - 1, -1, -1):
                inner[k] = node
                node = parent[node]
            return inner, heap
        stamp[x] = tick + 1
        for d in (-width, -1, width, 1):
            y = x + d
            if not inside[y] or stamp[y] == tick + 1:
                continue
            new_cost = cost + 1
            if stamp[y] != tick or new_cost < best[y]:
                stamp[y] = tick
                best[y] = new_cost
                parent[y] = x
                counter += 1
                heap = push(heap, size, new_cost + abs(y // width - br) + abs(y % width - bc), new_cost, counter, y, 0)
                size += 1
    best[b] = -1
    return np.empty(0, dtype=np.int64), heap


@kernel
def repaired(
    cycle: np.ndarray, inside: np.ndarray, width: int, best: np.ndarray, parent: np.ndarray, stamp: np.ndarray,
    tick: int, heap: np.ndarray,
) -> tuple[np.ndarray, int, int, np.ndarray]:
    """:func:`planners.paper.uf_compensation.repair_cycle` of the padded flat ``cycle``:
    ``(cells, status, the next search stamp, heap)``."""
    keep = np.empty(cycle.size, dtype=np.int64)
    n = 0
    for k in range(cycle.size):
        if inside[cycle[k]]:
            keep[n] = cycle[k]
            n += 1
    if n == cycle.size or n == 1:
        return keep[:n], OK, tick, heap
    out = np.empty(2 * n + 16, dtype=np.int64)
    used = 0
    for k in range(n):
        a = keep[k]
        b = keep[(k + 1) % n]
        out = room(out, used, 1)
        out[used] = a
        used += 1
        ar, ac, br, bc = a // width, a % width, b // width, b % width
        if abs(ar - br) + abs(ac - bc) <= 1:
            continue
        if abs(ar - br) == 1 and abs(ac - bc) == 1:
            if inside[ar * width + bc]:
                out = room(out, used, 1)
                out[used] = ar * width + bc
                used += 1
                continue
            if inside[br * width + ac]:
                out = room(out, used, 1)
                out[used] = br * width + ac
                used += 1
                continue
        inner, heap = astar_inner(inside, width, a, b, best, parent, stamp, tick, heap)
        tick += 2
        if best[b] < 0:
            return out[:used], BROKEN, tick, heap
        out = room(out, used, inner.size)
        out[used : used + inner.size] = inner
        used += inner.size
    return out[:used], OK, tick, heap


@kernel
def uf_walk_kernel(
    inside: np.ndarray,
    unit_of: np.ndarray,
    labels: np.ndarray,
    boxes: np.ndarray,
    width: int,
    start: int,
    noise: np.ndarray,
    mode: int,
    t_s: float,
    t_t: float,
    partial: bool,
) -> tuple[int, np.ndarray, int, int]:
    """The UF walk from padded flat ``start``: ``(status, flat path, units entered, draws read)``.

    ``inside``: the padded territory (flat); ``unit_of``: the loop unit (0-based, -1 for a small
    cell) of each padded flat cell; ``labels``: the units' mega cells (numbered from 1);
    ``boxes``: each unit's bounding box ``(r0, r1, c0, c1)`` in mega cells."""
    size = inside.size
    open_cells = inside.copy()
    offsets = (-width, -1, width, 1)
    # Frames: kind (0 branch cell, 1 unit cycle), cell or cycle start, cycle length, position, return cell.
    frames = np.empty((int(np.count_nonzero(inside)) + 1, 5), dtype=np.int64)
    cycles = np.empty(16, dtype=np.int64)
    cycles_used = 0
    path = np.empty(16, dtype=np.int64)
    used = 0
    depth = 0
    entered = 0
    at = 0
    best = np.zeros(size, dtype=np.int64)
    parent = np.zeros(size, dtype=np.int64)
    stamp = np.zeros(size, dtype=np.int64)
    tick = 1
    heap = np.empty((64, 5), dtype=np.float64)
    branch = start
    came_from = -1
    while True:
        if branch >= 0:  # enter ``branch``: a branch cell, or the whole cycle of its unit
            path = room(path, used, 1)
            path[used] = branch
            used += 1
            unit = unit_of[branch]
            if unit < 0:
                open_cells[branch] = False
                frames[depth, 0], frames[depth, 1], frames[depth, 2] = 0, branch, 0
            else:
                r0, r1, c0, c1 = boxes[unit, 0], boxes[unit, 1], boxes[unit, 2], boxes[unit, 3]
                mask = labels[r0:r1, c0:c1] == unit + 1
                fine_cols = 2 * (c1 - c0)
                er = branch // width - 1 - 2 * r0
                ec = branch % width - 1 - 2 * c0
                status, at, local = unit_cycle_kernel(mask, er, ec, noise, at, mode, t_s, t_t)
                if status != OK:
                    return status, path[:used], entered, at
                cycle = (local // fine_cols + 2 * r0 + 1) * width + local % fine_cols + 2 * c0 + 1
                if partial:
                    cycle, status, tick, heap = repaired(cycle, inside, width, best, parent, stamp, tick, heap)
                    if status != OK:
                        return status, path[:used], entered, at
                cycles = room(cycles, cycles_used, cycle.size)
                cycles[cycles_used : cycles_used + cycle.size] = cycle
                for k in range(cycle.size):
                    open_cells[cycle[k]] = False
                entered += 1
                frames[depth, 0], frames[depth, 1], frames[depth, 2] = 1, cycles_used, cycle.size
                cycles_used += cycle.size
            frames[depth, 3], frames[depth, 4] = 0, came_from
            depth += 1
        if depth == 0:
            break
        top = depth - 1
        kind = frames[top, 0]
        cell = frames[top, 1] if kind == 0 else cycles[frames[top, 1] + frames[top, 3]]
        branch = -1
        for off in offsets:
            if open_cells[cell + off]:
                branch = cell + off
                break
        if branch >= 0:
            came_from = cell
            continue
        path = room(path, used, 2)
        if kind == 1:
            frames[top, 3] += 1
            if frames[top, 3] < frames[top, 2]:
                path[used] = cycles[frames[top, 1] + frames[top, 3]]
                used += 1
                continue
            if frames[top, 2] > 1:
                path[used] = cycles[frames[top, 1]]
                used += 1
        depth -= 1
        if frames[top, 4] >= 0:
            path[used] = frames[top, 4]
            used += 1
    return OK, path[:used], entered, at


@kernel
def last_new_end(path: np.ndarray, size: int) -> int:
    """The length of ``path`` (flat indices below ``size``) up to its last newly covered cell."""
    seen = np.zeros(size, dtype=np.bool_)
    last = 0
    for k in range(path.size):
        if not seen[path[k]]:
            seen[path[k]] = True
            last = k
    return last + 1
