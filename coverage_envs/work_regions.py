"""Balanced work regions: which robot each free cell belongs to, from the robots' cells, headings and the covered set.

The ``greedy-sweep`` teacher (:mod:`baselines.greedy_sweep`) sends each robot to the work of
its own region, and the ``region_distance`` observation channel
(:mod:`coverage_envs.observation_features`) shows a robot the distance to that work, so the
teacher's decisions are a function of what its student observes. Both call
:func:`balanced_owner`, so they agree by construction.

A robot's travel time to a cell is the turn-weighted shortest time over the heading-expanded
graph of the free cells (:func:`heading_graph`: a state is a cell and the heading it is entered
with; a straight move costs ``t_s``, a quarter turn ``t_t``, a reversal ``t_s + 2 (t_t - t_s)``,
as the env charges), from the robot's cell with its heading (every heading before its first
move). A cell belongs to the robot that minimises ``time + offset`` (an additively weighted
Voronoi partition, ties to the lower robot index); the offsets start at 0 and are raised for
robots whose region holds more than an even share of the uncovered cells and lowered for the
others, :data:`BALANCE_ITERATIONS` times (``offset += BALANCE_STEP * (count - share) / share``),
and the offsets of the most even split seen (least largest ``|count - share|``, the first on a
tie; all zero among them) are kept, so the split is never less even than the plain Voronoi
partition's. Robots lined up behind each other share the same time differences to every cell
beyond them, so such splits jump in large pieces: the balance is approximate. Pure function of
the state: no memory between steps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from coverage_envs.actions import ACTION_DELTAS, turn_quarters

#: Offset updates per partition.
BALANCE_ITERATIONS = 20
#: Offset change (in ``t_s`` units) per update for a region twice its even share.
BALANCE_STEP = 2.0

#: Headings 1..4 (up, left, down, right) as state offsets 0..3.
_HEADINGS = np.arange(1, 5)


def heading_graph(free: np.ndarray, t_s: float, t_t: float) -> sparse.csr_matrix:
    """Turn-weighted graph of ``(free cell, arrival heading)`` states.

    State ``4 k + h - 1`` is the ``k``-th free cell (row-major) entered with heading ``h``; the
    edge to a neighbour in direction ``d`` costs ``t_s`` (``d == h``), ``t_t`` (a quarter turn)
    or ``t_s + 2 (t_t - t_s)`` (a reversal). Built with array operations.
    """
    free = np.asarray(free, dtype=bool)
    rows, cols = free.shape
    node = np.full(free.shape, -1, dtype=np.int64)
    node[free] = np.arange(int(free.sum()))
    quarters = turn_quarters(_HEADINGS[:, None], _HEADINGS[None, :])  # (from h, to d)
    cost = np.where(quarters == 0, t_s, np.where(quarters == 1, t_t, t_s + 2 * (t_t - t_s)))
    src_parts, dst_parts, weight_parts = [], [], []
    r_idx, c_idx = np.nonzero(free)
    for d in _HEADINGS:
        nr, nc = r_idx + ACTION_DELTAS[d, 0], c_idx + ACTION_DELTAS[d, 1]
        inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
        u = node[r_idx[inside], c_idx[inside]]
        v = node[nr[inside], nc[inside]]
        ok = v >= 0
        u, v = u[ok], v[ok]
        for h in _HEADINGS:
            src_parts.append(4 * u + h - 1)
            dst_parts.append(4 * v + d - 1)
            weight_parts.append(np.full(u.size, cost[h - 1, d - 1]))
    n = 4 * int(free.sum())
    return sparse.csr_matrix(
        (np.concatenate(weight_parts), (np.concatenate(src_parts), np.concatenate(dst_parts))), shape=(n, n)
    )


def start_states(node: int, heading: int) -> np.ndarray:
    """The heading-graph states a robot on free-cell index ``node`` starts from: its heading's
    state, or all four before its first move (``heading == 0``)."""
    return np.array([4 * node + heading - 1]) if heading else 4 * node + np.arange(4)


def travel_times(
    graph: sparse.csr_matrix, nodes: Sequence[int] | np.ndarray, headings: Sequence[int] | np.ndarray
) -> np.ndarray:
    """``(n_robots, n_free)`` turn-weighted time from each robot (free-cell index and heading)
    to each free cell (inf where unreachable)."""
    times = np.empty((len(nodes), graph.shape[0] // 4))
    for robot, (node, heading) in enumerate(zip(nodes, headings)):
        state_times = csgraph.dijkstra(graph, indices=start_states(int(node), int(heading)), min_only=True)
        times[robot] = state_times.reshape(-1, 4).min(axis=1)
    return times


def balance_offsets(times: np.ndarray, uncovered: np.ndarray) -> np.ndarray:
    """``(n_robots,)`` additive offsets that split the ``uncovered`` free cells (a bool mask over
    the columns of ``times``) about evenly (see the module docstring).

    The updates stop early once a split is as even as integer counts can be (``|count - share|``
    at most the distance of ``share`` to the farther of its neighbouring integers): no later
    split could be kept, so the offsets are those of all the updates. Compiled
    (:mod:`coverage_envs.balance_kernel`, bit-identical) when :func:`coverage_envs.jit.enabled`,
    else :func:`balance_offsets_numpy`.
    """
    from coverage_envs import jit  # here, not at the top: numba is imported only where regions are balanced

    if jit.enabled():
        from coverage_envs.balance_kernel import balance_offsets_kernel

        return balance_offsets_kernel(
            np.ascontiguousarray(times, dtype=np.float64),
            np.ascontiguousarray(uncovered, dtype=np.bool_),
            BALANCE_ITERATIONS,
            BALANCE_STEP,
        )
    return balance_offsets_numpy(times, uncovered)


def balance_offsets_numpy(times: np.ndarray, uncovered: np.ndarray) -> np.ndarray:
    """:func:`balance_offsets` with numpy (the reference of the compiled loop)."""
    n = times.shape[0]
    offsets = np.zeros(n)
    work = times[:, uncovered & np.isfinite(times).any(axis=0)]
    if n < 2 or work.shape[1] == 0:
        return offsets
    share = work.shape[1] / n
    fraction = share - math.floor(share)
    evenest = max(fraction, 1.0 - fraction) if fraction else 0.0
    best, best_spread = offsets, np.inf
    shifted = np.empty_like(work)
    first, second = work[0], work[-1]
    for _ in range(BALANCE_ITERATIONS + 1):
        # Python floats on the n counts (a few): the same float operations as on arrays, faster.
        if n == 2:  # argmin of two: the second robot where it is strictly less (ties to the first)
            taken = int(np.count_nonzero(second + offsets[1] < first + offsets[0]))
            counts = [work.shape[1] - taken, taken]
        else:
            np.add(work, offsets[:, None], out=shifted)
            counts = np.bincount(shifted.argmin(axis=0), minlength=n).tolist()
        spread = max(abs(count - share) for count in counts)
        if spread < best_spread:
            best, best_spread = offsets, spread
            if spread <= evenest:
                break
        offsets = offsets + np.array([BALANCE_STEP * (count - share) / share for count in counts])
    return best


def balanced_owner(
    graph: sparse.csr_matrix,
    nodes: Sequence[int] | np.ndarray,
    headings: Sequence[int] | np.ndarray,
    uncovered: np.ndarray,
) -> np.ndarray:
    """``(n_free,)`` int64 robot each free cell belongs to (-1 where no robot reaches it).

    Args:
        graph: :func:`heading_graph` of the map.
        nodes: Each robot's free-cell index (row-major order of the free cells).
        headings: Each robot's heading (0 none, 1..4 up, left, down, right).
        uncovered: ``(n_free,)`` bool, the free cells still to cover.
    """
    return owner_from_times(travel_times(graph, nodes, headings), uncovered)


def owner_from_times(times: np.ndarray, uncovered: np.ndarray) -> np.ndarray:
    """:func:`balanced_owner` from the robots' :func:`travel_times`."""
    offsets = balance_offsets(times, np.asarray(uncovered, dtype=bool))
    owner = np.argmin(times + offsets[:, None], axis=0)
    owner[~np.isfinite(times).any(axis=0)] = -1
    return owner.astype(np.int64)


class TravelTimeCache:
    """:func:`travel_times` of one graph, each robot's row kept per (free-cell index, heading):
    a walker that is played ahead many times from the same cells (a rollout) computes each
    Dijkstra once. Identical results; the cache is emptied when it holds ``max_rows`` rows."""

    def __init__(self, graph: sparse.csr_matrix, max_rows: int = 4096) -> None:
        self.graph = graph
        self.max_rows = max_rows
        self._rows: dict[tuple[int, int], np.ndarray] = {}

    def __call__(self, nodes: Sequence[int] | np.ndarray, headings: Sequence[int] | np.ndarray) -> np.ndarray:
        rows = []
        for node, heading in zip(nodes, headings):
            key = (int(node), int(heading))
            row = self._rows.get(key)
            if row is None:
                if len(self._rows) >= self.max_rows:
                    self._rows.clear()
                row = travel_times(self.graph, [key[0]], [key[1]])[0]
                row.flags.writeable = False
                self._rows[key] = row
            rows.append(row)
        return np.stack(rows)
