"""The multi-robot coverage planner: A*-DARP division, spanning-tree coverage, UF compensation.

Huang, Li and Zhao, "A Multi-robot Coverage Path Planning Algorithm Based on Improved DARP
Algorithm" (Sections 2-3), on top of DARP (Kapoutsis, Chatzichristofis, Kosmatopoulos, J.
Intell. Robot. Syst. 86, 2017) and STC (Gabriely and Rimon, AMAI 31, 2001). The pipeline:

1. *Reachable space and mega cells.* Only free cells connected to some start are planned.
   Mega cells (2 x 2) holding two or more starts are not divided (their cells are treated as
   small cells).
2. *Seeds.* A robot whose start lies in a free mega cell seeds DARP there. A robot starting in
   a small cell walks (breadth-first, through small cells only) to the nearest free mega cell
   that is nobody's seed; that chain of small cells is reserved for it. A robot with no such
   mega cell takes part only in step 5.
3. *Cell weights.* Every small cell (and every cell of a mega-cell group without a seed) is
   attached to its geodesically nearest divided mega cell, whose weight grows by its cost
   (2 per small cell: in and out of a UF spike; 1 per cell of an extra STC loop), so DARP
   balances the time of the walks, not only the mega cells.
4. *DARP* (:mod:`planners.darp`) on each mega-cell component with the robots seeded in it.
5. *Territories.* The fine cells of each robot's mega cells, its chain and its start; every
   other reachable cell joins the geodesically nearest territory (which keeps territories
   connected). Territories are disjoint, 4-connected and contain their robot's start.
6. *Walks* (:mod:`planners.uf_compensation`): STC cycle(s) plus UF spikes, inside the
   territory only, so robots never share a cell and run collision-free. With ``portfolio``
   (:mod:`planners.portfolio`) greedy and tree walks of the territory are tried too and the
   fastest is kept.
7. *Rebalancing* (``rebalance`` passes): the fair shares are rescaled by each robot's measured
   walk time and DARP runs again (warm-started); the plan with the lowest makespan is kept.
   Skipped when the growth division is tried (step 8).
8. *Candidate divisions and refinement* (``refine``, :mod:`planners.rebalance`): next to
   DARP's division, ``growth`` adds load-balanced growth from the starts on the fine grid (maps
   with few free mega cells) and ``bisection`` near-rectangular territories by recursive
   bisection (:mod:`planners.bisection`: long sweeps on open maps; with both of those in play
   DARP's division is left out). In each candidate chunks of the slowest robots' territories
   move to faster neighbours while that lowers the pair's time; only the two walks are
   recomputed. Territories stay disjoint, 4-connected and hold their starts. On maps of over
   :data:`THOROUGH_CELLS` reachable cells candidates whose initial makespan is over
   :data:`CANDIDATE_SLACK` times the best one's are not refined. The candidate with the lowest
   refined makespan is kept (``diagnostics["division_kind"]``).
9. *Polish* (with ``portfolio``): every final walk gets turn-aware shortcuts and turn-saving
   reversals (:func:`planners.portfolio.improve_walk`); the slowest robot then tries the rest
   of the portfolio, then the new slowest, until the slowest has tried it (the makespan is
   the same as if every robot had; the others keep their walks).
10. *Second round* (``second_round``; by default on maps of at most
    :data:`THOROUGH_CELLS` reachable cells): every robot tries the polish walks, the
    refinement runs again by the times of those walks (the first one judged moves by the
    cheaper base walks, so robots with slack can now take cells from the slowest), and step 9
    runs again; the result is kept when the makespan drops.

A robot whose territory is just its start (boxed in by other robots' starts) gets the path
``[start]`` and time 0.
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from coverage_envs.grid_map import Cell, GridMap
from coverage_envs.lower_bounds import relaxation_lower_bound, turn_lower_bound
from coverage_envs.metrics import (
    T_STRAIGHT,
    T_TURN,
    check_times,
    compute_metrics,
    makespan_lower_bound,
    path_timing,
)
from planners.bisection import bisection_division
from planners.corridor_tour import corridor_share
from planners.darp import DIVISIONS, DarpOptions, DarpResult, darp
from planners.distances import NEIGHBOURS, distance_to_set
from planners.mega_grid import MegaGrid, full_mega_cells, to_fine
from planners.portfolio import BASE_WALKS, EXTRA_WALKS, POLISH_WALKS, ScoredWalk, best_walk, improve_walk
from planners.rebalance import rebalance_territories
from planners.regions import grow, grow_balanced, repair, territories_valid
from planners.shortcuts import shorten_returns
from planners.spanning_tree import TREES
from planners.uf_compensation import territory_walk

COMPENSATIONS = ("uf", None)

#: Named option sets. ``expert`` is the default.
PRESETS: dict[str, dict[str, Any]] = {
    "darp-stc": {
        "division": "euclidean",
        "tree": "kruskal",
        "compensation": None,
        "rebalance": 0,
        "portfolio": False,
        "refine": 0,
        "growth": False,
        "cover": False,
        "fast": False,
        "bisection": False,
        "second_round": False,
    },
    "astar-darp-uf-stc": {
        "division": "geodesic",
        "tree": "kruskal",
        "compensation": "uf",
        "rebalance": 0,
        "portfolio": False,
        "refine": 0,
        "growth": False,
        "cover": False,
        "fast": False,
        "bisection": False,
        "second_round": False,
    },
    "expert": {
        "division": "geodesic",
        "tree": "turn-aware",
        "compensation": "uf",
        "rebalance": 1,
        "portfolio": True,
        "refine": 15,
        "growth": True,
        "cover": False,
        "fast": False,
        "bisection": True,
        "second_round": "auto",
    },
}
PRESETS["expert-fast"] = {**PRESETS["expert"], "fast": True}
DEFAULT_METHOD = "expert"

# Key of the per-call cache of deterministic walks in the resolved options (removed before the
# options are reported).
WALK_CACHE = "_walk_cache"
# Approximate walk cost of a cell that is not on a main STC loop.
SMALL_CELL_COST = 2.0
LOOP_CELL_COST = 1.0
# Refinement budgets stop growing with the map beyond this many cells (planning-time target).
REFINE_CELLS_CAP = 12_000
# Corridor-cell share from which a territory's base portfolio includes the corridor tour.
CORRIDOR_BASE_SHARE = 0.2
# With ``fast``, only corridors at least this many cells long count (aisles, not corners).
CORRIDOR_MIN_LENGTH = 3
# Share of a territory's cells in its full mega cells below which the base portfolio leaves out
# the STC walk (few, small spanning trees and many UF spikes: slow to build and never the
# fastest there); the final polish still tries it.
STC_BASE_SHARE = 0.25
# Territories up to this size get the whole portfolio in the final polish.
POLISH_CELLS = 4_000
# DARP's iteration cap when other candidate divisions are tried too (and ``darp_options`` is not
# given): on the bundled maps the same mean gap as with DarpOptions' 300, for a tenth less time.
CANDIDATE_DARP_ITERATIONS = 100
# Maps of up to this many reachable cells get the thorough search: every candidate division is
# refined, and the second round (step 10) runs; larger maps stay within the planning-time target.
THOROUGH_CELLS = 2_500
# On larger maps, candidate divisions whose initial makespan exceeds the best one's by this
# factor are not refined.
CANDIDATE_SLACK = 1.15
# The fine-grid growth division is tried when DARP divides less than this share of the cells.
GROWTH_BELOW = 0.5


@dataclass(frozen=True)
class RobotPlan:
    """One robot's part of a plan.

    Attributes:
        start: ``(row, col)`` start cell.
        path: Cells from the start; consecutive cells are 4-neighbours.
        time: Turn-weighted time ``T_i`` of the path (the shared metric).
        moves: Number of moves.
        turns: Number of 90-degree turns.
        territory_cells: Number of fine cells in the robot's territory.
    """

    start: Cell
    path: list[Cell]
    time: float
    moves: int
    turns: int
    territory_cells: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "start": [int(self.start[0]), int(self.start[1])],
            "path": [[int(r), int(c)] for r, c in self.path],
            "time": float(self.time),
            "moves": int(self.moves),
            "turns": int(self.turns),
            "territory_cells": int(self.territory_cells),
        }


def _json_safe(value: Any) -> Any:
    """Convert numpy scalars / arrays to Python, ``inf`` / ``nan`` to ``None``."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass(frozen=True)
