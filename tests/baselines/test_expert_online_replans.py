"""expert-online's lazy replans (``horizon``, issue 31): episodes complete, never walk into a known
obstacle, stay deterministic, and a lazier horizon does not replan more often."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from baselines.evaluation import run_episode
from baselines.expert_online import DEFAULT_HORIZON, ExpertOnlinePolicy
from baselines.policy import EnvView
from coverage_envs import grid_coverage_v0
from coverage_envs.actions import ACTION_DELTAS

SETTINGS = settings(max_examples=10, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
FAMILIES = ("random-12-12-20", "blobs-12-12-15", "rooms-12-12-4", "maze-12-12-2")
HORIZONS = (1, 2, 4, 8, None)


class CheckedOnline(ExpertOnlinePolicy):
    """expert-online that fails when it orders a move into an obstacle the team knows of."""

    def robot_actions(self, view: EnvView) -> np.ndarray:
        actions = super().robot_actions(view)
        targets = view.positions + ACTION_DELTAS[actions]
        obstacles = view.believed_obstacles(0)
        inside = (targets >= 0).all(axis=1) & (targets < np.asarray(obstacles.shape)).all(axis=1)
        assert not obstacles[targets[inside, 0], targets[inside, 1]].any(), (view.positions, actions)
        return actions


@given(
    family=st.sampled_from(FAMILIES),
    seed=st.integers(0, 10_000),
    radius=st.integers(1, 4),
    n_robots=st.integers(1, 4),
    horizon=st.sampled_from(HORIZONS),
)
@SETTINGS
def test_lazy_expert_online_completes_on_random_maps(
    family: str, seed: int, radius: int, n_robots: int, horizon: int | None
) -> None:
    env = grid_coverage_v0.parallel_env(generator=family, n_robots=n_robots, sensing_radius=radius)
    policy = CheckedOnline(horizon=horizon)
    row = run_episode(policy, env, seed)
    assert row["coverage_rate"] == 1.0 and row["terminated"], row
    assert len(policy.replan_seconds) == policy.replans >= policy.sensed_replans
    assert row["planning_seconds"] >= sum(policy.replan_seconds)


@pytest.mark.parametrize("horizon", [1, 3, None])
def test_lazy_expert_online_completes_on_a_32_map_and_is_deterministic(horizon: int | None) -> None:
    walks, rows = [], []
    for _ in range(2):
        env = grid_coverage_v0.parallel_env(map="room-32-32-4", n_robots=3, sensing_radius=2)
        rows.append(run_episode(CheckedOnline(horizon=horizon), env, 3))
        walks.append(env.trajectories)
    assert rows[0]["coverage_rate"] == 1.0 and rows[0]["terminated"], rows[0]
    assert walks[0] == walks[1] and rows[0]["makespan"] == rows[1]["makespan"]


def test_a_lazier_horizon_does_not_replan_more() -> None:
    """On a fixed maze, where sensed walls cut the plan often, every finite horizon replans at
    most as often as replanning on every cut (``None``), and the smaller the horizon the fewer."""
    replans = {}
    for horizon in (None, 8, 4, 2, 1):
        env = grid_coverage_v0.parallel_env(generator="maze-16-16-2", n_robots=3, sensing_radius=2)
        policy = ExpertOnlinePolicy(horizon=horizon)
        assert run_episode(policy, env, 7)["coverage_rate"] == 1.0
        replans[horizon] = policy.replans
    assert replans[None] > replans[8] >= replans[4] >= replans[2] >= replans[1] >= 1, replans


@pytest.mark.parametrize("bad", [-1, 0, 2.0, 1.5, True, False, "4", float("inf")])
def test_a_bad_horizon_is_refused_naming_the_keyword(bad: object) -> None:
    with pytest.raises(ValueError, match="horizon"):
        ExpertOnlinePolicy(horizon=bad)  # type: ignore[arg-type]


def test_the_default_horizon_is_valid() -> None:
    assert ExpertOnlinePolicy().horizon == DEFAULT_HORIZON
    assert DEFAULT_HORIZON is None or (isinstance(DEFAULT_HORIZON, int) and DEFAULT_HORIZON >= 1)
