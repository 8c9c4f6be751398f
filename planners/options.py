"""The planner's options: one frozen, validated record, and the named presets built from it.

:data:`PAPER` is the paper's method (A*-DARP division, STC cycles, UF compensation); every
other preset is :func:`dataclasses.replace` of it, so a preset states only what it changes.
:func:`planners.plan` resolves its keyword arguments into a :class:`PlannerOptions` with
:func:`resolve_options`: the preset named by ``method``, then the options given explicitly.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from coverage_envs.metrics import T_STRAIGHT, T_TURN, check_times
from planners.paper.darp import DIVISIONS
from planners.paper.spanning_tree import TREES

COMPENSATIONS = ("uf", None)
DEFAULT_METHOD = "expert"


def _is_flag(value: object) -> bool:
    return isinstance(value, (bool, np.bool_))


@dataclass(frozen=True)
class PlannerOptions:
    """Everything that decides a plan besides the map and the starts (checked on construction).

    Attributes:
        division: DARP's initial evaluation, ``"geodesic"`` (A*-DARP) or ``"euclidean"`` (DARP).
        tree: Spanning tree of the mega cells, ``"kruskal"`` or ``"turn-aware"``.
        compensation: ``"uf"`` (UF spikes into the small cells: cover every reachable cell) or
            ``None`` (plain STC).
        rebalance: Number of time-based rebalancing passes: DARP re-runs with the fair shares
            rescaled by the measured walk times (none when the growth division is tried).
        portfolio: Walk each territory several ways and keep the fastest
            (:mod:`planners.walks.portfolio`; only with ``compensation="uf"``).
        refine: Cell-moving rebalancing (:mod:`planners.division.rebalance`) after the passes,
            with a budget of ``refine`` x reachable cells (at most
            :data:`planners.pipeline.REFINE_CELLS_CAP`, raised on large territories by
            ``planners.pipeline.refine_cells``) walked per division; 0 = off.
        growth: On maps where DARP divides less than half the cells, also try a division grown
            straight on the fine grid (load-balanced growth from the starts) and keep whichever
            division ends with the lower makespan.
        cover: Finally also walk the slowest robot's territory along a minimum-turn path
            cover (:mod:`planners.walks.cover_tour`), then the new slowest robot's, until the
            slowest has been tried (territories of up to :data:`planners.pipeline.POLISH_CELLS`
            cells; with ``portfolio``). Off in every preset: it lowers makespans a little for
            much more planning time (``docs/planner.md``;
            ``benchmarks/planner_tables.py --only gaps --cover``).
        fast: While divisions are compared and refined, walk with the corridor tour only the
            territories made largely of corridors at least 3 cells long (aisles), not those of
            short corridors and corners too (maps of scattered obstacles). Faster there, with
            longer makespans (preset ``"expert-fast"``).
        bisection: Also try a division into near-rectangular territories by recursive
            bisection (:func:`planners.division.bisection.bisection_division`) and keep
            whichever division ends with the lowest makespan (on by default in ``expert``; its
            effect: ``docs/planner.md``).
        second_round: The second round of :func:`planners.pipeline.polish` (with
            ``portfolio``): ``True`` always, ``False`` never; ``"auto"`` (the ``expert``
            default) runs it on maps of at most :data:`planners.pipeline.THOROUGH_CELLS`
            reachable cells, so that 64 x 64 maps stay within the planning-time target. It
            lowers makespans on larger maps too, for more planning time (``docs/planner.md``;
            ``benchmarks/planner_tables.py --only gaps --second-round``).
        chains: In the cell-moving refinement (with ``refine``, equal capacities), once no
            neighbour of the slowest robot can take its cells, hand cells along chains of
            touching territories from the slowest robot to a faster one two or three
            territories away (:mod:`planners.division.chain_moves`), then refine again. Off
            in every preset (opt-in, ``chains=True``): it lowers the mean certified gap
            little for more planning time (``docs/planner.md``;
            ``benchmarks/planner_tables.py --only gaps --chains``).
        local_search: After the polish, the critical robot hands blocks of its territory to
            touching robots while that lowers its time, each move judged by walking the new
            territories again (:mod:`planners.division.local_search`; with ``portfolio``, equal
            capacities, not on large problems: :func:`planners.pipeline.is_large`). On in
            ``expert``, off in ``expert-fast``: lower makespans for up to about twice the
            planning time (``docs/planner.md``; ``benchmarks/planner_local_search.py``).
        method: The name of the preset these options came from.
        seed: Seed of the one random generator of the plan (spanning-tree tie-breaks, DARP).
        return_to_start: Make every walk end back at its start.
        t_s, t_t: Time of a straight move and of a 90-degree turn plus a move.
    """

    division: str = "geodesic"
    tree: str = "kruskal"
    compensation: str | None = "uf"
    rebalance: int = 0
    portfolio: bool = False
    refine: int = 0
    growth: bool = False
    cover: bool = False
    fast: bool = False
    bisection: bool = False
    second_round: bool | str = False
    chains: bool = False
    local_search: bool = False
    method: str = "astar-darp-uf-stc"
    seed: int = 0
    return_to_start: bool = False
    t_s: float = T_STRAIGHT
    t_t: float = T_TURN

    def __post_init__(self) -> None:
        if self.division not in DIVISIONS:
            raise ValueError(f"unknown division {self.division!r}; use one of {DIVISIONS}")
        if self.tree not in TREES:
            raise ValueError(f"unknown tree {self.tree!r}; use one of {TREES}")
        if self.compensation not in COMPENSATIONS:
            raise ValueError(f"unknown compensation {self.compensation!r}; use 'uf' or None")
        for key in ("rebalance", "refine"):
            value = getattr(self, key)
            if _is_flag(value) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{key} must be a non-negative integer, got {value!r}")
        for key in ("portfolio", "growth", "cover", "fast", "bisection", "chains", "local_search"):
            if not _is_flag(getattr(self, key)):
                raise ValueError(f"{key} must be True or False, got {getattr(self, key)!r}")
        if self.second_round != "auto" and not _is_flag(self.second_round):
            raise ValueError(f"second_round must be True, False or 'auto', got {self.second_round!r}")
        check_times(self.t_s, self.t_t)
        if not _is_flag(self.return_to_start):
            raise ValueError(f"return_to_start must be True or False, got {self.return_to_start!r}")
        seed = self.seed
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")

    @property
    def polishes(self) -> bool:
        """Whether the final walks are polished (the portfolio with UF compensation)."""
        return bool(self.portfolio) and self.compensation == "uf"

    def as_dict(self) -> dict[str, Any]:
        """The options as :attr:`planners.Plan.options` reports them."""
        return asdict(self)


#: The paper's method: A*-DARP division, STC cycles of Kruskal trees, UF compensation.
PAPER = PlannerOptions()
#: Named option sets (:func:`planners.plan`'s ``method``); :data:`DEFAULT_METHOD` is the default.
PRESETS: dict[str, PlannerOptions] = {
    "darp-stc": replace(PAPER, method="darp-stc", division="euclidean", compensation=None),
    "astar-darp-uf-stc": PAPER,
}
PRESETS["expert"] = replace(
    PAPER,
    method="expert",
    tree="turn-aware",
    rebalance=1,
    portfolio=True,
    refine=15,
    growth=True,
    bisection=True,
    second_round="auto",
    local_search=True,
)
PRESETS["expert-fast"] = replace(PRESETS["expert"], method="expert-fast", fast=True, local_search=False)


def options_from_keywords(
    method: str | None,
    *,
    compensation: str | None,
    seed: int,
    return_to_start: bool,
    t_s: float,
    t_t: float,
    given: dict[str, Any],
) -> PlannerOptions:
    """The options :func:`planners.plan`'s keywords ask for: ``given`` holds the keywords whose
    ``None`` means "the preset's value", ``compensation="default"`` takes the preset's too."""
    overrides: dict[str, Any] = {k: v for k, v in given.items() if v is not None}
    if compensation != "default":
        overrides["compensation"] = compensation
    overrides.update(seed=seed, return_to_start=return_to_start, t_s=t_s, t_t=t_t)
    return resolve_options(method, overrides)


def resolve_options(method: str | None, overrides: dict[str, Any]) -> PlannerOptions:
    """The preset ``method`` (default :data:`DEFAULT_METHOD`) with ``overrides`` replaced, validated."""
    name = DEFAULT_METHOD if method is None else method
    if not isinstance(name, str) or name not in PRESETS:  # a list would fail as "unhashable type"
        raise ValueError(f"unknown method {name!r}; presets: {', '.join(PRESETS)}")
    return replace(PRESETS[name], **overrides)
