"""The expert's extra divisions: candidates next to DARP's, and their refinement.

* :mod:`~planners.division.growth`: territories grown from the starts on the fine grid
  (:func:`growth_division`).
* :mod:`~planners.division.bisection`: near-rectangular territories by recursive bisection
  (:func:`bisection_division`).
* :mod:`~planners.division.rebalance`: chunks of the slowest robots' territories move to
  faster neighbours while that lowers the pair's time (:func:`rebalance_territories`).
"""

from planners.division.bisection import bisection_division
from planners.division.growth import growth_division
from planners.division.rebalance import rebalance_territories

__all__ = ["bisection_division", "growth_division", "rebalance_territories"]
