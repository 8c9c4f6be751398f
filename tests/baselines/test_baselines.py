"""Policies and the evaluation harness: every policy finishes episodes validly, the expert's
env-measured score equals its plan, evaluation is reproducible, the CLI writes good files."""

from __future__ import annotations

import csv
import itertools
import json

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from baselines import (
    BoustrophedonPolicy,
    ExpertPolicy,
    GreedyPolicy,
    RandomPolicy,
    evaluate,
    make_policy,
    parse_seeds,
    summarize,
)
from baselines.boustrophedon import sweep_path
from baselines.evaluation import ROW_KEYS, TIMING_KEYS, run_episode
from baselines.path_follower import path_actions
from coverage_envs import GridMap, compute_metrics
from coverage_envs.cli import main as cli_main
from coverage_envs.grid_coverage_v0 import parallel_env
from coverage_envs.map_generators import generator_from_spec

# A non-square map with a 1-cell corridor, small cells and a pocket.
ASCII = """
.......#......
.#.....#..##..
.#..........#.
.#####.####.#.
......#.......
..#.......#...
"""
NON_SQUARE = GridMap.from_ascii(ASCII, name="non-square")


def play(policy, env, seed: int):
    """One episode; checks every action is in the action space and masked-valid for scripted moves."""
    observations, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    while env.agents:
        actions = policy.act(observations, infos)
        assert set(actions) <= set(env.agents)
        for agent, action in actions.items():
            assert env.action_space(agent).contains(action)
            assert infos[agent]["action_mask"][action] == 1, (agent, action)
        observations, _, _, _, infos = env.step(actions)
    return next(info["metrics"] for info in infos.values() if "metrics" in info)


@pytest.mark.parametrize("n_robots", [1, 3])
@pytest.mark.parametrize("policy_cls", [ExpertPolicy, GreedyPolicy, RandomPolicy, BoustrophedonPolicy])
def test_policies_finish_episodes_on_non_square_map(policy_cls, n_robots):
    env = parallel_env(map=NON_SQUARE, n_robots=n_robots, starts="random", max_cycles=2000)
    metrics = play(policy_cls(), env, seed=3)
    if policy_cls in (ExpertPolicy, GreedyPolicy, BoustrophedonPolicy):
        assert metrics["coverage_rate"] == 1.0
    assert 0.0 < metrics["coverage_rate"] <= 1.0


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    kind=st.sampled_from(
        ["random-9-14-20", "random-12-7-40", "maze-11-15-1", "rooms-13-10-3", "blobs-10-16-30"]
    ),
    n_robots=st.integers(1, 4),
)
def test_expert_covers_everything_and_env_score_equals_plan(seed, kind, n_robots):
    grid = generator_from_spec(kind)(np.random.default_rng(seed))
    env = parallel_env(map=grid, n_robots=n_robots, starts="random")
    policy = ExpertPolicy()
    metrics = play(policy, env, seed=seed)
    plan_metrics = policy.plan.metrics
    assert metrics["coverage_rate"] == 1.0
    assert metrics["collisions"] == 0
    for key in ("makespan", "min_time", "mean_time", "times", "moves", "turns"):
        assert metrics[key] == plan_metrics[key], key
    # And the shared definition agrees with both.
    again = compute_metrics([r.path for r in policy.plan.robots], grid)
    assert again["makespan"] == metrics["makespan"]


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n_robots=st.integers(1, 4))
def test_greedy_and_random_make_only_masked_moves(seed, n_robots):
    grid = generator_from_spec("random-10-13-25")(np.random.default_rng(seed))
    for policy in (GreedyPolicy(), RandomPolicy()):
        env = parallel_env(map=grid, n_robots=n_robots, starts="random", max_cycles=400)
        metrics = play(policy, env, seed=seed)
        assert 0.0 < metrics["coverage_rate"] <= 1.0


def test_expert_on_gym_env_single_and_multi():
    import coverage_envs  # noqa: F401  (registers GridCoverage-v0)

    for n_robots in (1, 3):
        env = gym.make("GridCoverage-v0", map=NON_SQUARE, n_robots=n_robots, starts="random")
        observation, info = env.reset(seed=1)
        policy = ExpertPolicy()
        policy.reset(env, seed=1)
        done = False
        while not done:
            action = policy.act(observation, info)
            assert env.action_space.contains(action)
            observation, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        assert terminated
        assert info["metrics"]["makespan"] == policy.plan.metrics["makespan"]
        env.close()


def test_path_actions_and_sweep_path():
    assert path_actions([(1, 1), (0, 1), (0, 0), (1, 0), (1, 1), (1, 1)]).tolist() == [1, 2, 3, 4, 0]
    with pytest.raises(ValueError, match="not a move"):
        path_actions([(0, 0), (1, 1)])
    territory = ~NON_SQUARE.obstacles
    labels = NON_SQUARE.component_labels
    territory &= labels == labels[0, 0]
    path = sweep_path(territory, (0, 0))
    cells = set(map(tuple, path))
    assert cells == set(map(tuple, np.argwhere(territory)))
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in itertools.pairwise(path))


