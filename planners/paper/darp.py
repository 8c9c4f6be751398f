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

import reprlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from coverage_envs.grid_map import FOUR_CONNECTED, Cell, as_cell
from planners.paper.distances import cell_graph, distance_to_set, euclidean_distance_maps, geodesic_distance_maps
from planners.paper.regions import repair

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
    """

    max_iter: int = 300
    step: float = 0.05
    connectivity: float = 0.02
    perturbation: float = 1e-4
    tolerance: float = 0.005
    relax_every: int = 25
    relax_factor: float = 1.25

    def __post_init__(self) -> None:
        if self.max_iter < 1:
            raise ValueError(f"max_iter must be positive, got {self.max_iter}")
        if self.step <= 0 or self.connectivity < 0 or self.perturbation < 0 or self.tolerance < 0:
            raise ValueError("step must be positive; connectivity, perturbation, tolerance non-negative")
        if self.relax_every < 1 or self.relax_factor < 1.0:
            raise ValueError("relax_every must be >= 1 and relax_factor >= 1")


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

    Returns:
        A :class:`DarpResult`.

    Raises:
        ValueError: naming the argument (and robot), for a seed that is malformed, off the map,
            not in ``free`` or shared; ``weights`` not of ``free``'s shape or negative / not
            finite; capacities or ``initial_correction`` not ``len(seeds)`` positive finite numbers.
    """
    if division not in DIVISIONS:
        raise ValueError(f"unknown division {division!r}; use one of {DIVISIONS}")
    options = options or DarpOptions()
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
    assignment = np.full(free.shape, -1, dtype=np.int64)
    targets = np.zeros(n)
    labels, count = _component_labels(free)
    converged = True
    iterations = 0
    fallback: list[str] = []
    for comp_id in range(1, count + 1):
        robots = [i for i, s in enumerate(seeds) if s is not None and labels[s] == comp_id]
        if not robots:
            continue
        comp = labels == comp_id
        total = float(weights[comp].sum())
        targets[robots] = total * caps[robots] / caps[robots].sum()
        if len(robots) == 1:
            assignment[comp] = robots[0]
            continue
        local, ok, its, how, m = _divide_component(
            comp,
            [seeds[i] for i in robots],  # type: ignore[misc]
            weights,
            targets[robots],
            division,
            rng,
            options,
            correction[robots],
        )
        correction[robots] = m
        assignment[comp] = np.asarray(robots)[local[comp]]
        converged &= ok
        iterations += its
        if how:
            fallback.append(how)
    shares = np.bincount(assignment[assignment >= 0], weights=weights[assignment >= 0], minlength=n)
    return DarpResult(
        assignment=assignment,
        converged=bool(converged),
        iterations=iterations,
        shares=shares[:n],
        targets=targets,
        fallback=fallback,
        correction=correction,
    )


def _normalise(raw: np.ndarray, width: float) -> np.ndarray:
    lo, hi = float(raw.min()), float(raw.max())
    if hi - lo <= 0:
        return np.ones_like(raw)
    return 1.0 - width + 2.0 * width * (raw - lo) / (hi - lo)


def _divide_component(
    comp: np.ndarray,
    seeds: list[Cell],
    weights: np.ndarray,
    targets: np.ndarray,
    division: str,
    rng: np.random.Generator,
    options: DarpOptions,
    correction: np.ndarray,
) -> tuple[np.ndarray, bool, int, str, np.ndarray]:
    """DARP on one connected component; returns local labels (0..n-1 on ``comp``)."""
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
    dist = dist * unit
    w = weights[r0:r1, c0:c1].ravel()[inside]
    seed_flat = np.array([np.flatnonzero(inside == s[0] * box.shape[1] + s[1])[0] for s in local_seeds])
    m = np.array(correction, dtype=float)
    conn = np.ones((n, inside.size))
    tolerance = max(float(w.max()), options.tolerance * float(targets.min()))
    grid = np.full(box.size, -1, dtype=np.int64)
    best: tuple[float, np.ndarray] | None = None
    assign = np.zeros(inside.size, dtype=np.int64)
    for it in range(1, options.max_iter + 1):
        if it > 1 and (it - 1) % options.relax_every == 0:
            tolerance *= options.relax_factor
        evaluation = dist * m[:, None] * conn
        if options.perturbation > 0:
            evaluation = evaluation * (1.0 + options.perturbation * rng.random(evaluation.shape))
        assign = np.argmin(evaluation, axis=0)
        assign[seed_flat] = np.arange(n)
        shares = np.bincount(assign, weights=w, minlength=n)
        grid[inside] = assign
        grid2 = grid.reshape(box.shape)
        all_connected = True
        for i in range(n):
            region = grid2 == i
            lab, k = ndimage.label(region, structure=FOUR_CONNECTED)
            if k <= 1:
                conn[i] = 1.0
                continue
            all_connected = False
            own = lab == lab[local_seeds[i]]
            d_own, _ = distance_to_set(box, own, graph)
            d_other, _ = distance_to_set(box, region & ~own, graph)
            raw = d_own.ravel()[inside] - d_other.ravel()[inside]
            conn[i] = _normalise(raw, options.connectivity)
        discrepancy = float(np.max(np.abs(shares - targets)))
        if all_connected:
            if discrepancy <= tolerance:
                out = np.full(comp.shape, -1, dtype=np.int64)
                out[r0:r1, c0:c1] = grid2
                return out, True, it, "", m
            if best is None or discrepancy < best[0]:
                best = (discrepancy, grid2.copy())
        log_m = np.log(m) + np.clip(options.step * (shares - targets) / np.maximum(targets, 1e-9), -0.5, 0.5)
        m = np.exp(np.clip(log_m - log_m.mean(), -7.0, 7.0))
    out = np.full(comp.shape, -1, dtype=np.int64)
    # Fallback: additively weighted geodesic Voronoi (E_i = d_i + b_i), balanced by the same
    # gradient rule on b_i. With geodesic d_i and ties to the lower index every such region is
    # connected (each cell's predecessor on its robot's shortest path scores lower still);
    # the final repair makes it so for Euclidean d_i too.
    bias, _ = _additive_balance(dist, w, targets, seed_flat, options, unit)
    voronoi = np.argmin(dist + bias[:, None], axis=0)
    voronoi[seed_flat] = np.arange(n)
    candidates: list[tuple[float, np.ndarray, str]] = []
    if best is not None:
        candidates.append((best[0], best[1], "best-connected"))
    g = np.full(box.size, -1, dtype=np.int64)
    g[inside] = voronoi
    fixed = repair(g.reshape(box.shape), box, local_seeds)
    shares = np.bincount(fixed.ravel()[inside], weights=w, minlength=n)
    candidates.append((float(np.max(np.abs(shares - targets))), fixed, "repaired"))
    discrepancy, chosen, how = min(candidates, key=lambda c: c[0])
    out[r0:r1, c0:c1] = chosen
    return out, False, options.max_iter, how, m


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
        assign = np.argmin(dist + bias[:, None], axis=0)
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
