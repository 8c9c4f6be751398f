"""The multi-robot coverage planner as named stages: :func:`plan`.

Huang, Li and Zhao, "A Multi-robot Coverage Path Planning Algorithm Based on Improved DARP
Algorithm" (Sections 2-3), on top of DARP (Kapoutsis, Chatzichristofis, Kosmatopoulos, J.
Intell. Robot. Syst. 86, 2017) and STC (Gabriely and Rimon, AMAI 31, 2001). The stages, in the
order :func:`plan` (and :func:`run_stages`, on a validated problem) runs them (``docs/planner.md`` walks through them):

1. :func:`reachable_space`: validate the starts; only free cells connected to some start are
   planned.
2. :func:`planners.paper.territories.prepare_division` (the paper's steps 1-3): the mega cells
   DARP divides, its seeds and its cell weights.
3. :func:`darp_division`: DARP (:func:`planners.paper.darp.darp`), the fine territories
   (:func:`planners.paper.territories.territories`) and a walk of each
   (:meth:`WalkContext.walk`: STC cycles plus UF spikes, or with ``portfolio`` the fastest of
   :mod:`planners.walks`). With ``rebalance`` the fair shares are rescaled by each robot's
   walk time and DARP runs again (warm-started); the fastest division is kept.
4. :func:`candidate_divisions`: with ``growth`` (maps with few free mega cells) and
   ``bisection``, other divisions next to DARP's (:mod:`planners.division`); on large maps the
   ones that start far slower than the best are dropped.
5. :func:`refine_divisions`: in each candidate, chunks of the slowest robots' territories move to faster
   neighbours while that lowers the pair's time (:mod:`planners.division.rebalance`); the
   candidate with the lowest makespan is kept.
6. :func:`polish` (with ``portfolio``): turn-aware shortcuts and reversals of every walk
   (:func:`planners.walks.portfolio.improve_walk`), then the rest of the portfolio for the
   slowest robot (:meth:`WalkContext.polish_slowest`); the *second round*
   (:meth:`WalkContext.second_round`) and, with ``cover``, the cover tour. Then, with
   ``local_search``, :func:`improve_across_robots`: the critical robot hands blocks of its
   territory to touching robots while that lowers its time (:mod:`planners.division.local_search`).
7. :func:`score`: paths, metrics, lower bounds and diagnostics of the :class:`~planners.result.Plan`.

Territories stay disjoint, 4-connected and hold their robot's start through every stage, and
every walk stays inside its territory, so robots never share a cell and run collision-free.
A robot whose territory is just its start (boxed in by other robots' starts) gets the path
``[start]`` and time 0.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Any

import numpy as np

from coverage_envs.grid_map import Cell, GridMap
from coverage_envs.lower_bounds import relaxation_lower_bound, turn_lower_bound
from coverage_envs.metrics import T_STRAIGHT, T_TURN, compute_metrics, makespan_lower_bound, path_timing
from planners.division.bisection import bisection_division
from planners.division.chain_moves import chain_rebalance
from planners.division.growth import growth_division
from planners.division.local_search import local_search
from planners.division.rebalance import rebalance_territories
from planners.options import DEFAULT_METHOD, PRESETS, PlannerOptions, options_from_keywords
from planners.paper.darp import DarpOptions, DarpResult, darp
from planners.paper.mega_grid import to_fine
from planners.paper.regions import territories_valid
from planners.paper.territories import DivisionSetup, prepare_division, territories
from planners.paper.uf_compensation import territory_walk
from planners.remaining import LEFT_KINDS, Remaining, timed_walk, until_last_must
from planners.result import Plan, RobotPlan
from planners.walks.portfolio import (
    EXTRA_WALKS,
    ScoredWalk,
    WalkSettings,
    base_kinds,
    best_walk,
    improve_walk,
    polish_kinds,
)
from planners.walks.shortcuts import shorten_returns
from planners.walks.territory_pool import (
    count_walks,
    improve_walks,
    plan_pool,
    walk_in_turn,
    walk_territories,
    walk_territories_within,
)
from planners.warm_up import WARM_UP_STARTS, warm_up_kernels, warm_up_map

#: Stage-by-stage progress (INFO): the ``plan`` CLI shows it on stderr for large maps.
logger = logging.getLogger("planners")

__all__ = ["DEFAULT_METHOD", "PRESETS", "Plan", "RobotPlan", "plan"]

#: Refinement budgets stop growing with the map beyond this many cells (planning-time target)...
REFINE_CELLS_CAP = 12_000
#: ... unless the robots' territories are so large that this share of one (its mean size)
#: exceeds the cap: the budget then grows with the territories, so that the refinement can try
#: about as many moves on maps of any size (at 1,024 x 1,024 with 16 robots the cap allowed
#: about one; at 512 x 512 about six, as now at every size).
REFINE_TERRITORY_SHARE = 0.8
#: Territories from this size report each walk the refinement judges them by (progress lines).
PROGRESS_CELLS = 50_000
#: Territories up to this size get the whole portfolio in the final polish.
POLISH_CELLS = 4_000
#: DARP's iteration cap when other candidate divisions are tried too (and ``darp_options`` is
#: not given): when DARP converges at all it does so early; the rest is its fallback.
CANDIDATE_DARP_ITERATIONS = 100
#: From this many robots on, DARP's iteration cap among other candidates is
#: :data:`DARP_ROBOT_ITERATIONS` / robots (:func:`candidate_darp_iterations`): with many robots
#: every iteration costs as many distance maps, DARP does not converge and its fallback is as
#: unbalanced after 20 iterations as after 100 (256 x 256, 128 robots: the largest territory
#: 1.83 x the mean after 20, 1.90 x after 100, in a sixth of the time).
MANY_ROBOTS = 64
#: Robots x iterations of one DARP run among other candidates with :data:`MANY_ROBOTS` robots and more.
DARP_ROBOT_ITERATIONS = 2_560
#: DARP's iteration cap in the re-runs after a run that did not converge (they only re-balance).
RERUN_DARP_ITERATIONS = 40
#: Maps of up to this many reachable cells get the thorough search: every candidate division is
#: refined, and the second round runs; larger maps stay within the planning-time target.
THOROUGH_CELLS = 2_500
#: On larger maps, candidate divisions whose initial makespan exceeds the best one's by this
#: factor are not refined.
CANDIDATE_SLACK = 1.15
#: The fine-grid growth division is tried when DARP divides less than this share of the cells.
GROWTH_BELOW = 0.5
#: On maps of this many reachable cells and more (beyond the thorough search), DARP's re-runs
#: are skipped when its first division's walks are already over :func:`rerun_slack` times
#: slower than the bisection division's (the re-runs only re-balance it by a damped step, and
#: such a candidate is not refined): the bisection division is walked after DARP's first pass,
#: from a copy of the random generator's state, and kept only then.
RERUN_CHECK_CELLS = 20_000
#: Large problems (this many reachable cells and more, or :data:`MANY_ROBOTS` robots and more,
#: beyond the thorough search) refine only the fastest candidate division, and DARP's re-runs
#: are skipped as soon as its first division is slower than the bisection division
#: (:func:`rerun_slack`): in every measured plan of 512 x 512 to 2048 x 2048 maps with 16
#: robots and of 256 x 256 with 128 robots the bisection division was kept, and each further
#: candidate's refinement costs as much as the kept one's.
LARGE_CELLS = 200_000
#: The local search across robots (``local_search``) walks at most this many times the
#: refinement's budget per unit (:func:`refine_cells`).
LOCAL_SEARCH_BUDGET = 6
#: Times closer than this count as equal (the earlier candidate wins).
EPS = 1e-9


@dataclass(frozen=True)
class Problem:
    """The validated input of one plan (stage 1); with ``remaining`` (a coverage in progress,
    :func:`planners.replan`) the division balances the must-cover cells and every walk covers
    only them (:meth:`planners.remaining.Remaining.finish`)."""

    grid_map: GridMap
    cells: list[Cell]
    reachable: np.ndarray
    caps: np.ndarray
    remaining: Remaining | None = None

    @property
    def n(self) -> int:
        return len(self.cells)

    @property
    def thorough(self) -> bool:
        """Whether the map is small enough for the thorough search (:data:`THOROUGH_CELLS`)."""
        return int(self.reachable.sum()) <= THOROUGH_CELLS


@dataclass(frozen=True)
class Candidate:
    """One division of the reachable cells with a walk per robot."""

    kind: str
    labels: np.ndarray
    walks: list[ScoredWalk]

    @property
    def makespan(self) -> float:
        return max(w.time for w in self.walks)


@dataclass(frozen=True)
class DarpStage:
    """Stage 3's outcome: DARP's best division, its last run and the number of runs; on large
    maps perhaps the bisection candidate too, when it stopped DARP's re-runs
    (:data:`RERUN_CHECK_CELLS`)."""

    candidate: Candidate | None
    result: DarpResult
    passes: int
    bisection: Candidate | None = None
    bisection_cut: np.ndarray | None = None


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
    chains: bool | None = None,
    local_search: bool | None = None,
    darp_options: DarpOptions | None = None,
    certify: bool = False,
) -> Plan:
    """Plan collision-free coverage paths for robots starting at ``starts``.

    Args:
        grid_map: The map.
        starts: One ``(row, col)`` start per robot.
        method: Preset name (:data:`PRESETS`: ``"darp-stc"``, ``"astar-darp-uf-stc"``,
            ``"expert"``, ``"expert-fast"``); its values fill the options not given explicitly.
            Default ``"expert"``.
        division, tree, compensation, seed, return_to_start, t_s, t_t, rebalance, portfolio,
            refine, growth, cover, fast, bisection, second_round, chains, local_search: One field each of
            :class:`planners.options.PlannerOptions`, which documents its effect;
            ``None`` (``"default"`` for ``compensation``) takes the preset's value.
        capacities: Relative share of each robot (defaults to equal).
        darp_options: DARP loop tuning (default :class:`planners.paper.darp.DarpOptions`, with
            at most :func:`candidate_darp_iterations` iterations when other candidate divisions
            are tried too).
        certify: Also solve the linear relaxation of the coverage problem
            (:func:`coverage_envs.lower_bounds.relaxation_lower_bound`, not counted in
            ``planning_time``) and report its bound as ``metrics["relaxation_lower_bound"]``
            and ``metrics["relaxation_gap"]``: no plan of these robots can have a makespan
            below it, so the gap is certified.

    Returns:
        A :class:`Plan` (:attr:`Plan.diagnostics` lists the division's details).

    Raises:
        ValueError: for bad starts (off the map, on an obstacle, duplicated), a map without
            free cells, more robots than reachable cells, or unknown option values.
    """
    began = time.perf_counter()
    given = {"division": division, "tree": tree, "rebalance": rebalance, "portfolio": portfolio, "refine": refine}
    given.update(growth=growth, cover=cover, fast=fast, bisection=bisection, second_round=second_round, chains=chains)
    given.update(local_search=local_search)
    options = options_from_keywords(
        method, compensation=compensation, seed=seed, return_to_start=return_to_start, t_s=t_s, t_t=t_t, given=given
    )
    problem = reachable_space(grid_map, starts, capacities)
    began += compile_kernels()  # a first use's one-time compile is not planning
    return run_stages(problem, options, darp_options=darp_options, certify=certify, began=began)


def compile_kernels() -> float:
    """Compile the planner's kernels now (or load them from numba's cache), once per process, by a
    plan of :func:`planners.warm_up.warm_up_map`; the seconds it took (0 after the first call or
    without the kernels). :func:`plan` and :func:`planners.replan` call it and take its time off
    their clock; call it yourself to pay the one-time cost where you choose."""
    return warm_up_kernels(lambda: plan(warm_up_map(), WARM_UP_STARTS, method="expert"))


def run_stages(
    problem: Problem,
    options: PlannerOptions,
    *,
    darp_options: DarpOptions | None = None,
    certify: bool = False,
    began: float | None = None,
) -> Plan:
    """Stages 2-7 on a validated :class:`Problem` (stage 1's outcome) with resolved ``options``
    (:func:`plan` documents ``darp_options`` and ``certify``; ``began``: when planning began)."""
    began = time.perf_counter() if began is None else began
    if not isinstance(certify, (bool, np.bool_)):
        raise ValueError(f"certify must be True or False, got {certify!r}")
    if darp_options is not None and not isinstance(darp_options, DarpOptions):
        raise ValueError(f"darp_options must be a planners.DarpOptions (or None), got {type(darp_options).__name__}")
    context = WalkContext(problem, np.random.default_rng(options.seed), options, began=began)
    reachable = int(np.count_nonzero(problem.reachable))
    context.progress("%d reachable cells, %d robots, %s", reachable, problem.n, options.method)
    # On large maps one pool of walk workers serves every stage (they load the kernels meanwhile).
    with plan_pool(reachable if context.pools_walks else 0, context.walk_settings):
        return _divide_walk_and_score(context, darp_options, certify=bool(certify), began=began)


def _divide_walk_and_score(
    context: WalkContext, darp_options: DarpOptions | None, *, certify: bool, began: float
) -> Plan:
    """:func:`run_stages` from the division's set-up on."""
    problem = context.problem
    weight = None if problem.remaining is None else problem.remaining.cell_weight(problem.reachable)
    setup = prepare_division(problem.reachable, problem.cells, weight)
    context.progress("division set up: %d mega cells", int(np.count_nonzero(setup.divided)))
    stage = darp_division(context, setup, darp_options)
    context.progress("DARP division done")
    candidates = candidate_divisions(context, setup, stage)
    context.progress("%d candidate division(s) walked", len(candidates))
    chosen, moves_kept = refine_divisions(context, candidates)
    context.progress("refinement done: makespan %.0f (%s, %d moves)", chosen.makespan, chosen.kind, moves_kept)
    chosen, moves_kept = polish(context, chosen, moves_kept)
    context.progress("polish done: makespan %.0f", chosen.makespan)
    chosen, searched = improve_across_robots(context, chosen)
    context.progress("local search done: makespan %.0f (%d moves); scoring", chosen.makespan, len(searched))
    return score(context, setup, stage, chosen, moves_kept, began=began, certify=certify, searched=searched)


def reachable_space(grid_map: GridMap, starts: Sequence[Sequence[int]], capacities: Sequence[float] | None) -> Problem:
    """Stage 1: validate the map, the starts and the capacities; the cells reachable from the starts."""
    if not isinstance(grid_map, GridMap):
        raise TypeError(
            f"grid_map must be a GridMap (GridMap(obstacles) for an array, coverage_envs.load_map for "
            f"a name or a path), got {type(grid_map).__name__}"
        )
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
    return Problem(grid_map, cells, reachable, caps)


def _tries_growth(context: WalkContext, setup: DivisionSetup) -> bool:
    """Whether the growth division is a candidate: asked for, and DARP divides little of the map."""
    reachable = context.problem.reachable
    mega_share = float((to_fine(setup.divided, reachable.shape) & reachable).sum()) / reachable.sum()
    return bool(context.options.growth) and context.problem.n > 1 and mega_share < GROWTH_BELOW


def _tries_bisection(context: WalkContext) -> bool:
    """Whether the bisection division is a candidate."""
    return bool(context.options.bisection) and context.problem.n > 1


def darp_division(context: WalkContext, setup: DivisionSetup, darp_options: DarpOptions | None) -> DarpStage:
    """Stage 3: DARP's division and walks, re-run ``rebalance`` times by the walk times; the fastest kept."""
    problem, options = context.problem, context.options
    use_growth = _tries_growth(context, setup)
    if darp_options is None and (use_growth or _tries_bisection(context)):
        # DARP's division is one candidate of several: a shorter run.
        darp_options = DarpOptions(max_iter=candidate_darp_iterations(problem.n))
    # With the growth division in play, DARP's re-runs are not worth their time.
    runs = 1 if use_growth else int(options.rebalance) + 1
    best: tuple[Candidate, DarpResult] | None = None
    passes = 0
    targets_scale = problem.caps.copy()
    correction: np.ndarray | None = None
    cut: np.ndarray | None = None  # the bisection division, when it was made for the check
    for _ in range(runs):
        passes += 1
        result = darp(
            setup.divided,
            setup.seeds,
            weights=setup.weights,
            capacities=targets_scale,
            division=options.division,
            rng=context.rng,
            options=darp_options,
            initial_correction=correction,
            progress=context.progress,
        )
        correction = result.correction
        if not result.converged:
            # Later passes only re-balance: a short DARP run, then its connected fallback.
            base = darp_options or DarpOptions()
            darp_options = replace(base, max_iter=min(base.max_iter, RERUN_DARP_ITERATIONS))
        context.progress("DARP pass %d: %d iterations%s", passes, result.iterations, _fallback_note(result))
        labels = territories(result.assignment, setup, problem.reachable, problem.cells)
        context.progress("DARP pass %d: fine territories made; walking", passes)
        check = passes == 1 and runs > 1 and _checks_rerun(context)
        if check and context.pools_walks:
            # The bisection division first, then DARP's walks until one is hopelessly slow.
            bisected, cut, walks = _darp_walks_unless_hopeless(context, setup, labels)
            if walks is None:
                return DarpStage(None, result, passes, bisection=bisected, bisection_cut=cut)
            check = False
        else:
            walks = context.walks(labels)
        candidate = Candidate("darp", labels, walks)
        context.progress("DARP pass %d walked: makespan %.0f", passes, candidate.makespan)
        if best is None or candidate.makespan < best[0].makespan - EPS:
            best = (candidate, result)
        times = np.array([max(w.time, 1.0) for w in candidate.walks])
        if times.max() - times.min() <= options.t_t:
            break
        if check:
            rival, cut = _hopeless_darp(context, setup, candidate)
            if rival is not None:
                return DarpStage(candidate, result, passes, bisection=rival, bisection_cut=cut)
        # Shrink slow robots' fair shares, grow fast ones' (a damped proportional step).
        targets_scale = targets_scale * (times.mean() / times) ** 0.7
    assert best is not None
    return DarpStage(candidate=best[0], result=best[1], passes=passes, bisection_cut=cut)


def candidate_darp_iterations(robots: int) -> int:
    """DARP's iteration cap when other candidate divisions are tried too:
    :data:`CANDIDATE_DARP_ITERATIONS`, with :data:`MANY_ROBOTS` robots and more
    :data:`DARP_ROBOT_ITERATIONS` / robots."""
    if robots < MANY_ROBOTS:
        return CANDIDATE_DARP_ITERATIONS
    return max(1, min(CANDIDATE_DARP_ITERATIONS, DARP_ROBOT_ITERATIONS // robots))


def _checks_rerun(context: WalkContext) -> bool:
    """Whether DARP's re-runs wait for the bisection candidate (:data:`RERUN_CHECK_CELLS`)."""
    problem = context.problem
    large = int(np.count_nonzero(problem.reachable)) >= RERUN_CHECK_CELLS
    return large and not problem.thorough and _tries_bisection(context)


def is_large(problem: Problem) -> bool:
    """Whether ``problem`` is large (:data:`LARGE_CELLS`, :data:`MANY_ROBOTS`)."""
    cells = int(np.count_nonzero(problem.reachable))
    return not problem.thorough and (cells >= LARGE_CELLS or problem.n >= MANY_ROBOTS)


def rerun_slack(problem: Problem) -> float:
    """How many times slower than the bisection division DARP's first division may be for its
    re-runs to go ahead: :data:`CANDIDATE_SLACK`, 1 on large problems (:func:`is_large`)."""
    return 1.0 if is_large(problem) else CANDIDATE_SLACK


def _hopeless_darp(context: WalkContext, setup: DivisionSetup, first: Candidate) -> tuple[Candidate | None, np.ndarray]:
    """``(bisection candidate, its division)`` when DARP's first division ``first`` starts over
    :func:`rerun_slack` times slower than it (DARP's re-runs are then skipped); else
    ``(None, the division)``, with the random generator back where it was (the plan goes on as
    without the check; the deterministic walks stay cached)."""
    state = context.rng.bit_generator.state
    rival = _bisection_candidate(context, setup)
    slack = rerun_slack(context.problem)
    if first.makespan > slack * rival.makespan:
        context.progress("DARP's re-runs skipped: its first division is over %.2f x slower", slack)
        return rival, rival.labels
    context.rng.bit_generator.state = state
    return None, rival.labels


def _darp_walks_unless_hopeless(
    context: WalkContext, setup: DivisionSetup, labels: np.ndarray
) -> tuple[Candidate, np.ndarray, list[ScoredWalk] | None]:
    """:func:`_hopeless_darp` without walking all of a hopeless DARP division ``labels``:
    ``(bisection candidate, its division, DARP's walks)``, the walks ``None`` (given up) when one
    of them is over :func:`rerun_slack` times slower than the bisection candidate's
    makespan. The bisection division is walked first, from the random generator's state after
    DARP's walks (counted ahead), so either way the plan is the one :func:`_hopeless_darp` makes."""
    problem, rng, settings = context.problem, context.rng, context.walk_settings
    state, fast = rng.bit_generator.state, context.options.fast
    counted = count_walks(labels, problem.cells, rng, settings, fast=fast)
    if counted.end is not None:
        rng.bit_generator.state = counted.end
    rival = _bisection_candidate(context, setup)
    rival_end = rng.bit_generator.state
    rng.bit_generator.state = state
    slack = rerun_slack(problem)
    walks = walk_territories_within(
        labels,
        problem.cells,
        rng,
        settings,
        context.cache,
        limit=slack * rival.makespan,
        fast=fast,
        progress=context.progress,
        counted=counted,
    )
    if walks is None:
        context.progress("DARP's re-runs skipped: its first division is over %.2f x slower", slack)
        rng.bit_generator.state = rival_end
    return rival, rival.labels, walks


def _bisection_candidate(context: WalkContext, setup: DivisionSetup, cut: np.ndarray | None = None) -> Candidate:
    """The bisection division (:func:`planners.division.bisection.bisection_division`, unless
    ``cut`` is it already) and its walks."""
    problem = context.problem
    if cut is None:
        cost = None if problem.remaining is None else setup.cell_cost(problem.reachable.shape)
        cut = bisection_division(problem.reachable, problem.cells, problem.caps, cost)
    context.progress("bisection division: walking")
    candidate = Candidate("bisection", cut, context.walks(cut))
    context.progress("bisection division walked: makespan %.0f", candidate.makespan)
    return candidate


def _fallback_note(result: DarpResult) -> str:
    """`` (fallback: kinds)`` when DARP's loop did not converge, else nothing."""
    return f" (fallback: {', '.join(result.fallback)})" if result.fallback else ""


def candidate_divisions(context: WalkContext, setup: DivisionSetup, stage: DarpStage) -> list[Candidate]:
    """Stage 4: DARP's division (of ``stage``), the growth and bisection divisions; those worth refining."""
    problem = context.problem
    candidates = [] if stage.candidate is None else [stage.candidate]
    if _tries_growth(context, setup):
        grown = growth_division(problem.reachable, problem.cells, setup.cell_cost(problem.reachable.shape))
        if grown is not None:
            context.progress("growth division: walking")
            candidates.append(Candidate("growth", grown, context.walks(grown)))
            context.progress("growth division walked: makespan %.0f", candidates[-1].makespan)
    if _tries_bisection(context):
        candidates.append(stage.bisection or _bisection_candidate(context, setup, stage.bisection_cut))
    if not problem.thorough:
        # On large maps a candidate whose walks start far slower than the best one's is not
        # refined: the refinement rarely closes such a gap (docs/planner.md), so small maps
        # refine every candidate.
        fastest = min(c.makespan for c in candidates)
        candidates = [c for c in candidates if c.makespan <= CANDIDATE_SLACK * fastest]
    if is_large(problem):  # only the fastest (the first of equals)
        candidates = [min(candidates, key=lambda c: c.makespan)]
    if len(candidates) == 3:
        # With growth and bisection in play DARP's refined division is rarely the fastest
        # (docs/planner.md), and refining it costs a third.
        candidates = candidates[1:]
    return candidates


def refine_divisions(context: WalkContext, candidates: list[Candidate]) -> tuple[Candidate, int]:
    """Stage 5: every candidate refined (:meth:`WalkContext.refine`); the fastest and its moves."""
    final: tuple[Candidate, int] | None = None
    for candidate in candidates:
        labels, walks, moves = context.refine(candidate.labels, candidate.walks)
        refined = Candidate(candidate.kind, labels, walks)
        if final is None or refined.makespan < final[0].makespan - EPS:
            final = (refined, moves)
    assert final is not None
    return final


def polish(context: WalkContext, chosen: Candidate, moves_kept: int) -> tuple[Candidate, int]:
    """Stage 6 (with the portfolio): shortcuts, the slowest robots' polish, the second round, the cover tour."""
    options = context.options
    if not options.polishes:
        return chosen, moves_kept
    labels = chosen.labels
    if context.problem.remaining is None:
        walks = improve_walks(chosen.walks, context.walk_settings, context.progress)
    else:
        walks = [context.improve(w, i) for i, w in enumerate(chosen.walks)]
    walks = context.polish_slowest(labels, walks, polish_kinds)
    second = options.second_round
    if context.problem.thorough if second == "auto" else bool(second):
        labels, walks, moves_kept = context.second_round(labels, walks, moves_kept)
    if options.cover:
        walks = context.polish_slowest(labels, walks, lambda _t, _f: EXTRA_WALKS)
    return Candidate(chosen.kind, labels, walks), moves_kept


def improve_across_robots(context: WalkContext, chosen: Candidate) -> tuple[Candidate, list[str]]:
    """Stage 6b (with ``local_search`` and the portfolio, equal capacities, not on large problems,
    :func:`is_large`):
    the critical robot hands blocks of its territory to touching robots while that lowers its
    time (:func:`planners.division.local_search.local_search`, at most
    :data:`LOCAL_SEARCH_BUDGET` x :func:`refine_cells` cells walked), then the slowest robots'
    polish again; the plan and the kinds of block moved."""
    problem, options = context.problem, context.options
    equal = bool(np.all(problem.caps == problem.caps[0]))  # it lowers the plain makespan
    if not (options.local_search and options.polishes and equal) or problem.n < 2 or is_large(problem):
        return chosen, []
    fast = options.fast

    def walk_fn(territory: np.ndarray, start: Cell, robot: int, kinds: tuple[str, ...]) -> ScoredWalk:
        # A move is judged by the two robots' current kinds of walk (the cover tour, an integer
        # program, stands aside for the base portfolio), turn-aware shortcuts and reversals after.
        tried = tuple(k for k in dict.fromkeys(kinds) if k not in EXTRA_WALKS) or base_kinds(territory, fast)
        return context.improve(context.walk(territory, robot, kinds=tried), robot)

    budget = int(LOCAL_SEARCH_BUDGET * refine_cells(int(problem.reachable.sum()), problem.n))
    labels, walks, moved = local_search(chosen.labels, problem.cells, list(chosen.walks), walk_fn, budget=budget)
    if not moved:
        return chosen, []
    walks = context.polish_slowest(labels, walks, polish_kinds)
    return Candidate(chosen.kind, labels, walks), moved


def _gap(span: float, bound: float) -> float:
    """``span / bound``; 1 for an empty plan against a zero bound, else infinite against zero."""
    return span / bound if bound > 0 else (1.0 if span == 0 else math.inf)


def time_step(t_s: float, t_t: float) -> float:
    """The largest ``g`` that divides ``t_s`` and ``t_t - t_s`` exactly when both are multiples
    of ``1 / 1024`` (so every robot's time, ``moves * t_s + turns * (t_t - t_s)``, is a multiple
    of ``g``, summed without round-off); 0 otherwise."""
    steps = [Fraction(t_s), Fraction(t_t - t_s)]
    if any(1024 % f.denominator for f in steps):
        return 0.0
    numerators = [int(f * 1024) for f in steps]
    return math.gcd(*numerators) / 1024


def on_time_steps(bound: float, t_s: float, t_t: float) -> float:
    """``bound`` rounded up to the next multiple of :func:`time_step` (``bound`` itself without
    one): a makespan is a multiple of it, so one at least ``bound`` is at least the rounded value."""
    step = time_step(t_s, t_t)
    return math.ceil(bound / step - 1e-9) * step if step > 0 else bound


def score(
    context: WalkContext,
    setup: DivisionSetup,
    stage: DarpStage,
    chosen: Candidate,
    moves_kept: int,
    *,
    began: float,
    certify: bool,
    searched: Sequence[str] = (),
) -> Plan:
    """Stage 7: the :class:`Plan`: robot paths, metrics with lower bounds and gaps, diagnostics."""
    problem, options = context.problem, context.options
    labels, walks, n, reachable = chosen.labels, chosen.walks, problem.n, problem.reachable
    robots = [
        RobotPlan(
            start=s,
            path=w.path,
            time=w.time,
            moves=w.moves,
            turns=w.turns,
            territory_cells=int((labels == i).sum()),
        )
        for i, (s, w) in enumerate(zip(problem.cells, walks))
    ]
    metrics = compute_metrics([r.path for r in robots], problem.grid_map, t_s=options.t_s, t_t=options.t_t)
    span = max(r.time for r in robots)
    if problem.remaining is None:
        lower = makespan_lower_bound(int(reachable.sum()), n, options.t_s)
        turn_lower = turn_lower_bound(reachable, n, options.t_s, options.t_t)
    else:  # one move per must-cover cell
        lower = turn_lower = makespan_lower_bound(int(problem.remaining.must.sum()) + n, n, options.t_s)
    metrics.update(lower_bound=lower, optimality_gap=_gap(span, lower))
    metrics.update(turn_lower_bound=turn_lower, turn_gap=_gap(span, turn_lower))
    planning_time = time.perf_counter() - began
    if certify:
        relaxed = relaxation_lower_bound(reachable, problem.cells, options.t_s, options.t_t)
        relaxed = max(relaxed, on_time_steps(relaxed, options.t_s, options.t_t))
        metrics.update(relaxation_lower_bound=relaxed, relaxation_gap=_gap(span, relaxed))
    diagnostics = _diagnostics(problem, setup, stage, chosen, moves_kept)
    diagnostics["local_search_moves"] = list(searched)
    return Plan(
        robots=robots,
        assignment=labels,
        small_cells=setup.small,
        metrics=metrics,
        diagnostics=diagnostics,
        planning_time=planning_time,
        options=options.as_dict(),
    )


def _diagnostics(
    problem: Problem, setup: DivisionSetup, stage: DarpStage, chosen: Candidate, moves_kept: int
) -> dict[str, Any]:
    """:attr:`Plan.diagnostics` of the division ``chosen``."""
    result, labels, n = stage.result, chosen.labels, problem.n
    return {
        "converged": result.converged,
        "iterations": result.iterations,
        "fallback": result.fallback,
        "fallback_used": bool(result.fallback),
        "shares": np.bincount(labels[labels >= 0], minlength=n)[:n].tolist(),
        "darp_shares": result.shares.tolist(),
        "darp_targets": result.targets.tolist(),
        "max_share_discrepancy": result.max_discrepancy,
        "unreachable_cells": int(problem.grid_map.n_free - int(problem.reachable.sum())),
        "small_cells": int(setup.small.sum()),
        "seedless_robots": [i for i, s in enumerate(setup.seeds) if s is None],
        "passes": stage.passes,
        "valid_territories": territories_valid(labels, problem.cells),
        "walks": [w.kind for w in chosen.walks],
        "refine_moves": moves_kept,
        "division_kind": chosen.kind,
    }


def refine_cells(cells: int, robots: int) -> int:
    """The refinement's budget per unit of ``refine`` on a map of ``cells`` reachable cells: the
    cells, at most :data:`REFINE_CELLS_CAP`, or :data:`REFINE_TERRITORY_SHARE` of the mean
    territory when that is more."""
    return max(min(cells, REFINE_CELLS_CAP), math.ceil(REFINE_TERRITORY_SHARE * cells / max(robots, 1)))


@dataclass
class WalkContext:
    """What every walk of one plan depends on (the problem, the one random generator, the
    options and the cache of deterministic walks), and the stages built from walks."""

    problem: Problem
    rng: np.random.Generator
    options: PlannerOptions
    cache: dict[tuple[object, ...], tuple[list[Cell], float, int, int]] = field(default_factory=dict)
    #: When planning began (:func:`time.perf_counter`), for the progress lines.
    began: float = field(default_factory=time.perf_counter)

    def progress(self, what: str, *args: Any) -> None:
        """One INFO line of :data:`logger`: the seconds since planning began and the stage reached
        (``what % args``, formatted only when someone listens: not by default)."""
        logger.info("plan %.1f s: " + what, time.perf_counter() - self.began, *args)

    def walk(self, territory: np.ndarray, robot: int, kinds: tuple[str, ...] | None = None) -> ScoredWalk:
        """Robot ``robot``'s walk inside ``territory``: with the portfolio the fastest of ``kinds``
        (default :func:`planners.walks.portfolio.base_kinds`), else the STC (+ UF) walk."""
        if self.problem.remaining is None:
            return self._raw_walk(territory, robot, kinds)
        # A coverage in progress: each kind of walk finished, the fastest kept.
        if not self.options.polishes:
            return self._finish(self._raw_walk(territory, robot, None), robot, territory)
        tried = kinds or base_kinds(territory, self.options.fast)
        finished = [
            self._finish(self._raw_walk(territory, robot, (k,)), robot, territory) for k in tried if k not in LEFT_KINDS
        ]
        if kinds is None or set(tried) & LEFT_KINDS:  # the greedy walks of what is left too
            finished.append(self.greedy_left(territory, robot))
        return min(finished, key=lambda w: w.time)

    def greedy_left(self, territory: np.ndarray, robot: int) -> ScoredWalk:
        """:meth:`planners.remaining.Remaining.greedy` of robot ``robot`` (a coverage in progress)."""
        assert self.problem.remaining is not None
        start, options = self.problem.cells[robot], self.options
        return self.problem.remaining.greedy(territory, robot, start, t_s=options.t_s, t_t=options.t_t)

    def _finish(self, walk: ScoredWalk, robot: int, territory: np.ndarray) -> ScoredWalk:
        assert self.problem.remaining is not None
        options = self.options
        return self.problem.remaining.finish(
            walk, robot, territory, return_to_start=options.return_to_start, t_s=options.t_s, t_t=options.t_t
        )

    def _raw_walk(self, territory: np.ndarray, robot: int, kinds: tuple[str, ...] | None) -> ScoredWalk:
        """The walk of the whole ``territory`` (:meth:`walk` without a coverage in progress)."""
        options, start = self.options, self.problem.cells[robot]
        if options.polishes:
            return best_walk(
                territory,
                start,
                self.rng,
                kinds=base_kinds(territory, options.fast) if kinds is None else kinds,
                tree=options.tree,
                return_to_start=options.return_to_start,
                t_s=options.t_s,
                t_t=options.t_t,
                cache=self.cache,
            )
        walk = territory_walk(
            territory,
            start,
            self.rng,
            tree=options.tree,
            compensation=options.compensation,
            return_to_start=options.return_to_start,
            t_s=options.t_s,
            t_t=options.t_t,
        )
        path = shorten_returns(walk.path, territory) if options.compensation else walk.path
        timing = path_timing(path, options.t_s, options.t_t, robot=robot)
        kind = "stc-uf" if options.compensation else "stc"
        return ScoredWalk(path, timing.time, timing.moves, timing.turns, kind)

    def walks(self, labels: np.ndarray, robots: Sequence[int] | None = None) -> list[ScoredWalk]:
        """Every robot's (or each of ``robots``') walk of its territory in ``labels`` (with the
        portfolio: on large maps in worker processes, :func:`planners.walks.territory_pool.walk_territories`)."""
        robots = range(self.problem.n) if robots is None else robots
        if self.pools_walks:
            context = (self.problem.cells, self.rng, self.walk_settings, self.cache)
            return walk_territories(labels, *context, fast=self.options.fast, progress=self.progress, robots=robots)
        return [self.walk(labels == i, i) for i in robots]

    @property
    def pools_walks(self) -> bool:
        """Whether :meth:`walks` goes through :mod:`planners.walks.territory_pool` (the portfolio,
        no coverage in progress)."""
        return self.options.polishes and self.problem.remaining is None

    @property
    def chains(self) -> bool:
        """Whether the refinement also moves cells along chains of territories (``chains``, equal
        capacities, problems below :data:`LARGE_CELLS` cells)."""
        problem = self.problem
        equal = bool(np.all(problem.caps == problem.caps[0]))
        return self.options.chains and equal and int(problem.reachable.sum()) < LARGE_CELLS

    @property
    def walk_settings(self) -> WalkSettings:
        """The walk options of this plan, for :mod:`planners.walks.territory_pool`."""
        options = self.options
        return WalkSettings(options.tree, options.return_to_start, options.t_s, options.t_t)

    def improve(self, walk: ScoredWalk, robot: int) -> ScoredWalk:
        """:func:`planners.walks.portfolio.improve_walk` with this plan's times (robot ``robot``'s walk)."""
        options, remaining = self.options, self.problem.remaining
        if remaining is None:
            return improve_walk(walk, return_to_start=options.return_to_start, t_s=options.t_s, t_t=options.t_t)
        timing = path_timing(walk.path, options.t_s, options.t_t)
        raw = ScoredWalk(walk.path, timing.time, timing.moves, timing.turns, walk.kind)
        better = improve_walk(raw, return_to_start=options.return_to_start, t_s=options.t_s, t_t=options.t_t)
        if better is raw:
            return walk
        path = better.path if options.return_to_start else until_last_must(better.path, remaining.must)
        again = timed_walk(path, remaining.headings[robot], walk.kind, t_s=options.t_s, t_t=options.t_t)
        return again if again.time < walk.time - EPS else walk

    def refine(self, labels: np.ndarray, walks: list[ScoredWalk]) -> tuple[np.ndarray, list[ScoredWalk], int]:
        """Cell-moving rebalancing, then the full base portfolio for the robots whose territory changed."""
        problem = self.problem
        if int(self.options.refine) <= 0 or problem.n < 2:
            return labels, walks, 0
        kinds = [w.kind for w in walks]
        before = labels.copy()

        def quick_walk(territory: np.ndarray, start: Cell, robot: int) -> ScoredWalk:
            # Candidate moves are judged by the robot's current kind of walk only (cheaper).
            walk = self.walk(territory, robot, kinds=(kinds[robot],))
            cells = int(np.count_nonzero(territory))
            if cells >= PROGRESS_CELLS:
                self.progress("refinement: robot %d's %s walk of %d cells: %.0f", robot, walk.kind, cells, walk.time)
            return walk

        budget = int(self.options.refine) * refine_cells(int(problem.reachable.sum()), problem.n)
        labels, walks, moves_kept = rebalance_territories(
            labels, problem.cells, walks, quick_walk, budget=budget, t_t=self.options.t_t, capacities=problem.caps
        )
        if self.chains:
            labels, walks, chained = chain_rebalance(
                labels, problem.cells, walks, quick_walk, budget=budget, t_t=self.options.t_t
            )
            if chained:
                labels, walks, again = rebalance_territories(
                    labels, problem.cells, walks, quick_walk, budget=budget, t_t=self.options.t_t
                )
                moves_kept += chained + again
        changed = [i for i in range(problem.n) if not np.array_equal(labels == i, before == i)]
        for i, full in zip(changed, self.walks(labels, changed), strict=True):
            if full.time < walks[i].time - EPS:
                walks[i] = full
        return labels, walks, moves_kept

    def polish_slowest(
        self,
        labels: np.ndarray,
        walks: list[ScoredWalk],
        kinds_for: Callable[[np.ndarray, bool], tuple[str, ...]],
    ) -> list[ScoredWalk]:
        """The slowest robot also tries the walks ``kinds_for(territory, fast)``, then the new
        slowest, until the slowest robot has tried them. Only the makespan counts: it is the
        same as if every robot had tried them (a robot left alone is no slower than the last
        one tried), at a fraction of the cost. The order of the robots is fixed by their times,
        so on large maps their walks run ahead of need in the walk pool
        (:func:`planners.walks.territory_pool.walk_in_turn`, the same walks)."""
        walks = list(walks)
        # The robots tried, in turn: by time (slowest first, the lower index of equals), up to the
        # first over POLISH_CELLS, which would end the loop as the slowest one tried already.
        order = sorted(range(len(walks)), key=lambda i: (-walks[i].time, i))
        sizes = np.bincount(labels[labels >= 0].ravel(), minlength=len(walks))
        big = [k for k, i in enumerate(order) if sizes[i] > POLISH_CELLS]
        turn = order[: big[0] if big else len(order)]
        tried: set[int] = set()

        def take(robot: int, walk: ScoredWalk) -> bool:
            """Keep ``walk`` when it is faster; whether the slowest robot now is one not tried yet."""
            tried.add(robot)
            if walk.time < walks[robot].time - EPS:
                walks[robot] = walk
            return max(range(len(walks)), key=lambda i: (walks[i].time, -i)) not in tried

        fast = self.options.fast
        if self.pools_walks:
            context = (self.problem.cells, self.rng, self.walk_settings, self.cache)
            walk_in_turn(labels, *context, turn, lambda t: kinds_for(t, fast), take)
            return walks
        for robot in turn:
            territory = labels == robot
            if not take(robot, self.improve(self.walk(territory, robot, kinds=kinds_for(territory, fast)), robot)):
                break
        return walks

    def second_round(
        self, labels: np.ndarray, walks: list[ScoredWalk], moves_kept: int
    ) -> tuple[np.ndarray, list[ScoredWalk], int]:
        """Every robot tries the polish walks, the refinement runs again with them (the first
        judged moves by the cheaper base walks, so robots with slack can now take cells from the
        slowest), and the slowest robots are polished again; kept only when the makespan drops."""
        span = max(w.time for w in walks)
        tried = []
        for i in range(self.problem.n):
            territory = labels == i
            walk = self.improve(self.walk(territory, i, kinds=polish_kinds(territory, self.options.fast)), i)
            tried.append(walk if walk.time < walks[i].time - EPS else walks[i])
        new_labels, new_walks, moved = self.refine(labels, tried)
        new_walks = [w if w is tried[i] else self.improve(w, i) for i, w in enumerate(new_walks)]
        new_walks = self.polish_slowest(new_labels, new_walks, polish_kinds)
        if max(w.time for w in new_walks) < span - EPS:
            return new_labels, new_walks, moves_kept + moved
        return labels, walks, moves_kept
