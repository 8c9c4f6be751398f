"""The expert's walk portfolio: several coverage walks of one territory, the fastest kept.

* :mod:`~planners.walks.portfolio`: the candidates and the choice (:func:`best_walk`,
  :func:`candidate_walk`, :func:`improve_walk`, :class:`ScoredWalk`).
* :mod:`~planners.walks.fine_walks`: greedy nearest-uncovered walks and the tree walk
  (:func:`greedy_walk`, :func:`tree_walk`).
* :mod:`~planners.walks.walk_search`: the turn-aware lookahead walk and turn-saving reversals
  (:func:`lookahead_walk`, :func:`two_opt`).
* :mod:`~planners.walks.segment_tour`: sweeps of maximal runs joined in a good order
  (:func:`segment_order_tour`).
* :mod:`~planners.walks.corridor_tour`: route inspection of one-cell corridors (:func:`corridor_tour`).
* :mod:`~planners.walks.cover_tour`: the minimum-turn cover (an integer program, :func:`cover_tour`).
* :mod:`~planners.walks.shortcuts`: shortcuts through covered cells (:func:`shorten_returns`).
"""

from planners.walks.corridor_tour import corridor_tour
from planners.walks.cover_tour import cover_tour
from planners.walks.fine_walks import greedy_walk, tree_walk
from planners.walks.portfolio import ScoredWalk, best_walk, candidate_walk, improve_walk
from planners.walks.segment_tour import segment_order_tour
from planners.walks.shortcuts import shorten_returns
from planners.walks.walk_search import lookahead_walk, two_opt

__all__ = [
    "ScoredWalk",
    "best_walk",
    "candidate_walk",
    "corridor_tour",
    "cover_tour",
    "greedy_walk",
    "improve_walk",
    "lookahead_walk",
    "segment_order_tour",
    "shorten_returns",
    "tree_walk",
    "two_opt",
]
