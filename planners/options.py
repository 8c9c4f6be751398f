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
        division: DARP's distances, ``"geodesic"`` (A*-DARP) or ``"euclidean"`` (DARP).
        tree: Spanning tree of the mega cells, ``"kruskal"`` or ``"turn-aware"``.
        compensation: ``"uf"`` (UF spikes into the small cells) or ``None`` (plain STC).
        rebalance: DARP re-runs with shares rescaled by the measured walk times.
        portfolio: Try the walk portfolio (:mod:`planners.walks`) and keep the fastest walk.
        refine: Cell-moving refinement budget (:mod:`planners.division.rebalance`), per cell.
        growth: Also try the growth division on maps with few free mega cells.
        cover: Also try the cover tour on the slowest robots (slow: an integer program).
        fast: Walk with the corridor tour only territories of long corridors while dividing.
        bisection: Also try the recursive-bisection division.
        second_round: Run the polish and refinement a second time: ``True``, ``False`` or
            ``"auto"`` (on maps of at most :data:`planners.pipeline.THOROUGH_CELLS` cells).
        method: The name of the preset these options came from.
        seed: Seed of the one random generator of the plan (spanning-tree tie-breaks, DARP).
        return_to_start: Every walk ends back at its start.
        t_s, t_t: Time of a straight move and of a 90-degree turn plus a move.

    :func:`planners.plan` documents the effect of each option in full.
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
        for key in ("portfolio", "growth", "cover", "fast", "bisection"):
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
)
PRESETS["expert-fast"] = replace(PRESETS["expert"], method="expert-fast", fast=True)


def resolve_options(method: str | None, overrides: dict[str, Any]) -> PlannerOptions:
    """The preset ``method`` (default :data:`DEFAULT_METHOD`) with ``overrides`` replaced, validated."""
    name = DEFAULT_METHOD if method is None else method
    if not isinstance(name, str) or name not in PRESETS:  # a list would fail as "unhashable type"
        raise ValueError(f"unknown method {name!r}; presets: {', '.join(PRESETS)}")
    return replace(PRESETS[name], **overrides)
