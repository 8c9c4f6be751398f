"""Lower bounds on the makespan of any complete coverage, so that every plan can report how far
from optimal it is at most.

* :func:`coverage_envs.metrics.makespan_lower_bound`: ``ceil(N / n) - 1`` moves (the issue's
  and the usual definition).
* :func:`turn_lower_bound` adds the turns no coverage avoids: every straight stretch of a path
  lies in one row or column run, so there are at least as many stretches as the fewest runs
  covering the map (:func:`rank_cover_size`, Konig's theorem).
* :func:`relaxation_lower_bound` solves a linear relaxation of the coverage problem itself
  (HiGHS, :func:`scipy.optimize.milp`): every visit of a cell enters and leaves through two of
  its four sides (or one: a path end), sides used must match across each link, every cell is
  visited at least once, there are at most ``2 n`` path ends, and each visit costs its half
  moves plus its turn. Every plan is a feasible point of it, so the optimum divided by ``n``
  bounds the makespan; it also counts the revisits and turns that obstacles force.

All three hold for every plan that covers every cell, whatever the division.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_flow

from coverage_envs.metrics import T_STRAIGHT, T_TURN, makespan_lower_bound


def row_run_ids(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """Maximal row runs of the bool ``mask``: run id per cell (meaningful on the mask only, in
    row-major order of the runs' first cells) and the number of runs."""
    first = mask.copy()
    first[:, 1:] &= ~mask[:, :-1]
    return np.cumsum(first.ravel()).reshape(mask.shape) - 1, int(np.count_nonzero(first))


def _peel_degree_one(
    rows: np.ndarray, cols: np.ndarray, n_rows: int, n_cols: int
) -> tuple[int, np.ndarray, np.ndarray]:
    """Match every vertex of degree one to its only neighbour, round after round (Karp-Sipser).

    Matching a degree-one vertex with its neighbour keeps some maximum matching, and a set of
    such edges that share no vertex can be taken in one round (each still has its degree-one end
    when its turn comes). Returns the edges matched and the edges of the rest (the kernel).
    """
    matched = 0
    while rows.size:
        degree_r = np.bincount(rows, minlength=n_rows)
        degree_c = np.bincount(cols, minlength=n_cols)
        pick = np.flatnonzero((degree_r[rows] == 1) | (degree_c[cols] == 1))
        if pick.size == 0:
            break
        pick = pick[np.unique(cols[pick], return_index=True)[1]]
        pick = pick[np.unique(rows[pick], return_index=True)[1]]
        matched += int(pick.size)
        used_r = np.zeros(n_rows, dtype=bool)
        used_r[rows[pick]] = True
        used_c = np.zeros(n_cols, dtype=bool)
        used_c[cols[pick]] = True
        keep = ~(used_r[rows] | used_c[cols])
        rows, cols = rows[keep], cols[keep]
    return matched, rows, cols


def maximum_matching_size(rows: np.ndarray, cols: np.ndarray) -> int:
    """Size of a maximum matching of the bipartite graph with edges ``(rows[k], cols[k])``.

    Degree-one vertices are matched first (:func:`_peel_degree_one`); the kernel goes to Dinic's
    maximum flow (:func:`scipy.sparse.csgraph.maximum_flow`) from a source over the row
    vertices and the column vertices to a sink, all capacities 1. On grids of scattered
    obstacles this is far faster than Hopcroft-Karp
    (:func:`~scipy.sparse.csgraph.maximum_bipartite_matching`), whose time grows steeply
    beyond a few hundred thousand edges (``python benchmarks/lower_bound_timing.py``).
    """
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    if rows.size == 0:
        return 0
    matched, rows, cols = _peel_degree_one(rows, cols, int(rows.max()) + 1, int(cols.max()) + 1)
    if rows.size == 0:
        return matched
    row_ids, rows = np.unique(rows, return_inverse=True)
    col_ids, cols = np.unique(cols, return_inverse=True)
    n_rows, n_cols = row_ids.size, col_ids.size
    sink = n_rows + n_cols + 1
    tails = np.concatenate([np.zeros(n_rows, dtype=np.int64), 1 + rows, 1 + n_rows + np.arange(n_cols)])
    heads = np.concatenate([1 + np.arange(n_rows), 1 + n_rows + cols, np.full(n_cols, sink)])
    network = csr_matrix((np.ones(tails.size, dtype=np.int32), (tails, heads)), shape=(sink + 1, sink + 1))
    return matched + int(maximum_flow(network, 0, sink, method="dinic").flow_value)


def rank_cover_size(cells: np.ndarray) -> int:
    """The fewest straight *ranks* (maximal row or column runs of ``cells``) holding every cell.

    Every cell lies on one row run and one column run, so the cells are the edges of a
    bipartite graph between the row runs and the column runs, and the fewest runs covering all
    cells are a minimum vertex cover: by Konig's theorem as many as a maximum matching
    (:func:`maximum_matching_size`).

    Args:
        cells: ``(rows, cols)`` bool mask (e.g. the reachable free cells).
    """
    cells = np.asarray(cells, dtype=bool)
    if not cells.any():
        return 0
    row_ids, _ = row_run_ids(cells)
    col_ids_t, _ = row_run_ids(cells.T)
    return maximum_matching_size(row_ids[cells], col_ids_t.T[cells])


def turn_lower_bound(cells: np.ndarray, n_robots: int, t_s: float = T_STRAIGHT, t_t: float = T_TURN) -> float:
    """A makespan lower bound that also counts the turns no coverage can avoid.

    Each robot's path splits into maximal straight stretches, each inside one row or column
    run, so all paths together have at least ``P`` = :func:`rank_cover_size` stretches and at
    least ``P - n`` turns; they also make at least ``N - n`` moves (``N`` cells, ``n`` starts).
    The slowest robot takes at least the mean, and at least :func:`makespan_lower_bound`::

        max(ceil(N / n) - 1) t_s, ((N - n) t_s + max(P - n, 0) (t_t - t_s)) / n)

    Args:
        cells: ``(rows, cols)`` bool mask of the cells to cover (the reachable free cells).
        n_robots: Number of robots ``n``.
        t_s: Straight move time.
        t_t: Turn-and-move time.
    """
    n_cells = int(np.count_nonzero(cells))
    simple = makespan_lower_bound(n_cells, n_robots, t_s)
    ranks = rank_cover_size(cells)
    mean = (max(n_cells - n_robots, 0) * t_s + max(ranks - n_robots, 0) * (t_t - t_s)) / n_robots
    return max(simple, mean)


def _visit_kinds() -> list[tuple[tuple[int, ...], int]]:
    """Visit kinds: the sides (0 up, 1 left, 2 down, 3 right) a visit uses, and its quarter turns."""
    kinds: list[tuple[tuple[int, ...], int]] = []
    for a in range(4):
        for b in range(a + 1, 4):
            kinds.append(((a, b), 0 if b - a == 2 else 1))  # through (straight) or round a corner
    kinds += [((a, a), 2) for a in range(4)]  # in and out through one side: a reversal
    kinds += [((a,), 0) for a in range(4)]  # a path end
    kinds.append(((), 0))  # a robot that never moves
    return kinds


_KINDS = _visit_kinds()
#: Relative slack taken off the solver's optimum, so that round-off never lifts the bound.
_SLACK = 1e-7


@dataclass(frozen=True)
class VisitProgram:
    """The variables and rows shared by the visit-kind programs over the cells of a mask (this
    bound and the minimum-turn cover of :mod:`planners.walks.cover_tour`).

    Each variable is one kind of visit of one cell (the sides, 0 up, 1 left, 2 down, 3 right,
    it uses; a side listed twice is used twice); a variable exists where every side it uses
    leads to a cell of the mask. Rows ``0 .. n - 1`` sum each cell's variables; the next rows,
    one per link between a cell and its right or lower neighbour, are zero when both cells use
    the link equally often. Callers add their own rows after ``n_rows``.

    Attributes:
        width: Row length of the mask padded by one cell.
        where: Flat padded index of each cell (``n`` cells).
        position: Cell number of each flat padded index (-1 off the mask).
        var_cell: Cell number of each variable.
        var_kind: Kind of each variable.
        uses: ``(kinds, 4)`` how often each kind uses each side.
        rows, cols, vals: The coordinate entries of the rows so far.
        n_rows: Number of those rows.
    """

    width: int
    where: np.ndarray
    position: np.ndarray
    var_cell: np.ndarray
    var_kind: np.ndarray
    uses: np.ndarray
    rows: list[np.ndarray]
    cols: list[np.ndarray]
    vals: list[np.ndarray]
    n_rows: int

    def matrix(self, n_rows: int) -> csr_matrix:
        """All entries (the caller's appended too) as a ``(n_rows, variables)`` matrix."""
        return csr_matrix(
            (np.concatenate(self.vals), (np.concatenate(self.rows), np.concatenate(self.cols))),
            shape=(n_rows, self.var_cell.size),
        )


def visit_program(
    mask: np.ndarray, kinds: Sequence[Sequence[int]], allowed: np.ndarray | None = None
) -> VisitProgram:
    """The :class:`VisitProgram` of ``mask`` for visit ``kinds`` (side lists); ``allowed`` is an
    optional ``(n, kinds)`` bool array that rules out further variables (cells in row-major
    order)."""
    mask = np.asarray(mask, dtype=bool)
    width = mask.shape[1] + 2
    flat = np.pad(mask, 1).ravel()
    where = np.flatnonzero(flat)
    n = where.size
    position = np.full(flat.size, -1)
    position[where] = np.arange(n)
    offsets = np.array([-width, -1, width, 1])
    has = np.stack([flat[where + off] for off in offsets], axis=1)
    var_cell, var_kind = [], []
    for k, sides in enumerate(kinds):
        ok = has[:, list(sides)].all(axis=1) if sides else np.ones(n, dtype=bool)
        if allowed is not None:
            ok &= allowed[:, k]
        idx = np.flatnonzero(ok)
        var_cell.append(idx)
        var_kind.append(np.full(idx.size, k))
    vc, vk = np.concatenate(var_cell), np.concatenate(var_kind)
    uses = np.zeros((len(kinds), 4))
    for k, sides in enumerate(kinds):
        for side in sides:
            uses[k, side] += 1
    n_right = int(has[:, 3].sum())
    right_row = np.cumsum(has[:, 3]) - 1 + n
    down_row = np.cumsum(has[:, 2]) - 1 + n + n_right
    rows, cols, vals = [vc], [np.arange(vc.size)], [np.ones(vc.size)]
    for side, sign in ((3, 1.0), (2, 1.0), (1, -1.0), (0, -1.0)):
        var = np.flatnonzero(uses[vk, side] > 0)
        owner = vc[var] if sign > 0 else position[where[vc[var]] + offsets[side]]
        rows.append((right_row if side in (1, 3) else down_row)[owner])
        cols.append(var)
        vals.append(sign * uses[vk[var], side])
    return VisitProgram(width, where, position, vc, vk, uses, rows, cols, vals, n + n_right + int(has[:, 2].sum()))


@dataclass(frozen=True)
class RelaxationProgram:
    """The linear program of :func:`relaxation_lower_bound`: minimise ``cost @ x`` subject to
    ``lower <= matrix @ x <= upper``, ``x >= 0``.

    Attributes:
        program: The visit program (its variables: a cell visited in one way, :data:`_KINDS`).
        cost: ``(variables,)`` time of each way of visiting a cell.
        matrix, lower, upper: The constraints: every cell visited, the sides used agree across
            each link, at most ``2 n`` path ends, each start holds a path end.
        end_weight: ``(variables,)`` path ends of each variable (1 for an end, 2 for a robot that
            never moves, 0 otherwise).
        start_cells: ``(n,)`` the program's cell index of each start.
    """

    program: VisitProgram
    cost: np.ndarray
    matrix: csr_matrix
    lower: np.ndarray
    upper: np.ndarray
    end_weight: np.ndarray
    start_cells: np.ndarray


def relaxation_program(
    cells: np.ndarray, starts: Sequence[Sequence[int]], t_s: float = T_STRAIGHT, t_t: float = T_TURN
) -> RelaxationProgram:
    """The linear program of :func:`relaxation_lower_bound` (its docstring), starts checked.

    Raises:
        ValueError: if a start is not in ``cells`` or there are no starts.
    """
    cells = np.asarray(cells, dtype=bool)
    n_robots = len(starts)
    if n_robots < 1:
        raise ValueError("relaxation_lower_bound needs at least one start")
    rows, cols = cells.shape
    for r, c in starts:
        if not (0 <= r < rows and 0 <= c < cols) or not cells[r, c]:
            raise ValueError(f"start (row={r}, col={c}) is not one of the cells to cover")
    program = visit_program(cells, [sides for sides, _ in _KINDS])
    vc, vk = program.var_cell, program.var_kind
    quarters = np.array([q for _, q in _KINDS], dtype=float)
    cost = 0.5 * t_s * program.uses.sum(axis=1)[vk] + (t_t - t_s) * quarters[vk]
    # Rows after the program's: the path ends; one per start (it holds one).
    n = program.where.size
    ends_row = program.n_rows
    end_weight = np.array([{1: 1.0, 0: 2.0}.get(len(sides), 0.0) for sides, _ in _KINDS])[vk]
    is_end = np.flatnonzero(end_weight > 0)
    program.rows.append(np.full(is_end.size, ends_row))
    program.cols.append(is_end)
    program.vals.append(end_weight[is_end])
    start_cells = np.array([program.position[(r + 1) * program.width + c + 1] for r, c in starts], dtype=np.int64)
    for j, cell in enumerate(start_cells.tolist()):
        mine = is_end[vc[is_end] == cell]
        program.rows.append(np.full(mine.size, ends_row + 1 + j))
        program.cols.append(mine)
        program.vals.append(np.ones(mine.size))
    n_rows = ends_row + 1 + n_robots
    matrix = program.matrix(n_rows)
    lower = np.zeros(n_rows)
    upper = np.zeros(n_rows)
    lower[:n] = 1.0
    upper[:n] = np.inf
    upper[ends_row] = 2.0 * n_robots
    lower[ends_row + 1 :] = 1.0
    upper[ends_row + 1 :] = np.inf
    return RelaxationProgram(program, cost, matrix, lower, upper, end_weight, start_cells)


def relaxation_lower_bound(
    cells: np.ndarray, starts: Sequence[Sequence[int]], t_s: float = T_STRAIGHT, t_t: float = T_TURN
) -> float:
    """A makespan lower bound from a linear relaxation of the coverage problem (module docstring).

    Variables: how many times each cell is visited in each way (through, round a corner,
    reversing, as a path end, never moving). Constraints: every cell visited, the sides used
    agree across each link, at most ``2 n`` path ends, and each start holds a path end (or a
    robot that never moves). Objective: ``t_s`` per move (half per side used) plus
    ``t_t - t_s`` per quarter turn, i.e. the sum of the robots' times. The result is
    ``max(turn_lower_bound, optimum / n)``.

    Args:
        cells: ``(rows, cols)`` bool mask of the cells to cover (the reachable free cells).
        starts: The robots' start cells (in ``cells``).
        t_s: Straight move time.
        t_t: Turn-and-move time.

    Raises:
        ValueError: if a start is not in ``cells`` or there are no starts.
        RuntimeError: if the solver fails.
    """
    cells = np.asarray(cells, dtype=bool)
    n_robots = len(starts)
    relaxation = relaxation_program(cells, starts, t_s, t_t)
    cost, matrix, lower, upper = relaxation.cost, relaxation.matrix, relaxation.lower, relaxation.upper
    result = milp(cost, constraints=LinearConstraint(matrix, lower, upper), bounds=Bounds(0, np.inf))
    if result.status != 0 or result.fun is None:
        raise RuntimeError(f"the relaxation was not solved: {result.message}")
    total = float(result.fun) * (1.0 - _SLACK)
    return max(turn_lower_bound(cells, n_robots, t_s, t_t), total / n_robots)
