"""DARP area division on the mega-cell grid, with Euclidean or geodesic (A*-DARP) evaluation.

Kapoutsis, Chatzichristofis and Kosmatopoulos, "DARP: Divide Areas Algorithm for Optimal
Multi-Robot Coverage Path Planning", J. Intell. Robot. Syst. 86, 2017; as summarised by Huang,
Li and Zhao, "A Multi-robot Coverage Path Planning Algorithm Based on Improved DARP Algorithm",
Section 2.2 (eqs. 2-12) and 2.3 (eqs. 15-16):

* assignment ``A = argmin_i E_i`` over the cells to divide (eq. 2), shares ``k_i`` (eq. 4);
* fairness ``J = 1/2 sum_i (k_i - f_i)^2`` (eq. 6) with fair shares ``f_i`` (eq. 7; here
  proportional to each robot's capacity, and counted in cell weights, not only cells);
* correction factors ``m_i`` updated by a gradient step on ``J`` (eq. 9); we step on
  ``log m_i`` with the normalised error ``(k_i - f_i) / f_i`` so one step size fits all map sizes;
* connectivity matrices ``C_i = min_r d(x, r) - min_q d(x, q)`` (eq. 11) over ``R_i``, the part
  of robot i's region connected to its start, and ``Q_i``, its other parts, normalised to
  ``[1 - c, 1 + c]``. Unlike the reference port (obstacle-blind image distances) ``d`` is the
  geodesic distance inside the free space, so the pull goes around obstacles;
* ``E_i = C_i * (m_i E_i)`` (eq. 12) with a small random perturbation (to break cycles);
* convergence when every region is connected and the largest share discrepancy is within a
  threshold, which relaxes every few iterations up to an iteration cap.

Several free components are divided independently among the robots whose seed lies in them.
When the loop does not converge the result still holds a valid connected division: the best
connected assignment seen, else the geodesic Voronoi split repaired for connectivity.
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components

from coverage_envs.grid_map import FOUR_CONNECTED, Cell, as_cell
from planners.kernels import jit
from planners.kernels.darp_argmin import scaled_argmin, shifted_argmin
from planners.paper.distances import cell_graph, euclidean_distance_maps, geodesic_distance_maps, set_distance
from planners.paper.mega_grid import block_sums, from_blocks
from planners.paper.regions import repair

#: Components of this many cells (or blocks) and more report DARP's progress (``progress``).
PROGRESS_CELLS = 20_000
#: Iterations between two progress lines.
PROGRESS_EVERY = 20

DIVISIONS = ("geodesic", "euclidean")
#: Weight of the Euclidean tie-break added to geodesic distances.
TIE_BREAK = 0.05


@dataclass(frozen=True)
class DarpOptions:
    """Tuning of the DARP loop.

    Attributes:
        max_iter: Iteration cap per component.
        step: Gradient step on ``log m_i`` per unit of normalised share error.
        connectivity: Half-width ``c`` of the ``C_i`` range ``[1 - c, 1 + c]``.
        perturbation: Relative amplitude of the uniform random noise on ``E``.
        tolerance: Initial allowed share discrepancy as a fraction of the smallest fair share
            (never below the largest single cell weight).
        relax_every: Iterations between threshold relaxations.
        relax_factor: Factor applied to the threshold at each relaxation.
        coarse_above: In a component of more than this many cells DARP divides blocks of cells ("mega
            cells of mega cells", :func:`planners.paper.mega_grid.block_sums`) and the division
            is repaired on the cells (:func:`planners.paper.regions.repair`).
        coarse_work: Likewise when the component's cells times its robots exceed this (many
            robots: every loop iteration searches the component once per split region).
        coarse_cells: About how many blocks the coarse division has.
    """

    max_iter: int = 300
    step: float = 0.05
    connectivity: float = 0.02
    perturbation: float = 1e-4
    tolerance: float = 0.005
    relax_every: int = 25
    relax_factor: float = 1.25
    coarse_above: int = 25_000
    coarse_work: int = 1_000_000
    coarse_cells: int = 6_000

    def __post_init__(self) -> None:
        if self.max_iter < 1:
            raise ValueError(f"max_iter must be positive, got {self.max_iter}")
        if self.step <= 0 or self.connectivity < 0 or self.perturbation < 0 or self.tolerance < 0:
            raise ValueError("step must be positive; connectivity, perturbation, tolerance non-negative")
        if self.relax_every < 1 or self.relax_factor < 1.0:
            raise ValueError("relax_every must be >= 1 and relax_factor >= 1")
        if self.coarse_above < 1 or self.coarse_work < 1 or self.coarse_cells < 1:
            raise ValueError("coarse_above, coarse_work and coarse_cells must be positive")


@dataclass(frozen=True)
class DarpResult:
    """A division of the mega cells.

    Attributes:
        assignment: ``(R, C)`` int array: robot index per divided cell, ``-1`` elsewhere
            (blocked, or in a component without any seed).
        converged: True when every component met the threshold with connected regions.
        iterations: Total DARP iterations over all components.
        shares: Weight assigned to each robot.
        targets: Fair share (weight) of each robot.
        fallback: Per component that did not converge: ``"best-connected"`` or ``"repaired"``.
        correction: Final ``m_i`` per robot (1 for robots alone in their component).
    """

    assignment: np.ndarray
    converged: bool
    iterations: int
    shares: np.ndarray
    targets: np.ndarray
    fallback: list[str] = field(default_factory=list)
    correction: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def max_discrepancy(self) -> float:
        """Largest ``|k_i - f_i| / f_i`` over robots with a positive target."""
        ok = self.targets > 0
        if not ok.any():
            return 0.0
        return float(np.max(np.abs(self.shares[ok] - self.targets[ok]) / self.targets[ok]))


def _component_labels(mask: np.ndarray) -> tuple[np.ndarray, int]:
    labels, count = ndimage.label(mask, structure=FOUR_CONNECTED)
    return labels, int(count)


def _float_array(name: str, value: object) -> np.ndarray:
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {reprlib.repr(value)}") from None


def _check_seeds(free: np.ndarray, seeds: Sequence[Cell | None]) -> None:
    """Each seed ``None`` or a distinct ``(row, col)`` True cell of ``free``; ``ValueError`` naming it."""
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, (Sequence, np.ndarray)):
        raise ValueError(f"seeds must be a sequence of (row, col) cells or None, got {reprlib.repr(seeds)}")
    rows, cols = free.shape
    seen: dict[Cell, int] = {}
    for robot, seed in enumerate(seeds):
        if seed is None:
            continue
        cell = as_cell(seed)
        if cell is None:
            raise ValueError(f"robot {robot}: seed {seed!r} is not None or a (row, col) pair of integers")
        if not (0 <= cell[0] < rows and 0 <= cell[1] < cols):
            raise ValueError(f"robot {robot}: seed (row={cell[0]}, col={cell[1]}) is off the map of {rows} x {cols}")
        if not free[cell]:
            raise ValueError(f"robot {robot}: seed (row={cell[0]}, col={cell[1]}) is not a True cell of free")
        if cell in seen:
            raise ValueError(f"robots {seen[cell]} and {robot} share the seed (row={cell[0]}, col={cell[1]})")
        seen[cell] = robot


def _checked_inputs(
    free: np.ndarray,
    seeds: Sequence[Cell | None],
    weights: np.ndarray | None,
    capacities: Sequence[float] | np.ndarray | None,
    division: str,
    initial_correction: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(free, weights, capacities, correction)`` as float arrays, checked (``ValueError`` naming
    the argument otherwise)."""
    if division not in DIVISIONS:
        raise ValueError(f"unknown division {division!r}; use one of {DIVISIONS}")
    free = np.asarray(free, dtype=bool)
    if free.ndim != 2:
        raise ValueError(f"free must be a 2-D (rows, cols) mask, got shape {free.shape}")
    _check_seeds(free, seeds)
    n = len(seeds)
    weights = np.ones(free.shape) if weights is None else _float_array("weights", weights)
    if weights.shape != free.shape:
        raise ValueError(f"weights must have the shape of free {free.shape}, got {weights.shape}")
    if not np.all(np.isfinite(weights) & (weights >= 0)):
        raise ValueError("weights must be finite and non-negative")
    caps = np.ones(n) if capacities is None else _float_array("capacities", capacities)
    if caps.shape != (n,) or not np.all(np.isfinite(caps) & (caps > 0)):
        raise ValueError(f"capacities must be {n} positive finite numbers, got {capacities!r}")
    correction = np.ones(n) if initial_correction is None else _float_array("initial_correction", initial_correction)
    if correction.shape != (n,) or not np.all(np.isfinite(correction) & (correction > 0)):
        raise ValueError(f"initial_correction must be {n} positive finite numbers, got {initial_correction!r}")
    return free, weights, caps, correction


