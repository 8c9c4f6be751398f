"""The rules of one engine step, each written once for both forms of the step.

:class:`~coverage_envs.coverage_core.CoverageCore` steps small teams with Python scalars and
large ones with numpy arrays (fewer numpy calls for a few robots, one call per rule for many).
Both forms call the functions here, so a rule changes in one place:

* the **time** and **heading** rules are two tables (:func:`step_tables`), both indexed by
  ``5 * heading + action`` where a blocked move counts as a wait (action 0);
* the **collision** rule is :func:`sole_claimants` (a target wanted by two robots blocks both);
  the scalar step calls it only when two robots claim one cell;
* :func:`blocked_moves`, :func:`robot_rewards` and :func:`team_reward` work elementwise on a
  Python scalar (the scalar step calls them per robot) or on a numpy array (all robots at once).

The rules themselves are stated in :mod:`coverage_envs.coverage_core`'s docstring.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from coverage_envs.actions import turn_quarters


def step_tables(t_s: float, t_t: float) -> tuple[np.ndarray, np.ndarray]:
    """``(25,)`` float64 time and ``(25,)`` intp new ``5 * heading`` of a step, by
    ``5 * heading + effective action`` (heading 0 none, 1..4; effective action 0 for a wait or a
    blocked move): a move costs ``t_s`` straight or first, ``t_t`` after a quarter turn and
    ``t_s + 2 (t_t - t_s)`` after a reversal, a wait ``t_s``; a move sets the heading, a wait keeps it."""
    heading, action = np.meshgrid(np.arange(5), np.arange(5), indexing="ij")
    quarters = np.where((heading == 0) | (action == 0), 0, turn_quarters(heading, action))
    times = (t_s + quarters * (t_t - t_s)).ravel()
    headings = np.where(action == 0, 5 * heading, 5 * action).astype(np.intp).ravel()
    return times, headings


def sole_claimants(wanted: np.ndarray, ids: np.ndarray, claim: np.ndarray, contested: np.ndarray) -> np.ndarray:
    """``(n,)`` bool: robot ``i`` is the only one claiming cell ``wanted[i]`` (its free target, else
    its own cell, which nobody else can want).

    Every robot writes its index on its cell in ``claim`` (scratch, any values); where a write was
    overwritten the cell is contested and all its claimants lose. ``contested`` is a bool scratch
    of the map's size, all False before and after the call.
    """
    claim[wanted] = ids
    won = claim[wanted] == ids
    if np.count_nonzero(won) == len(ids):
        return won
    lost = wanted[~won]  # the cells whose claims were overwritten
    contested[lost] = True
    won &= ~contested[wanted]
    contested[lost] = False
    return won


def blocked_moves(action: Any, moved: Any) -> Any:
    """The robot tried to move (action other than stay) and stayed; a scalar or elementwise."""
    return (action != 0) ^ moved  # a robot that moved did not stay, so "moved" implies "action != 0"


def robot_rewards(weights: Sequence[float], step_time: Any, newly: Any, blocked: Any, terminated: bool) -> Any:
    """A robot's weighted reward (coverage, time, collision, completion terms in
    ``REWARD_COMPONENTS`` order); a scalar or elementwise, the terms added in that order."""
    w_cover, w_time, w_block, w_done = weights
    rewards = step_time * w_time
    if w_cover:
        rewards = rewards + newly * w_cover
    if w_block:
        rewards = rewards + blocked * w_block
    if terminated:
        rewards = rewards + w_done
    return rewards


def team_reward(weights: Sequence[float], n_newly: int, total_time: float, n_blocked: int, terminated: bool) -> float:
    """The team's weighted reward: cells covered by anyone, everyone's time, all blocked moves,
    completion once."""
    w_cover, w_time, w_block, w_done = weights
    return w_cover * n_newly + w_time * total_time + w_block * n_blocked + w_done * terminated
