"""Per-territory path portfolio: several coverage walks of one territory, keep the fastest.

Every candidate starts at the robot's start, moves between 4-neighbours, stays inside the
territory and covers all of it (:mod:`planners.paper.uf_compensation`, :mod:`planners.walks.fine_walks`),
so picking the one with the lowest turn-weighted time (:func:`coverage_envs.metrics.path_timing`)
keeps every invariant of the plan. Candidates (:data:`WALKS`):

* ``"stc-uf"``: STC cycles plus UF spikes, return legs shortened (the paper's walk; with a
  turn-aware tree both comb orientations are tried);
* ``"stc-full"``: the same with mega cells of three territory sub-cells in the spanning
  trees too, their blocked sub-cell bypassed through the diagonal one (Full-STC; fewer UF
  spikes on maps of scattered single-cell obstacles);
* ``"greedy-warnsdorff"`` and ``"greedy-heading"``: greedy nearest-uncovered walks, each also
  with its tie-break order up, left, down, right rotated by 1-3 places (suffix ``-1`` .. ``-3``);
* ``"tree-dfs"``: depth-first tour of the breadth-first tree, deepest branch last (optimal on
  one-cell corridors), returns shortened;
* ``"lookahead"``: the turn-aware greedy walk of
  :mod:`planners.walks.walk_search` (turn cost, Warnsdorff degree and isolated cells left behind);
* ``"segment"``: the segment tour of :mod:`planners.walks.segment_tour` (every maximal run along
  the axis with fewer runs swept in one piece, runs ordered by greedy-edge joins, 2-opt and
  Or-opt; best on territories cut by scattered single-cell obstacles);
* ``"corridor"``: the route-inspection tour of :mod:`planners.walks.corridor_tour` (one-cell
  corridors as edges, odd junctions paired by a greedy matching improved by 2-opt exchanges,
  Euler path from the start; ``"corridor-rows"`` / ``"corridor-cols"`` join its components
  along rows / columns first;
  run only on territories with at least :data:`CORRIDOR_MIN_SHARE` corridor cells, else the
  tree walk stands in).

The planner's final walks are then improved by :func:`improve_walk` (turn-aware shortcuts through
covered cells, then sub-walk reversals of :func:`planners.walks.walk_search.two_opt` that save turns).

The STC walk is best on open territories (few turns per cell), the greedy walks on territories
made mostly of small cells and one-cell corridors.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from coverage_envs.grid_map import Cell
from coverage_envs.metrics import path_timing
from planners.paper.distances import astar
from planners.paper.mega_grid import full_mega_cells
from planners.paper.uf_compensation import end_at_last_new, territory_walk
from planners.walks.corridor_tour import corridor_share, corridor_tour
from planners.walks.cover_tour import cover_tour
from planners.walks.fine_walks import greedy_walk, tree_walk
from planners.walks.segment_tour import run_count, segment_order_tour
from planners.walks.shortcuts import shorten_returns
from planners.walks.walk_search import lookahead_walk, two_opt

#: Walks that draw from the random generator (spanning-tree tie-breaks): never cached.
RANDOM_WALKS = ("stc-uf", "stc-full")
#: The cheap core of the portfolio, used while divisions are compared.
BASE_WALKS = ("stc-uf", "greedy-warnsdorff", "greedy-heading")
#: Every candidate, used for the final walks.
WALKS = (
    "stc-uf",
    "stc-full",
    *(f"greedy-{rule}{suffix}" for rule in ("warnsdorff", "heading") for suffix in ("", "-1", "-2", "-3")),
    "tree-dfs",
    "lookahead",
    "segment",
    "corridor",
    "corridor-rows",
    "corridor-cols",
)
#: The candidates of the planner's final polish: :data:`WALKS` without those that never gave
#: the fastest walk of a polished robot in a survey of the bundled maps (4 and 8 robots, 3 start
#: seeds) and the 64 x 64 timing maps (5 robots): the tree walk (the corridor tour is at least as
#: good wherever it wins), the heading-first greedy walks with rotated tie-breaks and the first
#: rotation of the Warnsdorff walk.
POLISH_WALKS = tuple(
    k
    for k in WALKS
    if k not in ("tree-dfs", "greedy-warnsdorff-1", "greedy-heading-1", "greedy-heading-2", "greedy-heading-3")
)
#: Candidates run only on request (the planner's ``cover`` option): the cover tour of
#: :mod:`planners.walks.cover_tour` (an integer program per territory, so only for the slowest robots).
EXTRA_WALKS = ("cover",)
#: The corridor-tour candidates and the order in which each joins its components.
CORRIDOR_PREFER: dict[str, str | None] = {"corridor": None, "corridor-rows": "rows", "corridor-cols": "cols"}
#: Candidate moves :func:`planners.walks.segment_tour.segment_order_tour` may examine per cell.
SEGMENT_WORK_PER_CELL = 20
#: Share of corridor cells (two territory neighbours) below which the corridor tour is skipped.
CORRIDOR_MIN_SHARE = 0.03
#: Candidate reversals :func:`planners.walks.walk_search.two_opt` may examine per cell of the walk.
TWO_OPT_WORK_PER_CELL = 40
#: Corridor-cell share from which a territory's base portfolio includes the corridor tour.
CORRIDOR_BASE_SHARE = 0.2
#: With ``fast``, only corridors at least this many cells long count (aisles, not corners).
CORRIDOR_MIN_LENGTH = 3
#: Share of a territory's cells in its full mega cells below which the base portfolio leaves out
#: the STC walk (few, small spanning trees and many UF spikes: slow to build and never the
#: fastest there); the final polish still tries it.
STC_BASE_SHARE = 0.25


@dataclass(frozen=True)
class ScoredWalk:
    """A walk with its turn-weighted timing and the candidate that produced it."""

    path: list[Cell]
    time: float
    moves: int
    turns: int
    kind: str


def base_kinds(territory: np.ndarray, fast: bool) -> tuple[str, ...]:
    """The walks tried while divisions are compared and refined: :data:`BASE_WALKS`, without the
    STC walk on territories of few mega cells, with the corridor tour on territories made
    largely of one-cell corridors (with ``fast``: of corridors of :data:`CORRIDOR_MIN_LENGTH`
    cells or more)."""
    kinds: tuple[str, ...] = BASE_WALKS
    mega_share = 4.0 * float(np.count_nonzero(full_mega_cells(territory))) / max(int(np.count_nonzero(territory)), 1)
    if mega_share < STC_BASE_SHARE:
        kinds = tuple(k for k in kinds if k != "stc-uf")
    share = corridor_share(territory, CORRIDOR_MIN_LENGTH if fast else 1)
    return kinds + (("corridor",) if share >= CORRIDOR_BASE_SHARE else ())


def polish_kinds(territory: np.ndarray, fast: bool) -> tuple[str, ...]:
    """The walks of the final polish: every one of :data:`POLISH_WALKS` not in :func:`base_kinds`."""
    tried = base_kinds(territory, fast)
    return tuple(k for k in POLISH_WALKS if k not in tried)


def return_leg(path: list[Cell], territory: np.ndarray) -> list[Cell]:
    """The cells to append to ``path`` so that it ends back at its start: a shortest path inside
    ``territory`` from ``path[-1]`` (excluded) to ``path[0]`` (included)."""
    leg = astar(~territory, path[-1], path[0])
    assert leg is not None, "the territory is not 4-connected"
    return leg[1:]


def candidate_walk(
    territory: np.ndarray,
    start: Cell,
    kind: str,
    rng: np.random.Generator,
    *,
    tree: str = "turn-aware",
    return_to_start: bool = False,
    t_s: float = 1.0,
    t_t: float = 1.5,
) -> list[Cell]:
    """One candidate walk (``kind`` in :data:`WALKS`) over a 4-connected territory."""
    if kind in ("stc-uf", "stc-full"):
        walk = territory_walk(
            territory,
            start,
            rng,
            tree=tree,
            compensation="uf",
            return_to_start=return_to_start,
            t_s=t_s,
            t_t=t_t,
            partial=kind == "stc-full",
        )
        return shorten_returns(walk.path, territory)
    if kind.startswith("greedy-"):
        rule, _, rotation = kind.removeprefix("greedy-").partition("-")
        path = greedy_walk(territory, start, rule=rule, priority=int(rotation or 0))
        return path + return_leg(path, territory) if return_to_start else path
    if kind.startswith("lookahead"):
        _, _, rotation = kind.partition("-")
        path = shorten_returns(lookahead_walk(territory, start, priority=int(rotation or 0)), territory)
        return path + return_leg(path, territory) if return_to_start else path
    if kind == "segment":
        axis = 1 if run_count(territory, 1) <= run_count(territory, 0) else 0
        budget = SEGMENT_WORK_PER_CELL * int(np.count_nonzero(territory))
        path = shorten_returns(segment_order_tour(territory, start, axis=axis, budget=budget), territory)
        return path + return_leg(path, territory) if return_to_start else path
    if kind == "cover":
        cover = cover_tour(territory, start, budget=SEGMENT_WORK_PER_CELL * int(np.count_nonzero(territory)))
        path = shorten_returns(cover if cover is not None else greedy_walk(territory, start), territory)
        return path + return_leg(path, territory) if return_to_start else path
    if kind in CORRIDOR_PREFER:
        enough = corridor_share(territory) >= CORRIDOR_MIN_SHARE
        tour = corridor_tour(territory, start, prefer=CORRIDOR_PREFER[kind]) if enough else None
        path = shorten_returns(tour if tour is not None else tree_walk(territory, start), territory)
        return path + return_leg(path, territory) if return_to_start else path
    if kind == "tree-dfs":
        path = shorten_returns(tree_walk(territory, start), territory)
        return path + return_leg(path, territory) if return_to_start else path
    raise ValueError(f"unknown walk {kind!r}; use one of {(*WALKS, *EXTRA_WALKS)}")


def best_walk(
    territory: np.ndarray,
    start: Cell,
    rng: np.random.Generator,
    *,
    kinds: tuple[str, ...] = WALKS,
    tree: str = "turn-aware",
    return_to_start: bool = False,
    t_s: float = 1.0,
    t_t: float = 1.5,
    cache: dict[tuple[object, ...], tuple[list[Cell], float, int, int]] | None = None,
) -> ScoredWalk:
    """The fastest of the ``kinds`` of walks over ``territory`` (first listed wins ties).

    The territory is cropped to its bounding box (aligned to the 2 x 2 mega-cell grid, so the
    STC walk is the same as on the full map) before walking. With ``cache`` (a dict kept by the
    caller), walks that use no randomness (all but the STC walks) are computed once per
    territory, start and options.
    """
    territory = np.asarray(territory, dtype=bool)
    rr = np.flatnonzero(territory.any(axis=1))
    cc = np.flatnonzero(territory.any(axis=0))
    r0, c0 = (int(rr[0]) // 2) * 2, (int(cc[0]) // 2) * 2
    local = territory[r0 : int(rr[-1]) + 1, c0 : int(cc[-1]) + 1]
    local_start = (start[0] - r0, start[1] - c0)
    best: ScoredWalk | None = None
    digest = hashlib.blake2b(np.packbits(local).tobytes(), digest_size=16).digest() if cache is not None else b""
    for kind in kinds:
        key = (kind, digest, local.shape, local_start, tree, return_to_start, t_s, t_t)
        hit = cache.get(key) if cache is not None and kind not in RANDOM_WALKS else None
        if hit is None:
            path = candidate_walk(
                local, local_start, kind, rng, tree=tree, return_to_start=return_to_start, t_s=t_s, t_t=t_t
            )
            timing = path_timing(path, t_s, t_t)
            hit = (path, timing.time, timing.moves, timing.turns)
            if cache is not None and kind not in RANDOM_WALKS:
                cache[key] = hit
        path, time, moves, turns = hit
        if best is None or time < best.time - 1e-9:
            best = ScoredWalk(path, time, moves, turns, kind)
    assert best is not None
    return ScoredWalk([(r + r0, c + c0) for r, c in best.path], best.time, best.moves, best.turns, best.kind)


def improve_walk(walk: ScoredWalk, *, return_to_start: bool = False, t_s: float = 1.0, t_t: float = 1.5) -> ScoredWalk:
    """``walk`` after turn-aware shortcuts through the cells it has covered
    (:func:`planners.walks.shortcuts.shorten_returns` with ``turns=True``) and
    :func:`planners.walks.walk_search.two_opt` (kept only when it is faster); a reversed tail that
    ends on a covered cell is cut back to the last newly covered one."""
    cells = np.array(walk.path, dtype=np.int64).reshape(-1, 2)
    covered = np.zeros((int(cells[:, 0].max()) + 1, int(cells[:, 1].max()) + 1), dtype=bool)
    covered[cells[:, 0], cells[:, 1]] = True
    path = shorten_returns(walk.path, covered, turns=True, t_s=t_s, t_t=t_t)
    path = two_opt(path, keep_end=return_to_start, budget=TWO_OPT_WORK_PER_CELL * len(path))
    if not return_to_start:
        path = end_at_last_new(path)
    if path == walk.path:
        return walk
    timing = path_timing(path, t_s, t_t)
    if timing.time < walk.time - 1e-9:
        return ScoredWalk(path, timing.time, timing.moves, timing.turns, walk.kind)
    return walk
