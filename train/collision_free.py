"""Collision-free team actions: each robot's most preferred move that the env will not block.

The env blocks a move (:mod:`coverage_envs.coverage_core`, rule "collisions") when its target is
an obstacle or off the map, when a robot stands on the target at the start of the step (also one
that leaves it in that step: following a robot is blocked, and so is a swap), or when another
robot targets the same cell in the same step (both are blocked). :func:`collision_free_actions`
picks for every robot the most preferred action that breaks none of these rules:

* a move is *open* when the action mask allows it and no robot stands on its target;
* robots take cells in index order: robot ``i`` takes its most preferred open action whose
  target no robot ``j < i`` has taken; "stay" is always open and never taken by another (a
  staying robot's cell is held), so every robot has an action.

The index order is found without a loop over robots: every robot starts with its most
preferred open action, and each round every robot re-picks its most preferred open action whose
target no lower-index robot holds in the current picks. Robot 0's pick is final after the first
round, robot ``i``'s once those of robots ``0..i-1`` are, so at most ``n`` rounds reach the
order's answer; a round that changes nothing ends the search (in practice after one or two).
The result is deterministic, and no move in it is blocked by the env.
"""

from __future__ import annotations

import numpy as np

from coverage_envs.actions import ACTION_DELTAS

__all__ = ["collision_free_actions", "preferences"]


def preferences(probabilities: np.ndarray, chosen: np.ndarray) -> np.ndarray:
    """``(n, 5)`` preference scores: the action probabilities, with each robot's ``chosen``
    action first (so a robot keeps its choice whenever it is safe, then falls back to its next
    most likely action)."""
    scores = np.array(probabilities, dtype=np.float64)
    if scores.ndim != 2 or scores.shape[1] != len(ACTION_DELTAS) or np.asarray(chosen).shape != (len(scores),):
        raise ValueError(
            f"preferences needs (n, 5) probabilities and (n,) chosen actions, got {scores.shape} and "
            f"{np.asarray(chosen).shape}"
        )
    scores[np.arange(len(scores)), np.asarray(chosen, dtype=np.intp)] = np.inf
    return scores


def collision_free_actions(scores: np.ndarray, positions: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """``(n,)`` actions, none of which the env blocks (see the module docstring).

    Args:
        scores: ``(n, 5)`` preference of each action per robot (higher first; ties go to the
            lower action, so "stay" wins a tie).
        positions: ``(n, 2)`` ``(row, col)`` cells of the robots, all different.
        masks: ``(n, 5)`` the env's action masks (true where a move stays on the map and off
            obstacles); "stay" counts as allowed whatever the mask says.

    Raises:
        ValueError: on shapes that do not fit or two robots on one cell.
    """
    scores = np.asarray(scores, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.int64)
    masks = np.asarray(masks, dtype=bool)
    n = len(positions)
    if scores.shape != (n, 5) or masks.shape != (n, 5) or positions.shape != (n, 2):
        raise ValueError(
            f"collision_free_actions needs (n, 5) scores and masks and (n, 2) positions, got "
            f"{scores.shape}, {masks.shape} and {positions.shape}"
        )
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    targets = positions[:, None, :] + ACTION_DELTAS[None, :, :]  # (n, 5, 2)
    # same[i, a, j]: robot i's action a targets the cell robot j stands on
    same = (targets[:, :, None, :] == positions[None, None, :, :]).all(axis=3)
    if np.count_nonzero(same[:, 0, :]) != n:
        raise ValueError("collision_free_actions: two robots stand on one cell")
    open_ = masks.copy()
    open_[:, 1:] &= ~same[:, 1:, :].any(axis=2)
    open_[:, 0] = True
    ranked = np.where(open_, scores, -np.inf)
    lower = np.tri(n, k=-1, dtype=bool)  # lower[i, j]: j < i
    robots = np.arange(n)
    actions = ranked.argmax(axis=1)
    for _ in range(n):
        taken = targets[robots, actions]  # (n, 2): the cell each robot's pick holds
        # held[i, a]: a robot j < i holds robot i's target of action a in the current picks
        hits = (targets[:, :, None, :] == taken[None, None, :, :]).all(axis=3)
        held = (hits & lower[:, None, :]).any(axis=2)
        held[:, 0] = False
        picked = np.where(held, -np.inf, ranked).argmax(axis=1)
        if np.array_equal(picked, actions):
            break
        actions = picked
    return actions.astype(np.int64)