def darp(
    free: np.ndarray,
    seeds: Sequence[Cell | None],
    *,
    weights: np.ndarray | None = None,
    capacities: Sequence[float] | np.ndarray | None = None,
    division: str = "geodesic",
    rng: np.random.Generator,
    options: DarpOptions | None = None,
    initial_correction: np.ndarray | None = None,
    progress: Callable[..., None] | None = None,
) -> DarpResult:
    """Divide the True cells of ``free`` among robots seeded at ``seeds``.

    Args:
        free: ``(R, C)`` boolean mask of the cells to divide.
        seeds: Per robot, its seed cell in ``free``, or ``None`` (the robot gets nothing here).
        weights: ``(R, C)`` cost of each cell (defaults to 1); shares are sums of weights.
        capacities: Relative share of each robot (defaults to equal); robots in one component
            split that component's weight in proportion to their capacities.
        division: ``"geodesic"`` (A*-DARP) or ``"euclidean"`` (DARP) initial evaluation.
        rng: Random generator for the perturbation.
        options: Loop tuning (:class:`DarpOptions`).
        initial_correction: Warm start ``m_i`` per robot.
        progress: Called as ``progress(format, *args)`` every :data:`PROGRESS_EVERY` iterations
            of a component of :data:`PROGRESS_CELLS` cells or more, and at its fallback.

    Returns:
        A :class:`DarpResult`.

    Raises:
        ValueError: naming the argument (and robot), for a seed that is malformed, off the map,
            not in ``free`` or shared; ``weights`` not of ``free``'s shape or negative / not
            finite; capacities or ``initial_correction`` not ``len(seeds)`` positive finite numbers.
    """
    options = options or DarpOptions()
    free, weights, caps, correction = _checked_inputs(free, seeds, weights, capacities, division, initial_correction)
    assignment, targets, converged, iterations, fallback = _divide_components(
        free, seeds, weights, caps, correction, _Run(division, rng, options, progress)
    )
    return DarpResult(
        assignment=assignment,
        converged=converged,
        iterations=iterations,
        shares=_shares(assignment, weights, len(seeds)),
        targets=targets,
        fallback=fallback,
        correction=correction,
    )


