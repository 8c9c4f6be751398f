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
from collections.abc import Callable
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
#: The candidates of the planner's final polish: :data:`WALKS` without the tree walk (the
#: corridor tour is at least as good wherever it wins), the heading-first greedy walks with
#: rotated tie-breaks and the first rotation of the Warnsdorff walk, which a survey found never
#: the fastest there (``docs/planner.md``).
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


@dataclass(frozen=True)
class WalkRequest:
    """What a walk of the portfolio gets: the territory, the start, the random generator and
    the plan's settings (``turn_weight``: a turn's extra time in moves, ``(t_t - t_s) / t_s``)."""

    territory: np.ndarray
    start: Cell
    rng: np.random.Generator
    tree: str
    return_to_start: bool
    t_s: float
    t_t: float

    @property
    def turn_weight(self) -> float:
        return (self.t_t - self.t_s) / self.t_s

    @property
    def cells(self) -> int:
        return int(np.count_nonzero(self.territory))


def _stc_walk(request: WalkRequest, partial: bool) -> list[Cell]:
    walk = territory_walk(
        request.territory,
        request.start,
        request.rng,
        tree=request.tree,
        compensation="uf",
        return_to_start=request.return_to_start,
        t_s=request.t_s,
        t_t=request.t_t,
        partial=partial,
    )
    return walk.path


def _segment_walk(request: WalkRequest) -> list[Cell]:
    territory = request.territory
    axis = 1 if run_count(territory, 1) <= run_count(territory, 0) else 0
    budget = SEGMENT_WORK_PER_CELL * request.cells
    return segment_order_tour(territory, request.start, axis=axis, budget=budget, turn_weight=request.turn_weight)


def _cover_walk(request: WalkRequest) -> list[Cell]:
    territory, start = request.territory, request.start
    cover = cover_tour(territory, start, budget=SEGMENT_WORK_PER_CELL * request.cells, turn_weight=request.turn_weight)
    return cover if cover is not None else greedy_walk(territory, start)


def _corridor_walk(request: WalkRequest, prefer: str | None) -> list[Cell]:
    territory, start = request.territory, request.start
    enough = corridor_share(territory) >= CORRIDOR_MIN_SHARE
    tour = corridor_tour(territory, start, prefer=prefer) if enough else None
    return tour if tour is not None else tree_walk(territory, start)


@dataclass(frozen=True)
class WalkKind:
    """One entry of :data:`WALK_KINDS`: ``walk(request)`` gives the raw walk; ``closed`` walks
    return to the start themselves (the others get :func:`return_leg` when asked to)."""

    walk: Callable[[WalkRequest], list[Cell]]
    closed: bool = False


def _greedy(rule: str, rotation: int) -> WalkKind:
    return WalkKind(lambda r: greedy_walk(r.territory, r.start, rule=rule, priority=rotation))


def _lookahead(rotation: int) -> WalkKind:
    return WalkKind(lambda r: lookahead_walk(r.territory, r.start, priority=rotation, turn_weight=r.turn_weight))


def _corridor(prefer: str | None) -> WalkKind:
    return WalkKind(lambda r: _corridor_walk(r, prefer))


#: Every walk of the portfolio by name. All but the greedy walks then get
#: :func:`planners.walks.shortcuts.shorten_returns`; see :func:`candidate_walk`.
WALK_KINDS: dict[str, WalkKind] = {
    "stc-uf": WalkKind(lambda r: _stc_walk(r, partial=False), closed=True),
    "stc-full": WalkKind(lambda r: _stc_walk(r, partial=True), closed=True),
    **{
        f"greedy-{rule}{'-' + str(k) if k else ''}": _greedy(rule, k)
        for rule in ("warnsdorff", "heading")
        for k in range(4)
    },
    **{f"lookahead{'-' + str(k) if k else ''}": _lookahead(k) for k in range(4)},
    "segment": WalkKind(_segment_walk),
    "cover": WalkKind(_cover_walk),
    **{kind: _corridor(prefer) for kind, prefer in CORRIDOR_PREFER.items()},
    "tree-dfs": WalkKind(lambda r: tree_walk(r.territory, r.start)),
}
#: The walks whose raw path is kept as it is (no shortcuts through covered cells).
UNSHORTENED_WALKS = tuple(kind for kind in WALK_KINDS if kind.startswith("greedy-"))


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
    """One candidate walk (``kind`` in :data:`WALKS`, :data:`WALK_KINDS`) over a 4-connected
    territory: the raw walk, shortcuts through covered cells (all but the greedy walks), then
    the way back to the start when ``return_to_start`` asks for it (the STC walks close
    their cycles themselves)."""
    entry = WALK_KINDS.get(kind)
    if entry is None:
        raise ValueError(f"unknown walk {kind!r}; use one of {(*WALKS, *EXTRA_WALKS)}")
    request = WalkRequest(territory, start, rng, tree, return_to_start, t_s, t_t)
    path = entry.walk(request)
    if kind not in UNSHORTENED_WALKS:
        path = shorten_returns(path, territory)
    if return_to_start and not entry.closed:
        path = path + return_leg(path, territory)
    return path