def test_evaluate_is_reproducible_and_rows_are_complete():
    kwargs = {"max_cycles": 300}
    first = evaluate(["expert", "greedy", "random"], [NON_SQUARE, "gen:random-10-12-20"], [2], [0, 1], kwargs)
    second = evaluate(
        ["expert", "greedy", "random"], [NON_SQUARE, "gen:random-10-12-20"], [2], [0, 1], kwargs
    )
    assert len(first) == 3 * 2 * 2
    timing = set(TIMING_KEYS)
    for a, b in zip(first, second):
        assert set(a) == set(ROW_KEYS)
        assert {k: v for k, v in a.items() if k not in timing} == {
            k: v for k, v in b.items() if k not in timing
        }
    expert_rows = [r for r in first if r["policy"] == "expert"]
    assert all(r["coverage_rate"] == 1.0 and r["terminated"] for r in expert_rows)
    summary = summarize(first)
    assert {(e["policy"], e["robots"]) for e in summary} == {("expert", 2), ("greedy", 2), ("random", 2)}


def test_evaluate_with_workers_matches_serial():
    serial = evaluate(["expert", "random"], ["empty-16-16"], [3], [4], {"max_cycles": 200})
    parallel = evaluate(["expert", "random"], ["empty-16-16"], [3], [4], {"max_cycles": 200}, workers=2)
    for a, b in zip(serial, parallel):
        assert a["makespan"] == b["makespan"] and a["coverage_rate"] == b["coverage_rate"]


def test_bad_input_is_reported():
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("nope")
    with pytest.raises(ValueError, match="unknown model kind"):
        make_policy("xyz:model.zip")
    with pytest.raises(ValueError, match="unknown planner preset"):
        ExpertPolicy(method="fast")
    with pytest.raises(ValueError, match="unknown policy"):
        evaluate(["nope"], ["empty-16-16"], [2], [0])
    with pytest.raises(ValueError, match="bad seed range"):
        parse_seeds("3-1")
    assert parse_seeds("0-2,7") == [0, 1, 2, 7]
    with pytest.raises(RuntimeError, match="before reset"):
        GreedyPolicy().act({}, {})


def test_run_episode_row_matches_env_metrics():
    env = parallel_env(map="empty-16-16", n_robots=2, starts="spread")
    row = run_episode(ExpertPolicy(), env, seed=0, label="expert", map_label="empty-16-16")
    assert row["coverage_rate"] == 1.0 and row["robots"] == 2 and row["terminated"]
    assert row["makespan"] >= 127  # 256 cells, 2 robots: at least ceil(256 / 2) - 1 moves


def test_evaluate_cli_writes_parseable_files(tmp_path):
    out = tmp_path / "eval"
    code = cli_main(
        [
            "evaluate",
            "--policies",
            "expert,greedy",
            "--maps",
            "empty-16-16,room-32-32-4",
            "--robots",
            "2,3",
            "--seeds",
            "0-1",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    with (out / "episodes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * 2 * 2 * 2
    assert set(rows[0]) == set(ROW_KEYS)
    assert all(float(r["coverage_rate"]) == 1.0 for r in rows if r["policy"] == "expert")
    text = (out / "summary.md").read_text()
    assert "| room-32-32-4 | 3 | expert |" in text and "Coverage" in text
    assert (out / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_replay_cli_writes_gif(tmp_path):
    from PIL import Image

    out = tmp_path / "episode.gif"
    code = cli_main(
        [
            "replay",
            "--policy",
            "expert",
            "--map",
            "empty-16-16",
            "--robots",
            "2",
            "--seed",
            "0",
            "--max-frames",
            "20",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    with Image.open(out) as gif:
        assert gif.n_frames >= 2 and gif.n_frames <= 21


def test_plan_json_agrees_with_env(tmp_path):
    """The plan CLI's figures are the env's figures for the same starts."""
    code = cli_main(["plan", "--map", "room-32-32-4", "--starts", "1,1;30,30;1,30", "--out", str(tmp_path)])
    assert code == 0
    plan = json.loads((tmp_path / "plan.json").read_text())
    env = parallel_env(map="room-32-32-4", starts=[(1, 1), (30, 30), (1, 30)])
    metrics = play(ExpertPolicy(), env, seed=0)
    assert plan["metrics"]["makespan"] == metrics["makespan"]
    assert plan["metrics"]["coverage_rate"] == metrics["coverage_rate"] == 1.0


def test_expert_is_not_truncated_when_boxed_in_robots_leave_one_robot_most_of_the_map():
    """Regression (hypothesis): two robots start in a dead end, the third owns 65 tree-shaped
    cells and needs 94 steps; the default max_cycles must let a complete plan finish."""
    grid = generator_from_spec("maze-11-15-1")(np.random.default_rng(5839))
    env = parallel_env(map=grid, n_robots=3, starts="random")
    policy = ExpertPolicy()
    metrics = play(policy, env, seed=5839)
    assert metrics["coverage_rate"] == 1.0
    assert metrics["makespan"] == policy.plan.metrics["makespan"]