def _shares(assignment: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """Weight assigned to each of ``n`` robots."""
    shares = np.bincount(assignment[assignment >= 0], weights=weights[assignment >= 0], minlength=n)
    return shares[:n]


@dataclass(frozen=True)
class _Run:
    """How one :func:`darp` call divides: the initial evaluation, the random generator, the tuning."""

    division: str
    rng: np.random.Generator
    options: DarpOptions
    progress: Callable[..., None] | None = None

    def tell(self, problem: _Component, what: str, *args: object) -> None:
        """A progress line about ``problem`` when it is large (:data:`PROGRESS_CELLS`)."""
        if self.progress is not None and problem.inside.size >= PROGRESS_CELLS:
            self.progress("DARP on %d cells: " + what, problem.inside.size, *args)


def _block_factor(seeds: Sequence[Cell], count: int, options: DarpOptions) -> int:
    """Side of the blocks DARP divides a component of ``count`` cells in: 1 (the cells
    themselves) up to ``options.coarse_above`` cells and ``options.coarse_work`` cells x robots,
    else about ``sqrt(count / coarse_cells)`` (at least 2), smaller while two seeds share a block."""
    if count <= options.coarse_above and count * len(seeds) <= options.coarse_work:
        return 1
    factor = max(2, math.ceil(math.sqrt(count / options.coarse_cells)))
    while factor > 1 and len({(r // factor, c // factor) for r, c in seeds}) < len(seeds):
        factor -= 1
    return factor


def _divide_blocks(
    comp: np.ndarray, seeds: list[Cell], weights: np.ndarray, targets: np.ndarray, correction: np.ndarray, run: _Run
) -> tuple[np.ndarray, bool, int, str, np.ndarray]:
    """:func:`_divide_component`, on blocks of the component's cells when it is large.

    The blocks' division is then repaired on the cells: each robot keeps the part of its
    blocks' cells connected to its seed, the cut-off parts go to the least-loaded adjacent
    territory (:func:`planners.paper.regions.repair` with the cell weights). A seed in a pocket
    of the cells that its blocks hide can leave its robot short, so the repaired division
    competes with the balanced geodesic Voronoi split on the cells (the loop's fallback,
    :func:`_fallback_division`, from distance maps computed once); the better balanced is kept.
    """
    factor = _block_factor(seeds, int(np.count_nonzero(comp)), run.options)
    if factor == 1:
        return _divide_component(comp, seeds, weights, targets, correction, run)
    blocks, block_weights = block_sums(comp, weights, factor)
    block_seeds = [(r // factor, c // factor) for r, c in seeds]
    coarse, ok, its, how, m = _divide_component(blocks, block_seeds, block_weights, targets, correction, run)
    local = np.where(comp, from_blocks(coarse, factor, comp.shape), -1)
    for robot, seed in enumerate(seeds):
        local[seed] = robot
    problem = _component_problem(comp, seeds, weights, run.division)
    run.tell(problem, "blocks of %d x %d divided; the repair and the balanced split", factor, factor)
    box = problem.window
    repaired = repair(local[box], problem.box, problem.seeds, cost=weights[box])
    repaired[~problem.box] = -1
    shares = np.bincount(repaired.ravel()[problem.inside], weights=problem.w, minlength=len(seeds))
    discrepancy = float(np.max(np.abs(shares - targets)))
    chosen, fallback = _fallback_division(problem, targets, run.options, (discrepancy, repaired))
    kept_blocks = fallback == "best-connected"
    run.tell(problem, "kept the %s division", "repaired blocks'" if kept_blocks else "balanced split's")
    return problem.placed(chosen), ok and kept_blocks, its, (how if kept_blocks else fallback), m


def _seeded_components(free: np.ndarray, seeds: Sequence[Cell | None]) -> Iterator[tuple[np.ndarray, list[int]]]:
    """Each component of ``free`` holding some seed, with its robots (in index order)."""
    labels, count = _component_labels(free)
    for comp_id in range(1, count + 1):
        robots = [i for i, s in enumerate(seeds) if s is not None and labels[s] == comp_id]
        if robots:
            yield labels == comp_id, robots


def _component_targets(
    free: np.ndarray, seeds: Sequence[Cell | None], weights: np.ndarray, caps: np.ndarray
) -> np.ndarray:
    """Fair share of each robot: its component's weight in proportion to the capacities there."""
    targets = np.zeros(len(seeds))
    for comp, robots in _seeded_components(free, seeds):
        targets[robots] = float(weights[comp].sum()) * caps[robots] / caps[robots].sum()
    return targets


def _divide_components(
    free: np.ndarray,
    seeds: Sequence[Cell | None],
    weights: np.ndarray,
    caps: np.ndarray,
    correction: np.ndarray,
    run: _Run,
) -> tuple[np.ndarray, np.ndarray, bool, int, list[str]]:
    """Each component of ``free`` divided among the robots seeded in it (``correction`` updated
    in place): ``(assignment, targets, converged, iterations, fallback kinds)``."""
    assignment = np.full(free.shape, -1, dtype=np.int64)
    targets = _component_targets(free, seeds, weights, caps)
    converged = True
    iterations = 0
    fallback: list[str] = []
    for comp, robots in _seeded_components(free, seeds):
        if len(robots) == 1:
            assignment[comp] = robots[0]
            continue
        local_seeds: list[Cell] = [seeds[i] for i in robots]  # type: ignore[misc]
        local, ok, its, how, m = _divide_blocks(comp, local_seeds, weights, targets[robots], correction[robots], run)
        correction[robots] = m
        assignment[comp] = np.asarray(robots)[local[comp]]
        converged &= ok
        iterations += its
        if how:
            fallback.append(how)
    return assignment, targets, bool(converged), iterations, fallback


def _normalise(raw: np.ndarray, width: float) -> np.ndarray:
    lo, hi = float(raw.min()), float(raw.max())
    if hi - lo <= 0:
        return np.ones_like(raw)
    return 1.0 - width + 2.0 * width * (raw - lo) / (hi - lo)


@dataclass(frozen=True)
class _Component:
    """One connected component cut to its bounding box, with what every DARP iteration reads.

    Attributes:
        shape: Shape of the whole mask the component lies in.
        offset: ``(row, col)`` of the box's corner in that mask.
        box: The component's cells inside its bounding box.
        seeds: The robots' seeds in box coordinates.
        inside: Flat (box) indices of the component's cells.
        graph: :func:`~planners.paper.distances.cell_graph` of ``box``.
        dist: ``(n, inside.size)`` distances of each cell to each seed, scaled by ``unit``.
        unit: Length of one grid step in the units of ``dist``.
        w: Weight of each cell of ``inside``.
        seed_flat: Position of each seed in ``inside``.
    """

    shape: tuple[int, int]
    offset: tuple[int, int]
    box: np.ndarray
    seeds: list[Cell]
    inside: np.ndarray
    graph: csr_matrix
    dist: np.ndarray
    unit: float
    w: np.ndarray
    seed_flat: np.ndarray

    @property
    def window(self) -> tuple[slice, slice]:
        """Where the box lies in the whole mask."""
        (r0, c0), (rows, cols) = self.offset, self.box.shape
        return slice(r0, r0 + rows), slice(c0, c0 + cols)

    def placed(self, local: np.ndarray) -> np.ndarray:
        """A box-shaped label array put into a ``-1`` array of the whole mask's shape."""
        out = np.full(self.shape, -1, dtype=np.int64)
        out[self.window] = local
        return out


def _component_problem(comp: np.ndarray, seeds: list[Cell], weights: np.ndarray, division: str) -> _Component:
    """The component ``comp`` cut to its box, with its seed distances (eqs. 5 / 16) and weights."""
    rows_idx, cols_idx = np.nonzero(comp)
    r0, r1, c0, c1 = rows_idx.min(), rows_idx.max() + 1, cols_idx.min(), cols_idx.max() + 1
    box = comp[r0:r1, c0:c1]
    local_seeds = [(s[0] - r0, s[1] - c0) for s in seeds]
    n = len(seeds)
    inside = np.flatnonzero(box)
    graph = cell_graph(box)
    if division == "geodesic":
        # A* lengths (eq. 16) plus a small Euclidean tie-break: on a 4-grid many cells are
        # equidistant, so without it shares jump by whole bands and never balance.
        dist = geodesic_distance_maps(box, local_seeds, graph).reshape(n, -1)[:, inside]
        dist = dist + TIE_BREAK * euclidean_distance_maps(box.shape, local_seeds).reshape(n, -1)[:, inside]
    else:
        dist = euclidean_distance_maps(box.shape, local_seeds).reshape(n, -1)[:, inside]
    unit = 1.0 / max(float(dist.max()), 1.0)
    seed_flat = np.array([np.flatnonzero(inside == s[0] * box.shape[1] + s[1])[0] for s in local_seeds])
    return _Component(
        shape=(int(comp.shape[0]), int(comp.shape[1])),
        offset=(int(r0), int(c0)),
        box=box,
        seeds=local_seeds,
        inside=inside,
        graph=graph,
        dist=dist * unit,
        unit=unit,
        w=weights[r0:r1, c0:c1].ravel()[inside],
        seed_flat=seed_flat,
    )


def region_parts(grid2: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The 4-connected parts of every robot's region of the label array ``grid2`` (``-1``: no
    robot) in one labelling: ``(part of each cell, flat; parts per robot)``."""
    index = np.arange(grid2.size).reshape(grid2.shape)
    right = (grid2[:, :-1] == grid2[:, 1:]) & (grid2[:, :-1] >= 0)
    down = (grid2[:-1, :] == grid2[1:, :]) & (grid2[:-1, :] >= 0)
    src = np.concatenate([index[:, :-1][right], index[:-1, :][down]])
    dst = np.concatenate([index[:, 1:][right], index[1:, :][down]])
    links = coo_matrix((np.ones(src.size, dtype=np.int8), (src, dst)), shape=(grid2.size, grid2.size))
    count, part = connected_components(links.tocsr(), directed=False)
    flat = grid2.ravel()
    owner = np.full(count, -1, dtype=np.int64)
    owner[part] = flat
    return part, np.bincount(owner[owner >= 0], minlength=n)


def _update_connectivity(problem: _Component, grid2: np.ndarray, conn: np.ndarray, width: float) -> bool:
    """Eq. 11 in place: ``conn[i]`` for every robot's region in ``grid2``; True when all are connected."""
    part, parts = region_parts(grid2, len(problem.seeds))
    conn[parts <= 1] = 1.0
    cols = grid2.shape[1]
    for i in np.flatnonzero(parts > 1).tolist():
        seed = problem.seeds[i]
        region = grid2 == i
        own = (part == part[seed[0] * cols + seed[1]]).reshape(grid2.shape)
        d_own = set_distance(problem.box, own, problem.graph)
        d_other = set_distance(problem.box, region & ~own, problem.graph)
        raw = d_own.ravel()[problem.inside] - d_other.ravel()[problem.inside]
        conn[i] = _normalise(raw, width)
    return bool((parts <= 1).all())


def _assignment(
    dist: np.ndarray, m: np.ndarray, conn: np.ndarray, noise: np.ndarray, perturbation: float
) -> np.ndarray:
    """Eqs. 2 and 12: the robot of least ``E_i = dist_i * m_i * C_i`` (times ``1 + perturbation *
    noise_i`` when ``perturbation > 0``) per cell; by the compiled one-pass kernel
    (:func:`planners.kernels.darp_argmin.scaled_argmin`) where the kernels are enabled."""
    if jit.enabled():
        return scaled_argmin(dist, m, conn, noise, perturbation)
    evaluation = dist * m[:, None] * conn
    if perturbation > 0:
        evaluation = evaluation * (1.0 + perturbation * noise)
    return np.argmin(evaluation, axis=0)


def _darp_loop(
    problem: _Component, targets: np.ndarray, run: _Run, correction: np.ndarray
) -> tuple[np.ndarray | None, int, tuple[float, np.ndarray] | None, np.ndarray]:
    """The DARP iterations (eqs. 2-12): ``(converged box labels or None, iterations, best
    connected (discrepancy, labels) seen, final m)``."""
    rng, options = run.rng, run.options
    n, inside, w = len(problem.seeds), problem.inside, problem.w
    m = np.array(correction, dtype=float)
    conn = np.ones((n, inside.size))
    tolerance = max(float(w.max()), options.tolerance * float(targets.min()))
    grid = np.full(problem.box.size, -1, dtype=np.int64)
    best: tuple[float, np.ndarray] | None = None
    for it in range(1, options.max_iter + 1):
        if it > 1 and (it - 1) % options.relax_every == 0:
            tolerance *= options.relax_factor
        noise = rng.random((n, inside.size)) if options.perturbation > 0 else np.zeros((0, 0))
        assign = _assignment(problem.dist, m, conn, noise, options.perturbation)
        assign[problem.seed_flat] = np.arange(n)
        shares = np.bincount(assign, weights=w, minlength=n)
        grid[inside] = assign
        grid2 = grid.reshape(problem.box.shape)
        all_connected = _update_connectivity(problem, grid2, conn, options.connectivity)
        discrepancy = float(np.max(np.abs(shares - targets)))
        if it % PROGRESS_EVERY == 0:
            run.tell(problem, "iteration %d of %d, share discrepancy %.0f", it, options.max_iter, discrepancy)
        if all_connected:
            if discrepancy <= tolerance:
                return grid2, it, best, m
            if best is None or discrepancy < best[0]:
                best = (discrepancy, grid2.copy())
        log_m = np.log(m) + np.clip(options.step * (shares - targets) / np.maximum(targets, 1e-9), -0.5, 0.5)
        m = np.exp(np.clip(log_m - log_m.mean(), -7.0, 7.0))
    return None, options.max_iter, best, m


def _fallback_division(
    problem: _Component, targets: np.ndarray, options: DarpOptions, best: tuple[float, np.ndarray] | None
) -> tuple[np.ndarray, str]:
    """Box labels when the loop did not converge: the better balanced of the best connected
    assignment seen and the repaired additively weighted Voronoi split."""
    # Additively weighted geodesic Voronoi (E_i = d_i + b_i), balanced by the same gradient
    # rule on b_i. With geodesic d_i and ties to the lower index every such region is
    # connected (each cell's predecessor on its robot's shortest path scores lower still);
    # the final repair makes it so for Euclidean d_i too.
    n, inside, w = len(problem.seeds), problem.inside, problem.w
    bias, _ = _additive_balance(problem.dist, w, targets, problem.seed_flat, options, problem.unit)
    voronoi = np.argmin(problem.dist + bias[:, None], axis=0)
    voronoi[problem.seed_flat] = np.arange(n)
    candidates: list[tuple[float, np.ndarray, str]] = []
    if best is not None:
        candidates.append((best[0], best[1], "best-connected"))
    g = np.full(problem.box.size, -1, dtype=np.int64)
    g[inside] = voronoi
    fixed = repair(g.reshape(problem.box.shape), problem.box, problem.seeds)
    shares = np.bincount(fixed.ravel()[inside], weights=w, minlength=n)
    candidates.append((float(np.max(np.abs(shares - targets))), fixed, "repaired"))
    _discrepancy, chosen, how = min(candidates, key=lambda c: c[0])
    return chosen, how


def _divide_component(
    comp: np.ndarray, seeds: list[Cell], weights: np.ndarray, targets: np.ndarray, correction: np.ndarray, run: _Run
) -> tuple[np.ndarray, bool, int, str, np.ndarray]:
    """DARP on one connected component: ``(local labels 0..n-1 on comp, -1 elsewhere;
    converged, iterations, fallback kind or "", final m)``."""
    problem = _component_problem(comp, seeds, weights, run.division)
    converged, iterations, best, m = _darp_loop(problem, targets, run, correction)
    if converged is not None:
        return problem.placed(converged), True, iterations, "", m
    run.tell(problem, "no convergence in %d iterations; the fallback division", iterations)
    chosen, how = _fallback_division(problem, targets, run.options, best)
    return problem.placed(chosen), False, iterations, how, m


def _additive_balance(
    dist: np.ndarray,
    w: np.ndarray,
    targets: np.ndarray,
    seed_flat: np.ndarray,
    options: DarpOptions,
    unit: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ``b_i`` minimising the share discrepancy of ``argmin_i (d_i + b_i)``.

    ``unit`` is the length of one grid step in the units of ``dist``.
    """
    n = dist.shape[0]
    bias = np.zeros(n)
    best: tuple[float, np.ndarray, np.ndarray] = (np.inf, bias.copy(), np.zeros(n))
    step = unit
    for _ in range(options.max_iter):
        assign = shifted_argmin(dist, bias) if jit.enabled() else np.argmin(dist + bias[:, None], axis=0)
        assign[seed_flat] = np.arange(n)
        shares = np.bincount(assign, weights=w, minlength=n)
        error = float(np.max(np.abs(shares - targets)))
        if error < best[0]:
            best = (error, bias.copy(), shares)
        if error <= float(w.max()):
            break
        bias = bias + step * np.clip((shares - targets) / targets, -1.0, 1.0)
        step = max(step * 0.995, 0.01 * unit)
    return best[1], best[2]