#: A cached walk: its path (in the cropped territory's coordinates), time, moves and turns.
Hit = tuple[list[Cell], float, int, int]
#: The cache of deterministic walks :func:`best_walk` fills (a dict kept by the caller).
WalkCache = dict[tuple[object, ...], Hit]


@dataclass(frozen=True)
class CroppedTerritory:
    """A territory cropped to its bounding box, aligned to the 2 x 2 mega-cell grid (so the STC
    walk is the same as on the full map), with the start in its coordinates and the digest that
    keys the cache of deterministic walks."""

    local: np.ndarray
    start: Cell
    offset: Cell
    digest: bytes

    @classmethod
    def of(cls, territory: np.ndarray, start: Cell, digest: bool = True) -> CroppedTerritory:
        territory = np.asarray(territory, dtype=bool)
        rr = np.flatnonzero(territory.any(axis=1))
        cc = np.flatnonzero(territory.any(axis=0))
        r0, c0 = (int(rr[0]) // 2) * 2, (int(cc[0]) // 2) * 2
        local = territory[r0 : int(rr[-1]) + 1, c0 : int(cc[-1]) + 1]
        key = hashlib.blake2b(np.packbits(local).tobytes(), digest_size=16).digest() if digest else b""
        return cls(local, (start[0] - r0, start[1] - c0), (r0, c0), key)


@dataclass(frozen=True)
class WalkSettings:
    """The plan's settings every walk of the portfolio gets (:func:`candidate_walk`)."""

    tree: str = "turn-aware"
    return_to_start: bool = False
    t_s: float = 1.0
    t_t: float = 1.5

    def cache_key(self, kind: str, cropped: CroppedTerritory) -> tuple[object, ...]:
        """The key of ``kind``'s walk of ``cropped`` in a :data:`WalkCache`."""
        options = (self.tree, self.return_to_start, self.t_s, self.t_t)
        return (kind, cropped.digest, cropped.local.shape, cropped.start, *options)

    def scored(self, cropped: CroppedTerritory, kind: str, rng: np.random.Generator) -> Hit:
        """``kind``'s walk of ``cropped`` with its timing."""
        path = candidate_walk(
            cropped.local,
            cropped.start,
            kind,
            rng,
            tree=self.tree,
            return_to_start=self.return_to_start,
            t_s=self.t_s,
            t_t=self.t_t,
        )
        timing = path_timing(path, self.t_s, self.t_t)
        return path, timing.time, timing.moves, timing.turns


def fastest(cropped: CroppedTerritory, kinds: tuple[str, ...], hits: list[Hit]) -> ScoredWalk:
    """The fastest of the walks ``hits`` of ``kinds`` (first listed wins ties), in map coordinates."""
    best: ScoredWalk | None = None
    for kind, (path, time, moves, turns) in zip(kinds, hits, strict=True):
        if best is None or time < best.time - 1e-9:
            best = ScoredWalk(path, time, moves, turns, kind)
    assert best is not None
    r0, c0 = cropped.offset
    return ScoredWalk([(r + r0, c + c0) for r, c in best.path], best.time, best.moves, best.turns, best.kind)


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
    cache: WalkCache | None = None,
) -> ScoredWalk:
    """The fastest of the ``kinds`` of walks over ``territory`` (first listed wins ties).

    The territory is cropped to its bounding box (:class:`CroppedTerritory`) before walking.
    With ``cache`` (a dict kept by the caller), walks that use no randomness (all but the STC
    walks) are computed once per territory, start and options.
    """
    cropped = CroppedTerritory.of(territory, start, digest=cache is not None)
    settings = WalkSettings(tree, return_to_start, t_s, t_t)
    hits = []
    for kind in kinds:
        key = settings.cache_key(kind, cropped)
        hit = cache.get(key) if cache is not None and kind not in RANDOM_WALKS else None
        if hit is None:
            hit = settings.scored(cropped, kind, rng)
            if cache is not None and kind not in RANDOM_WALKS:
                cache[key] = hit
        hits.append(hit)
    return fastest(cropped, kinds, hits)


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
