"""Collision-free acting (:mod:`train.collision_free`): hand-made conflicts checked against the
env's own collision rule, the index-order answer on random teams, and learned episodes with no
blocked move."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coverage_envs import GridMap
from coverage_envs.actions import ACTION_DELTAS
from coverage_envs.coverage_core import CoverageCore
from coverage_envs.env_config import EnvConfig
from tests.env_maps import EMPTY_5_8
from train.collision_free import collision_free_actions, preferences

STAY, UP, LEFT, DOWN, RIGHT = range(5)


def _core(grid: GridMap, starts: Sequence[tuple[int, int]]) -> CoverageCore:
    core = CoverageCore(EnvConfig(map=grid, n_robots=len(starts), max_cycles=1000))
    core.reset(grid, [list(s) for s in starts])
    return core


def env_blocked(grid: GridMap, starts: Sequence[tuple[int, int]], actions: Sequence[int]) -> list[bool]:
    """Which robots the env blocks when the team at ``starts`` plays ``actions`` (one step)."""
    return [bool(b) for b in _core(grid, starts).step(np.array(actions, dtype=np.int64)).blocked]


def resolve(grid: GridMap, starts: Sequence[tuple[int, int]], ranked: Sequence[Sequence[int]]) -> list[int]:
    """The resolution of a team whose robots prefer the actions of ``ranked`` in that order
    (first choice first; actions left out rank below, in action order)."""
    scores = np.zeros((len(starts), 5))
    for robot, order in enumerate(ranked):
        for place, action in enumerate(order):
            scores[robot, action] = 10.0 - place
    masks = _core(grid, starts).action_masks().astype(bool)
    return collision_free_actions(scores, np.array(starts), masks).tolist()


def test_two_robots_into_one_cell_the_lower_index_takes_it() -> None:
    starts, wanted = [(0, 0), (0, 2)], [RIGHT, LEFT]
    assert env_blocked(EMPTY_5_8, starts, wanted) == [True, True]  # the env blocks both
    actions = resolve(EMPTY_5_8, starts, [[RIGHT], [LEFT, DOWN]])
    assert actions == [RIGHT, DOWN]
    assert env_blocked(EMPTY_5_8, starts, actions) == [False, False]


def test_a_robot_into_a_staying_robot_takes_its_next_safe_action() -> None:
    starts = [(0, 0), (0, 1)]
    assert env_blocked(EMPTY_5_8, starts, [RIGHT, STAY]) == [True, False]
    assert resolve(EMPTY_5_8, starts, [[RIGHT, UP, DOWN], [STAY]]) == [DOWN, STAY]  # up is off the map


def test_a_swap_is_resolved_by_both_robots() -> None:
    starts = [(2, 2), (2, 3)]
    assert env_blocked(EMPTY_5_8, starts, [RIGHT, LEFT]) == [True, True]
    actions = resolve(EMPTY_5_8, starts, [[RIGHT, UP], [LEFT, UP]])
    assert actions == [UP, UP]
    assert env_blocked(EMPTY_5_8, starts, actions) == [False, False]


def test_following_a_robot_that_moves_away_is_blocked_by_the_env_and_never_chosen() -> None:
    starts = [(0, 0), (0, 1), (0, 2)]  # a chain: each follows the robot ahead, the head moves on
    assert env_blocked(EMPTY_5_8, starts, [RIGHT, RIGHT, RIGHT]) == [True, True, False]
    actions = resolve(EMPTY_5_8, starts, [[RIGHT, STAY], [RIGHT, STAY], [RIGHT]])
    assert actions == [STAY, STAY, RIGHT]
    assert env_blocked(EMPTY_5_8, starts, actions) == [False, False, False]


def test_a_fallback_of_a_lower_index_robot_wins_over_a_higher_ones_first_choice() -> None:
    # robot 0 cannot go right (robot 2 stays there), falls back down into the cell robot 1 wants
    starts = [(1, 1), (3, 1), (1, 2)]
    actions = resolve(EMPTY_5_8, starts, [[RIGHT, DOWN], [UP, LEFT], [STAY]])
    assert actions == [DOWN, LEFT, STAY]
    assert env_blocked(EMPTY_5_8, starts, actions) == [False, False, False]


def test_walls_obstacles_and_a_full_corridor_leave_only_waiting() -> None:
    corridor = GridMap.from_ascii("...", name="corridor-3")
    starts = [(0, 0), (0, 1), (0, 2)]
    assert resolve(corridor, starts, [[RIGHT, UP, LEFT], [LEFT, RIGHT, DOWN], [RIGHT, LEFT]]) == [STAY] * 3


def test_the_chosen_action_comes_first_then_the_most_likely() -> None:
    probs = np.array([[0.1, 0.5, 0.2, 0.1, 0.1]])
    scores = preferences(probs, np.array([3]))
    assert scores.argmax() == 3 and np.argsort(-scores[0])[1] == 1
    with pytest.raises(ValueError, match=r"\(n, 5\) probabilities"):
        preferences(probs[:, :4], np.array([0]))


def test_bad_input_is_named() -> None:
    with pytest.raises(ValueError, match="two robots stand on one cell"):
        collision_free_actions(np.zeros((2, 5)), np.array([[1, 1], [1, 1]]), np.ones((2, 5), dtype=bool))
    with pytest.raises(ValueError, match=r"\(n, 2\) positions"):
        collision_free_actions(np.zeros((2, 5)), np.array([[1, 1]]), np.ones((2, 5), dtype=bool))


def _index_order(scores: np.ndarray, positions: np.ndarray, masks: np.ndarray) -> list[int]:
    """The rule of the module docstring written as the plain loop over robots."""
    occupied = {tuple(p) for p in positions.tolist()}
    taken: set[tuple[int, int]] = set()
    actions = []
    for robot in range(len(positions)):
        order = sorted(range(5), key=lambda a: (-scores[robot, a], a))
        for action in order:
            target = tuple((positions[robot] + ACTION_DELTAS[action]).tolist())
            if action == STAY or (masks[robot, action] and target not in occupied and target not in taken):
                break
        if action != STAY:
            taken.add(target)
        actions.append(action)
    return actions


@settings(max_examples=60)
@given(
    rows=st.integers(1, 6),
    cols=st.integers(1, 7),
    n=st.integers(1, 12),
    seed=st.integers(0, 2**32 - 1),
)
def test_random_teams_get_the_index_order_answer_and_the_env_blocks_none(
    rows: int, cols: int, n: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    obstacles = rng.random((rows, cols)) < 0.2
    free = np.flatnonzero(~obstacles.ravel())
    if len(free) < n:
        return
    grid = GridMap(obstacles, name="random")
    cells = rng.choice(free, size=n, replace=False)
    starts = [(int(c) // cols, int(c) % cols) for c in cells]
    core = _core(grid, starts)
    masks = core.action_masks().astype(bool)
    scores = rng.integers(0, 4, size=(n, 5)).astype(float)  # ties on purpose
    actions = collision_free_actions(scores, np.array(starts), masks)
    assert actions.tolist() == _index_order(scores, np.array(starts), masks)
    assert not core.step(actions).blocked.any()


@pytest.fixture(scope="module")
def collision_free_learned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from baselines.registry import LEARNED_MODELS
    from train.mappo_policy import with_acting

    shipped = LEARNED_MODELS["learned"].path
    return with_acting(shipped, tmp_path_factory.mktemp("models") / "learned-cf.zip", collision_free=True)


@settings(max_examples=8)
@given(
    rows=st.integers(5, 12),
    cols=st.integers(5, 12),
    n=st.integers(2, 6),
    density=st.sampled_from([0.0, 0.1, 0.25]),
    seed=st.integers(0, 2**32 - 1),
)
def test_a_collision_free_learned_episode_blocks_no_move(
    collision_free_learned: Path, rows: int, cols: int, n: int, density: float, seed: int
) -> None:
    from baselines.evaluation import run_episode
    from coverage_envs.grid_coverage_v0 import parallel_env
    from train.mappo_policy import load_policy

    obstacles = np.random.default_rng(seed).random((rows, cols)) < density
    if np.count_nonzero(~obstacles) < 2 * n:
        return
    policy = load_policy(collision_free_learned)
    assert policy.collision_free
    env = parallel_env(map=GridMap(obstacles, name="random"), n_robots=n, starts="spread", max_cycles=150)
    row = run_episode(policy, env, seed=seed % 1000)
    assert row["collisions"] == 0
    assert row["steps"] > 0


def test_the_acting_option_is_stored_checked_and_read(collision_free_learned: Path, tmp_path: Path) -> None:
    from baselines.registry import LEARNED_MODELS
    from train.mappo_policy import DEFAULT_ACTING, check_acting, load_policy, read_model, with_acting

    assert read_model(collision_free_learned)[0]["acting"]["collision_free"] is True
    assert load_policy(collision_free_learned).collision_free
    shipped = load_policy(LEARNED_MODELS["learned"].path)  # its file does not say: the default, on
    assert shipped.collision_free is DEFAULT_ACTING["collision_free"] is True
    assert not load_policy(
        with_acting(collision_free_learned, tmp_path / "off.zip", collision_free=False)
    ).collision_free
    with pytest.raises(ValueError, match="collision_free must be true or false, got 1"):
        check_acting({"collision_free": 1})


class _Space:
    """What :class:`SB3Policy` reads of a model: its observation space."""

    def __init__(self, space: object) -> None:
        self.observation_space = space


class _HeadOn:
    """A stand-in for a trained network: robot 0 wants to go right, robot 1 left, always."""

    @staticmethod
    def probabilities(observations: np.ndarray, masks: object) -> np.ndarray:
        probs = np.full((len(observations), 5), 0.05)
        probs[0, RIGHT] = probs[1, LEFT] = 0.8
        return probs / probs.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("collision_free", [True, False])
def test_a_head_on_pair_in_a_corridor_never_collides_and_the_loop_rule_gets_it_moving(collision_free: bool) -> None:
    from baselines.evaluation import run_episode
    from coverage_envs.grid_coverage_v0 import parallel_env
    from train.sb3_policy import SB3Policy

    def episode(unstick: bool) -> dict[str, Any]:
        env = parallel_env(map=GridMap.from_ascii("......", name="corridor"), starts=[(0, 2), (0, 3)], max_cycles=60)
        space = _Space(env.observation_space("robot_0"))
        policy = SB3Policy(space, name="head-on", collision_free=collision_free, unstick=unstick)
        policy.probabilities = _HeadOn.probabilities  # type: ignore[method-assign]
        return run_episode(policy, env, seed=0)

    row = episode(unstick=True)
    if collision_free:  # waiting is all that is safe at first; seeing the same view again, a robot draws
        assert row["collisions"] == 0 and row["moves"] > 0
        assert episode(unstick=False)["moves"] == 0  # without the loop rule both wait for good
    else:  # the same preferences without the resolution: the env blocks both robots
        assert row["collisions"] > 0
