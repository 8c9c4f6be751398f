"""Actions and headings: absolute map directions in the paper's UF priority order."""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Action(IntEnum):
    """``Discrete(5)`` actions; up is ``row - 1``. Order = UF priority (up, left, down, right)."""

    STAY = 0
    UP = 1
    LEFT = 2
    DOWN = 3
    RIGHT = 4


#: ``(d_row, d_col)`` of each action, indexed by the action value.
ACTION_DELTAS = np.array([[0, 0], [-1, 0], [0, -1], [1, 0], [0, 1]], dtype=np.int64)

#: Heading value of a robot that has not moved yet.
NO_HEADING = 0


def delta_to_action(d_row: int, d_col: int) -> Action:
    """The action that moves by ``(d_row, d_col)`` (one 4-neighbour step, or ``(0, 0)``)."""
    for action in Action:
        if ACTION_DELTAS[action, 0] == d_row and ACTION_DELTAS[action, 1] == d_col:
            return action
    raise ValueError(f"({d_row}, {d_col}) is not a 4-neighbour step")


def turn_quarters(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Number of 90-degree turns between two headings (1..4 each): 0, 1 or 2 (a reversal).

    The move directions 1 up, 2 left, 3 down, 4 right go round the compass in order, so the
    turn is the cyclic distance between them.
    """
    diff = np.abs(np.asarray(previous) - np.asarray(current)) % 4
    return np.minimum(diff, 4 - diff)
