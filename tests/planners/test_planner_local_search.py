"""The local search across robots (planners/division/local_search.py, ``local_search=True``).

Its blocks keep both territories connected, the stage never lengthens a plan, loses no cell and
is deterministic; plans with it are valid on random small maps (hypothesis).
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from scipy import ndimage
from test_planner_properties import check_plan, maps_and_starts

from baselines import ExpertPolicy
from coverage_envs.grid_coverage_v0 import parallel_env
from coverage_envs.grid_map import FOUR_CONNECTED, GridMap
from coverage_envs.map_io import load_map
from coverage_envs.starts import resolve_starts
from planners import plan
from planners.division.local_search import BLOCKS, _Search, bfs_tree, candidate_moves, local_search, subtree
from planners.walks.portfolio import ScoredWalk, best_walk

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _connected(mask: np.ndarray) -> bool:
    _, parts = ndimage.label(mask, structure=FOUR_CONNECTED)
    return parts == 1


def test_bfs_tree_sizes_and_subtrees() -> None:
    # A comb: a spine along row 0 and three teeth hanging down.
    territory = np.zeros((4, 5), dtype=bool)
    territory[0, :] = True
    territory[1:, 0] = territory[1:, 2] = territory[1:3, 4] = True
    depth, parent, size = bfs_tree(territory, (0, 0))
    cols = territory.shape[1]
    assert size[0] == territory.sum()
    assert depth[1 * cols + 2] == 3 and parent[1 * cols + 2] == 0 * cols + 2
    assert size[1 * cols + 2] == 3  # the tooth under (0, 2)
    assert size[0 * cols + 2] == 3 + 1 + 2 + 2  # (0, 2) and everything right of it
    tooth = subtree(depth, parent, 1 * cols + 4).reshape(territory.shape)
    assert np.array_equal(np.argwhere(tooth), [[1, 4], [2, 4]])
    assert size[~territory.ravel()].sum() == 0 and (depth[~territory.ravel()] == -1).all()


def test_candidate_moves_keep_both_territories_connected() -> None:
    grid = load_map("room-32-32-4")
    starts = [(1, 1), (30, 30), (1, 30)]
    labels = plan(grid, starts, method="expert", seed=0).assignment
    for i in range(3):
        for j in range(3):
            own, theirs = labels == i, labels == j
            if i == j or not (own & ndimage.binary_dilation(theirs)).any():
                continue
            moves = candidate_moves(own, theirs, starts[i], starts[j], 40)
            assert moves
            keys = set()
            for kind, moved in moves:
                assert kind in BLOCKS
                assert moved.any() and not (moved & ~own).any() and not moved[starts[i]]
                assert _connected(own & ~moved) and _connected(theirs | moved)
                keys.add(moved.tobytes())
            assert len(keys) == len(moves), "moves are distinct"


def _walk_fn(territory: np.ndarray, start: tuple[int, int], robot: int, kinds: tuple[str, ...]) -> ScoredWalk:
    return best_walk(territory, start, np.random.default_rng(robot), kinds=("greedy-warnsdorff", "corridor"))


def test_local_search_hands_cells_from_the_critical_robot() -> None:
    # Robot 0 owns three quarters of an open room, robot 1 the rest.
    grid = GridMap(np.zeros((8, 8), dtype=bool))
    labels = np.zeros((8, 8), dtype=np.int64)
    labels[:, 6:] = 1
    starts = [(0, 0), (7, 7)]
    walks = [_walk_fn(labels == i, s, i, ()) for i, s in enumerate(starts)]
    new_labels, new_walks, moves = local_search(labels, starts, walks, _walk_fn, budget=50 * labels.size)
    assert moves and set(moves) <= set(BLOCKS)
    assert np.array_equal(new_labels >= 0, grid.free)
    assert max(w.time for w in new_walks) < max(w.time for w in walks)
    for i, start in enumerate(starts):
        territory = new_labels == i
        assert territory[start] and _connected(territory)
        path = np.asarray(new_walks[i].path)
        covered = np.zeros_like(territory)
        covered[path[:, 0], path[:, 1]] = True
        assert np.array_equal(covered, territory)
    again = local_search(labels, starts, walks, _walk_fn, budget=50 * labels.size)
    assert np.array_equal(again[0], new_labels) and again[2] == moves


def test_forward_move_hands_the_cells_on_to_a_third_robot() -> None:
    # Three territories in a row, 0 | 1 | 2; robot 0 hands its last column to robot 1, which is
    # then too slow, and hands a block on to robot 2.
    labels = np.repeat(np.array([0] * 7 + [1] * 9 + [2] * 4), 4).reshape(20, 4).T.copy()
    starts = [(0, 0), (0, 11), (0, 19)]
    walks = [_walk_fn(labels == i, s, i, ()) for i, s in enumerate(starts)]
    moved = np.zeros_like(labels, dtype=bool)
    moved[:, 6] = True
    pair = (_walk_fn((labels == 0) & ~moved, starts[0], 0, ()), _walk_fn((labels == 1) | moved, starts[1], 1, ()))
    limit = pair[1].time - 0.5  # robot 1 is too slow with the column
    assert pair[0].time < limit
    search = _Search(labels.copy(), starts, list(walks), _walk_fn, budget=100 * labels.size)
    assert search.forward(0, 1, moved, pair, limit)
    assert np.array_equal(search.labels >= 0, labels >= 0)
    assert (search.labels[:, 6] == 1).all() and (search.labels == 2).sum() > 16
    assert max(w.time for w in search.walks) < limit
    for i, start in enumerate(starts):
        territory = search.labels == i
        assert territory[start] and _connected(territory)
    # Without a faster third robot the state is left as it was.
    stuck = _Search(labels.copy(), starts, list(walks), _walk_fn, budget=100 * labels.size)
    assert not stuck.forward(0, 1, moved, pair, walks[2].time)
    assert np.array_equal(stuck.labels, labels) and stuck.walks == walks


def test_local_search_leaves_unequal_capacities_alone() -> None:
    grid = load_map("paper-e")
    starts = [(1, 1), (30, 30), (1, 30)]
    result = plan(grid, starts, method="expert", local_search=True, capacities=[1.0, 2.0, 1.0])
    assert result.diagnostics["local_search_moves"] == []


@SETTINGS
@given(maps_and_starts())
def test_local_search_keeps_plans_valid_never_slower_and_deterministic(
    case: tuple[GridMap, list[tuple[int, int]]],
) -> None:
    grid, starts = case
    without = plan(grid, starts, method="expert", seed=3, local_search=False)
    with_it = check_plan(grid, starts, "expert", local_search=True)
    assert with_it.metrics["coverage_rate"] == 1.0
    assert with_it.metrics["makespan"] <= without.metrics["makespan"]
    if not with_it.diagnostics["local_search_moves"]:
        assert with_it.paths == without.paths
    again = plan(grid, starts, method="expert", seed=3, local_search=True, certify=True)
    assert again.paths == with_it.paths and np.array_equal(again.assignment, with_it.assignment)


def test_the_env_scores_the_searched_plan_as_planned() -> None:
    # The expert preset searches; on paper-e with 8 robots (spread starts, seed 0) it moves cells.
    grid = load_map("paper-e")
    starts = resolve_starts(grid, "spread", 8, np.random.default_rng(0))
    result = plan(grid, starts, method="expert", seed=0)
    assert result.options["local_search"] and result.diagnostics["local_search_moves"]
    env = parallel_env(map=grid, n_robots=len(starts), starts=starts)
    policy = ExpertPolicy(seed=0)
    observations, infos = env.reset(seed=0)
    policy.reset(env, seed=0)
    while env.agents:
        observations, _, _, _, infos = env.step(policy.act(observations, infos))
    metrics = next(info["metrics"] for info in infos.values() if "metrics" in info)
    assert policy.plan is not None and policy.plan.paths == result.paths
    for key in ("makespan", "times", "moves", "turns", "coverage_rate"):
        assert metrics[key] == result.metrics[key], key


def test_local_search_option_is_checked() -> None:
    grid = GridMap(np.zeros((4, 4), dtype=bool))
    try:
        plan(grid, [(0, 0)], local_search="yes")  # type: ignore[arg-type]
    except ValueError as error:
        assert "local_search must be True or False" in str(error)
    else:
        raise AssertionError("local_search='yes' accepted")