class Plan:
    """A multi-robot coverage plan.

    Attributes:
        robots: One :class:`RobotPlan` per robot, in start order.
        assignment: ``(rows, cols)`` int array: robot index per fine cell (its territory),
            ``-1`` for obstacles and unreachable cells.
        small_cells: ``(rows, cols)`` bool: reachable free cells in no free mega cell.
        metrics: :func:`coverage_envs.metrics.compute_metrics` of the paths, plus
            ``lower_bound`` and ``optimality_gap`` (makespan / lower bound), and the tighter
            ``turn_lower_bound`` (:func:`coverage_envs.lower_bounds.turn_lower_bound`, which also
            counts the turns no coverage avoids) with ``turn_gap``.
        diagnostics: Division and planning details (see :func:`plan`).
        planning_time: Wall-clock seconds spent in :func:`plan`.
        options: The resolved options.
    """

    robots: list[RobotPlan]
    assignment: np.ndarray
    small_cells: np.ndarray
    metrics: dict[str, Any]
    diagnostics: dict[str, Any]
    planning_time: float
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def paths(self) -> list[list[Cell]]:
        return [r.path for r in self.robots]

    @property
    def makespan(self) -> float:
        return float(self.metrics["makespan"])

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict: ``robots``, ``metrics``, ``diagnostics``, ``options``, ``planning_time``."""
        return _json_safe(
            {
                "robots": [r.to_dict() for r in self.robots],
                "metrics": self.metrics,
                "diagnostics": self.diagnostics,
                "options": self.options,
                "planning_time": self.planning_time,
            }
        )

    def to_json(self, **kwargs: Any) -> str:
        return json.dumps(self.to_dict(), **kwargs)


def resolve_options(method: str | None, overrides: dict[str, Any]) -> dict[str, Any]:
    """Merge a preset with explicitly given options and validate them."""
    name = DEFAULT_METHOD if method is None else method
    if not isinstance(name, str) or name not in PRESETS:  # a list would fail as "unhashable type"
        raise ValueError(f"unknown method {name!r}; presets: {', '.join(PRESETS)}")
    options = dict(PRESETS[name])
    options["method"] = name
    options.update(overrides)
    if options["division"] not in DIVISIONS:
        raise ValueError(f"unknown division {options['division']!r}; use one of {DIVISIONS}")
    if options["tree"] not in TREES:
        raise ValueError(f"unknown tree {options['tree']!r}; use one of {TREES}")
    if options["compensation"] not in COMPENSATIONS:
        raise ValueError(f"unknown compensation {options['compensation']!r}; use 'uf' or None")
    for key in ("rebalance", "refine"):
        value = options[key]
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{key} must be a non-negative integer, got {value!r}")
    for key in ("portfolio", "growth", "cover", "fast", "bisection"):
        if not isinstance(options[key], (bool, np.bool_)):
            raise ValueError(f"{key} must be True or False, got {options[key]!r}")
    if options["second_round"] != "auto" and not isinstance(options["second_round"], (bool, np.bool_)):
        raise ValueError(f"second_round must be True, False or 'auto', got {options['second_round']!r}")
    return options


def plan(
    grid_map: GridMap,
    starts: Sequence[Sequence[int]],
    *,
    method: str | None = None,
    division: str | None = None,
    tree: str | None = None,
    compensation: str | None = "default",
    seed: int = 0,
    return_to_start: bool = False,
    t_s: float = T_STRAIGHT,
    t_t: float = T_TURN,
    capacities: Sequence[float] | None = None,
    rebalance: int | None = None,
    portfolio: bool | None = None,
    refine: int | None = None,
    growth: bool | None = None,
    cover: bool | None = None,
    fast: bool | None = None,
    bisection: bool | None = None,
    second_round: bool | str | None = None,
    darp_options: DarpOptions | None = None,
    certify: bool = False,
) -> Plan:
    """Plan collision-free coverage paths for robots starting at ``starts``.

    Args:
        grid_map: The map.
        starts: One ``(row, col)`` start per robot.
        method: Preset name (:data:`PRESETS`: ``"darp-stc"``, ``"astar-darp-uf-stc"``,
            ``"expert"``); its values fill the options not given explicitly. Default
            ``"expert"``.
        division: ``"geodesic"`` (A*-DARP) or ``"euclidean"`` (DARP) initial evaluation.
        tree: ``"kruskal"`` or ``"turn-aware"``.
        compensation: ``"uf"`` (cover every reachable cell) or ``None`` (plain STC); the
            default takes the preset's value.
        seed: Seed of the one random generator used.
        return_to_start: Make every path end back at its start.
        t_s: Time of a straight move.
        t_t: Time of a 90-degree turn and move.
        capacities: Relative share of each robot (defaults to equal).
        rebalance: Number of time-based rebalancing passes (DARP re-runs; none when the
            growth division is tried).
        portfolio: Walk each territory several ways and keep the fastest
            (:mod:`planners.portfolio`; only with ``compensation="uf"``).
        refine: Cell-moving rebalancing (:mod:`planners.rebalance`) after the passes, with a
            budget of ``refine`` x reachable cells (at most 12,000) walked per division; 0 = off.
        growth: On maps where DARP divides less than half the cells, also try a division grown
            straight on the fine grid (load-balanced growth from the starts) and keep whichever
            division ends with the lower makespan.
        bisection: Also try a division into near-rectangular territories by recursive
            bisection (:func:`planners.bisection.bisection_division`) and keep whichever
            division ends with the lowest makespan (on by default in ``expert``; on empty
            maps it cuts the makespan by about 5 %).
        second_round: Step 10 of the module docstring (with ``portfolio``): ``True`` always,
            ``False`` never; ``"auto"`` (the ``expert`` default) runs it on maps of at most
            :data:`THOROUGH_CELLS` reachable cells, so that 64 x 64 maps stay within the
            planning-time target. It lowers makespans on larger maps too, for about twice the
            planning time (README, gaps table with ``--second-round``).
        cover: Finally also walk the slowest robot's territory along a minimum-turn path
            cover (:mod:`planners.cover_tour`), then the new slowest robot's, until the slowest
            has been tried (territories of up to 4,000 cells; with ``portfolio``). Off in
            every preset: on the bundled maps it lowers makespans by 0-2 % for up to about 3 x
            the planning time (``benchmarks/planner_tables.py --only gaps --cover``).
        fast: While divisions are compared and refined, walk with the corridor tour only the
            territories made largely of corridors at least 3 cells long (aisles), not those of
            short corridors and corners too (maps of scattered obstacles). Faster there, with
            longer makespans (preset ``"expert-fast"``).
        darp_options: DARP loop tuning (default :class:`planners.darp.DarpOptions`, with
            at most 100 iterations when other candidate divisions are tried too).
        certify: Also solve the linear relaxation of the coverage problem
            (:func:`coverage_envs.lower_bounds.relaxation_lower_bound`, a fraction of a second
            on 64 x 64 maps, not counted in ``planning_time``) and report its bound as
            ``metrics["relaxation_lower_bound"]`` and ``metrics["relaxation_gap"]``: no plan
            of these robots can have a makespan below it, so the gap is certified.

    Returns:
        A :class:`Plan`. Its ``diagnostics`` hold ``converged``, ``iterations``, ``fallback``,
        ``shares`` (territory cells per robot), ``darp_shares`` / ``darp_targets`` (weights),
        ``max_share_discrepancy``, ``unreachable_cells``, ``seedless_robots``, ``passes``,
        ``valid_territories``, ``walks`` (the kind of each walk), ``refine_moves`` and
        ``division_kind`` (``"darp"``, ``"growth"`` or ``"bisection"``: the division kept).

    Raises:
        ValueError: for bad starts (off the map, on an obstacle, duplicated), a map without
            free cells, more robots than reachable cells, or unknown option values.
    """
    began = time.perf_counter()
    overrides: dict[str, Any] = {
        k: v
        for k, v in (
            ("division", division),
            ("tree", tree),
            ("rebalance", rebalance),
            ("portfolio", portfolio),
            ("refine", refine),
            ("growth", growth),
            ("cover", cover),
            ("fast", fast),
            ("bisection", bisection),
            ("second_round", second_round),
        )
        if v is not None
    }
    if compensation != "default":
        overrides["compensation"] = compensation
    options = resolve_options(method, overrides)
    options[WALK_CACHE] = {}
    if not isinstance(grid_map, GridMap):
        raise TypeError(
            f"grid_map must be a GridMap (GridMap(obstacles) for an array, coverage_envs.load_map for "
            f"a name or a path), got {type(grid_map).__name__}"
        )
    check_times(t_s, t_t)
    for name, flag in (("return_to_start", return_to_start), ("certify", certify)):
        if not isinstance(flag, (bool, np.bool_)):
            raise ValueError(f"{name} must be True or False, got {flag!r}")
    if darp_options is not None and not isinstance(darp_options, DarpOptions):
        raise ValueError(
            f"darp_options must be a planners.DarpOptions (or None), got {type(darp_options).__name__}"
        )
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if grid_map.n_free == 0:
        raise ValueError("the map has no free cell")
    cells = grid_map.validate_starts(starts)
    n = len(cells)
    reachable = grid_map.reachable_mask(cells)
    if n > int(reachable.sum()):
        raise ValueError(f"{n} robots but only {int(reachable.sum())} cells are reachable")
    try:
        caps = np.ones(n) if capacities is None else np.asarray(capacities, dtype=float)
    except (TypeError, ValueError):
        caps = np.zeros(0)
    if caps.shape != (n,) or not np.all((caps > 0) & np.isfinite(caps)):
        raise ValueError(f"capacities must be {n} positive finite numbers, got {capacities!r}")
    rng = np.random.default_rng(seed)
    walker = _Walker(cells, caps, reachable, rng, options, return_to_start, t_s, t_t)
    division_setup = _prepare_division(reachable, cells)
    best: tuple[float, list[ScoredWalk], np.ndarray, DarpResult] | None = None
    passes = 0
    targets_scale = caps.copy()
    correction: np.ndarray | None = None
    mega_share = float((to_fine(division_setup["divided"], reachable.shape) & reachable).sum()) / reachable.sum()
    use_growth = bool(options["growth"]) and n > 1 and mega_share < GROWTH_BELOW
    use_bisection = bool(options["bisection"]) and n > 1
    if darp_options is None and (use_growth or use_bisection):
        # DARP's division is one candidate of several: a shorter run (when DARP converges at
        # all it does so early; the rest is its fallback).
        darp_options = DarpOptions(max_iter=CANDIDATE_DARP_ITERATIONS)
    # With the growth division in play, DARP's re-runs are not worth their time.
    darp_runs = 1 if use_growth else int(options["rebalance"]) + 1
    for _ in range(darp_runs):
        passes += 1
        result = darp(
            division_setup["divided"],
            division_setup["seeds"],
            weights=division_setup["weights"],
            capacities=targets_scale,
            division=options["division"],
            rng=rng,
            options=darp_options,
            initial_correction=correction,
        )
        correction = result.correction
        if not result.converged:
            # Later passes only re-balance: a short DARP run, then its connected fallback.
            base = darp_options or DarpOptions()
            darp_options = replace(base, max_iter=min(base.max_iter, 40))
        labels = _territories(result.assignment, division_setup, reachable, cells)
        walks = walker.walks(labels)
        makespan = max(w.time for w in walks)
        if best is None or makespan < best[0] - 1e-9:
            best = (makespan, walks, labels, result)
        times = np.array([max(w.time, 1.0) for w in walks])
        if times.max() - times.min() <= t_t:
            break
        # Shrink slow robots' fair shares, grow fast ones' (a damped proportional step).
        targets_scale = targets_scale * (times.mean() / times) ** 0.7
    assert best is not None
    _, walks, labels, result = best
    # Candidate divisions (kind, territories, walks), each refined; the fastest is kept.
    candidates: list[tuple[str, np.ndarray, list[ScoredWalk]]] = [("darp", labels, walks)]
    if use_growth:
        # Few mega cells: also a division straight on the fine grid, load-balanced growth
        # from the starts.
        seeds = np.full(reachable.shape, -1, dtype=np.int64)
        for i, s in enumerate(cells):
            seeds[s] = i
        cost = np.where(to_fine(division_setup["divided"], reachable.shape), LOOP_CELL_COST, SMALL_CELL_COST)
        grown = grow(grow_balanced(seeds, reachable, cost), reachable)
        if territories_valid(grown, cells):
            grown[~reachable] = -1
            candidates.append(("growth", grown, walker.walks(grown)))
    if use_bisection:
        # Near-rectangular territories (long sweeps on open maps) by recursive bisection.
        cut = bisection_division(reachable, cells, caps)
        candidates.append(("bisection", cut, walker.walks(cut)))
    thorough = int(reachable.sum()) <= THOROUGH_CELLS
    if not thorough:
        # On large maps a candidate whose walks start far slower than the best one's is not
        # refined: the refinement rarely closes such a gap (a survey of the bundled and timing
        # maps: 0.07 % longer makespans on average for 28 % less refinement work; but on maze
        # and den312d maps it can, so small maps refine every candidate).
        fastest = min(max(w.time for w in walks) for _, _, walks in candidates)
        candidates = [c for c in candidates if max(w.time for w in c[2]) <= CANDIDATE_SLACK * fastest]
    if len(candidates) == 3:
        # With growth and bisection in play DARP's refined division is rarely the fastest
        # (a survey of the bundled maps: by 0.2 % on average), and refining it costs a third.
        candidates = candidates[1:]
    final: tuple[float, np.ndarray, list[ScoredWalk], int, str] | None = None
    for kind, labels, walks in candidates:
        labels, walks, moves_kept = walker.refine(labels, walks)
        makespan = max(w.time for w in walks)
        if final is None or makespan < final[0] - 1e-9:
            final = (makespan, labels, walks, moves_kept, kind)
    assert final is not None
    _, labels, walks, moves_kept, division_kind = final
    if options["portfolio"] and options["compensation"] == "uf":
        # Turn-aware shortcuts and turn-saving sub-walk reversals of the final walks.
        walks = [walker.improve(w) for w in walks]
        # Polish: the rest of the portfolio (tree walk, tie-break rotations, segment tour, ...)
        # for the slowest robot, then the new slowest, until the slowest has been polished.
        walks = walker.polish_slowest(labels, walks, _polish_kinds)
        second = options["second_round"]
        if thorough if second == "auto" else bool(second):
            labels, walks, moves_kept = walker.second_round(labels, walks, moves_kept)
        if options["cover"]:
            walks = walker.polish_slowest(labels, walks, lambda _t, _o: EXTRA_WALKS)
    robots = [
        RobotPlan(
            start=s,
            path=w.path,
            time=w.time,
            moves=w.moves,
            turns=w.turns,
            territory_cells=int((labels == i).sum()),
        )
        for i, (s, w) in enumerate(zip(cells, walks))
    ]
    paths = [r.path for r in robots]
    metrics = compute_metrics(paths, grid_map, t_s=t_s, t_t=t_t)
    lower = makespan_lower_bound(int(reachable.sum()), n, t_s)
    metrics["lower_bound"] = lower
    span = max(r.time for r in robots)
    metrics["optimality_gap"] = span / lower if lower > 0 else (1.0 if span == 0 else math.inf)
    turn_lower = turn_lower_bound(reachable, n, t_s, t_t)
    metrics["turn_lower_bound"] = turn_lower
    metrics["turn_gap"] = span / turn_lower if turn_lower > 0 else (1.0 if span == 0 else math.inf)
    planning_time = time.perf_counter() - began
    if certify:
        relaxed = relaxation_lower_bound(reachable, cells, t_s, t_t)
        metrics["relaxation_lower_bound"] = relaxed
        metrics["relaxation_gap"] = span / relaxed if relaxed > 0 else (1.0 if span == 0 else math.inf)
    shares = np.bincount(labels[labels >= 0], minlength=n)[:n]
    diagnostics = {
        "converged": result.converged,
        "iterations": result.iterations,
        "fallback": result.fallback,
        "fallback_used": bool(result.fallback),
        "shares": shares.tolist(),
        "darp_shares": result.shares.tolist(),
        "darp_targets": result.targets.tolist(),
        "max_share_discrepancy": result.max_discrepancy,
        "unreachable_cells": int(grid_map.n_free - int(reachable.sum())),
        "small_cells": int(division_setup["small"].sum()),
        "seedless_robots": [i for i, s in enumerate(division_setup["seeds"]) if s is None],
        "passes": passes,
        "valid_territories": territories_valid(labels, cells),
        "walks": [w.kind for w in walks],
        "refine_moves": moves_kept,
        "division_kind": division_kind,
    }
    return Plan(
        robots=robots,
        assignment=labels,
        small_cells=division_setup["small"],
        metrics=metrics,
        diagnostics=diagnostics,
        planning_time=planning_time,
        options={
            **{k: v for k, v in options.items() if k != WALK_CACHE},
            "seed": seed,
            "return_to_start": return_to_start,
            "t_s": t_s,
            "t_t": t_t,
        },
    )


def _prepare_division(reachable: np.ndarray, starts: list[Cell]) -> dict[str, Any]:
    """Steps 1-3: mega cells to divide, DARP seeds, reserved chains, cell weights."""
    from scipy import ndimage

    from coverage_envs.grid_map import FOUR_CONNECTED

    mega = MegaGrid.from_free(reachable)
    usable = mega.mega_free.copy()
    counts = np.zeros(mega.shape, dtype=np.int64)
    for r, c in starts:
        counts[r // 2, c // 2] += 1
    usable &= counts <= 1
    n = len(starts)
    seeds: list[Cell | None] = [None] * n
    for i, (r, c) in enumerate(starts):
        if usable[r // 2, c // 2]:
            seeds[i] = (r // 2, c // 2)
    fine_usable = to_fine(usable, reachable.shape) & reachable
    chains: list[list[Cell]] = [[] for _ in range(n)]
    reserved = np.full(reachable.shape, -1, dtype=np.int64)
    for i, s in enumerate(starts):
        reserved[s] = i
    taken = {s for s in seeds if s is not None}
    for i, s in enumerate(starts):
        if seeds[i] is not None:
            continue
        found = _walk_to_free_mega(reachable, fine_usable, reserved, taken, s, i)
        if found is not None:
            seed, chain = found
            seeds[i] = seed
            taken.add(seed)
            chains[i] = chain
            for cell in chain:
                reserved[cell] = i
    labels, _count = ndimage.label(usable, structure=FOUR_CONNECTED)
    seeded_ids = sorted({int(labels[s]) for s in seeds if s is not None})
    divided = np.isin(labels, seeded_ids) & usable if seeded_ids else np.zeros_like(usable)
    weights = np.where(divided, 4.0, 0.0)
    fine_divided = to_fine(divided, reachable.shape) & reachable
    rest = reachable & ~fine_divided
    if rest.any() and fine_divided.any():
        _, source = distance_to_set(reachable, fine_divided)
        attached = rest & (source >= 0)
        cost = np.where(fine_usable, LOOP_CELL_COST, SMALL_CELL_COST)[attached]
        src_r, src_c = np.divmod(source[attached], reachable.shape[1])
        np.add.at(weights, (src_r // 2, src_c // 2), cost)
    return {
        "divided": divided,
        "seeds": seeds,
        "chains": chains,
        "weights": weights,
        "small": mega.small_cells,
    }


def _walk_to_free_mega(
    reachable: np.ndarray,
    fine_usable: np.ndarray,
    reserved: np.ndarray,
    taken: set[Cell],
    start: Cell,
    robot: int,
) -> tuple[Cell, list[Cell]] | None:
    """Breadth-first through unreserved small cells to the nearest mega cell nobody seeds."""
    rows, cols = reachable.shape
    parent: dict[Cell, Cell | None] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        for dr, dc in NEIGHBOURS:
            nb = (cell[0] + dr, cell[1] + dc)
            if not (0 <= nb[0] < rows and 0 <= nb[1] < cols) or not reachable[nb] or nb in parent:
                continue
            if fine_usable[nb]:
                mega_cell = (nb[0] // 2, nb[1] // 2)
                if mega_cell in taken:
                    continue
                chain: list[Cell] = []
                node: Cell | None = cell
                while node is not None:
                    chain.append(node)
                    node = parent[node]
                return mega_cell, chain[::-1]
            if reserved[nb] >= 0 and reserved[nb] != robot:
                continue
            parent[nb] = cell
            queue.append(nb)
    return None


def _territories(
    mega_assignment: np.ndarray, setup: dict[str, Any], reachable: np.ndarray, starts: list[Cell]
) -> np.ndarray:
    """Step 5: fine territories, disjoint, connected, each containing its start."""
    labels = np.where(reachable, to_fine(mega_assignment, reachable.shape), -1).astype(np.int64)
    for i, chain in enumerate(setup["chains"]):
        for cell in chain:
            labels[cell] = i
    for i, s in enumerate(starts):
        labels[s] = i
    cost = np.where(to_fine(setup["divided"], reachable.shape), LOOP_CELL_COST, SMALL_CELL_COST)
    labels = grow_balanced(labels, reachable, cost)
    labels = grow(labels, reachable)
    if not territories_valid(labels, starts):
        labels = repair(labels, reachable, starts)
    labels[~reachable] = -1
    return labels


@dataclass
class _Walker:
    """What every walk of one plan depends on (the starts, capacities, reachable cells, the one
    random generator and the options), and the steps built from walks: 6, 8, 9 and 10."""

    cells: list[Cell]
    caps: np.ndarray
    reachable: np.ndarray
    rng: np.random.Generator
    options: dict[str, Any]
    return_to_start: bool
    t_s: float
    t_t: float

    def walk(self, territory: np.ndarray, robot: int, kinds: tuple[str, ...] | None = None) -> ScoredWalk:
        """Step 6: robot ``robot``'s walk inside ``territory`` (the fastest of ``kinds``, by
        default the base portfolio, if the portfolio is enabled)."""
        options, start = self.options, self.cells[robot]
        if options["portfolio"] and options["compensation"] == "uf":
            return best_walk(
                territory,
                start,
                self.rng,
                kinds=_base_kinds(territory, options) if kinds is None else kinds,
                tree=options["tree"],
                return_to_start=self.return_to_start,
                t_s=self.t_s,
                t_t=self.t_t,
                cache=options.get(WALK_CACHE),
            )
        walk = territory_walk(
            territory,
            start,
            self.rng,
            tree=options["tree"],
            compensation=options["compensation"],
            return_to_start=self.return_to_start,
            t_s=self.t_s,
            t_t=self.t_t,
        )
        path = shorten_returns(walk.path, territory) if options["compensation"] else walk.path
        timing = path_timing(path, self.t_s, self.t_t, robot=robot)
        kind = "stc-uf" if options["compensation"] else "stc"
        return ScoredWalk(path, timing.time, timing.moves, timing.turns, kind)

    def walks(self, labels: np.ndarray) -> list[ScoredWalk]:
        """Every robot's walk of its territory in ``labels``."""
        return [self.walk(labels == i, i) for i in range(len(self.cells))]

    def improve(self, walk: ScoredWalk) -> ScoredWalk:
        """:func:`planners.portfolio.improve_walk` with this plan's times."""
        return improve_walk(walk, return_to_start=self.return_to_start, t_s=self.t_s, t_t=self.t_t)

    def refine(self, labels: np.ndarray, walks: list[ScoredWalk]) -> tuple[np.ndarray, list[ScoredWalk], int]:
        """Step 8: cell-moving rebalancing, then the full base portfolio for the robots whose
        territory changed."""
        if int(self.options["refine"]) <= 0 or len(self.cells) < 2:
            return labels, walks, 0
        kinds = [w.kind for w in walks]
        before = labels.copy()

        def quick_walk(territory: np.ndarray, start: Cell, robot: int) -> ScoredWalk:
            # Candidate moves are judged by the robot's current kind of walk only (cheaper).
            return self.walk(territory, robot, kinds=(kinds[robot],))

        labels, walks, moves_kept = rebalance_territories(
            labels,
            self.cells,
            walks,
            quick_walk,
            budget=int(self.options["refine"]) * min(int(self.reachable.sum()), REFINE_CELLS_CAP),
            t_t=self.t_t,
            capacities=self.caps,
        )
        for i in range(len(self.cells)):
            if not np.array_equal(labels == i, before == i):
                full = self.walk(labels == i, i)
                if full.time < walks[i].time - 1e-9:
                    walks[i] = full
        return labels, walks, moves_kept

    def polish_slowest(
        self,
        labels: np.ndarray,
        walks: list[ScoredWalk],
        kinds_for: Callable[[np.ndarray, dict[str, Any]], tuple[str, ...]],
    ) -> list[ScoredWalk]:
        """Step 9: the slowest robot also tries the walks ``kinds_for(territory, options)``, then
        the new slowest, until the slowest robot has tried them. Only the makespan counts: it is
        the same as if every robot had tried them (a robot left alone is no slower than the last
        one tried), at a fraction of the cost."""
        walks = list(walks)
        tried: set[int] = set()
        while True:
            slowest = max(range(len(walks)), key=lambda i: (walks[i].time, -i))
            if slowest in tried:
                return walks
            tried.add(slowest)
            territory = labels == slowest
            if int(territory.sum()) > POLISH_CELLS:
                continue
            walk = self.improve(self.walk(territory, slowest, kinds=kinds_for(territory, self.options)))
            if walk.time < walks[slowest].time - 1e-9:
                walks[slowest] = walk

    def second_round(
        self, labels: np.ndarray, walks: list[ScoredWalk], moves_kept: int
    ) -> tuple[np.ndarray, list[ScoredWalk], int]:
        """Step 10: every robot tries the polish walks, the refinement runs again with them (so
        it moves cells by the times the final walks really take), and the slowest robots are
        polished again; kept only when the makespan drops."""
        span = max(w.time for w in walks)
        tried = []
        for i in range(len(self.cells)):
            territory = labels == i
            walk = self.improve(self.walk(territory, i, kinds=_polish_kinds(territory, self.options)))
            tried.append(walk if walk.time < walks[i].time - 1e-9 else walks[i])
        new_labels, new_walks, moved = self.refine(labels, tried)
        new_walks = [w if w is tried[i] else self.improve(w) for i, w in enumerate(new_walks)]
        new_walks = self.polish_slowest(new_labels, new_walks, _polish_kinds)
        if max(w.time for w in new_walks) < span - 1e-9:
            return new_labels, new_walks, moves_kept + moved
        return labels, walks, moves_kept


def _polish_kinds(territory: np.ndarray, options: dict[str, Any]) -> tuple[str, ...]:
    """The walks of the final polish: every one of :data:`planners.portfolio.POLISH_WALKS` not in
    the base portfolio."""
    tried = _base_kinds(territory, options)
    return tuple(k for k in POLISH_WALKS if k not in tried)


def _base_kinds(territory: np.ndarray, options: dict[str, Any]) -> tuple[str, ...]:
    """The walks tried while divisions are compared and refined: :data:`BASE_WALKS`, without the
    STC walk on territories of few mega cells, with the corridor tour on territories made
    largely of one-cell corridors."""
    kinds: tuple[str, ...] = BASE_WALKS
    mega_share = 4.0 * float(np.count_nonzero(full_mega_cells(territory))) / max(int(np.count_nonzero(territory)), 1)
    if mega_share < STC_BASE_SHARE:
        kinds = tuple(k for k in kinds if k != "stc-uf")
    share = corridor_share(territory, CORRIDOR_MIN_LENGTH if options["fast"] else 1)
    return kinds + (("corridor",) if share >= CORRIDOR_BASE_SHARE else ())
