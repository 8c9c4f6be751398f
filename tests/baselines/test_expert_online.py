"""expert-online and the frontier greedy on maps sensed as the robots go: every episode completes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from baselines.evaluation import run_episode
from baselines.registry import make_policy
from coverage_envs import grid_coverage_v0

SETTINGS = settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
FAMILIES = ("random-12-12-20", "blobs-12-12-15", "rooms-12-12-4", "maze-12-12-2")


@given(
    family=st.sampled_from(FAMILIES),
    seed=st.integers(0, 10_000),
    radius=st.integers(1, 4),
    n_robots=st.integers(1, 4),
)
@SETTINGS
def test_expert_online_completes_on_random_maps(family: str, seed: int, radius: int, n_robots: int) -> None:
    env = grid_coverage_v0.parallel_env(generator=family, n_robots=n_robots, sensing_radius=radius)
    policy = make_policy("expert-online")
    row = run_episode(policy, env, seed)
    assert row["coverage_rate"] == 1.0 and row["terminated"], row
    seconds: list[float] = policy.replan_seconds  # type: ignore[attr-defined]
    assert len(seconds) == policy.replans >= policy.sensed_replans  # type: ignore[attr-defined]
    assert row["planning_seconds"] >= sum(seconds)


@given(family=st.sampled_from(FAMILIES), seed=st.integers(0, 10_000), radius=st.integers(1, 3), shared=st.booleans())
@SETTINGS
def test_greedy_completes_on_sensed_maps(family: str, seed: int, radius: int, shared: bool) -> None:
    env = grid_coverage_v0.parallel_env(generator=family, n_robots=3, sensing_radius=radius, shared_map=shared)
    row = run_episode(make_policy("greedy"), env, seed)
    assert row["coverage_rate"] == 1.0 and row["terminated"], row


def test_expert_online_plans_on_the_known_map_only() -> None:
    """Its first plan is the expert's plan of the known map (unknown cells free), not of the true map."""
    env = grid_coverage_v0.parallel_env(map="room-32-32-4", n_robots=2, sensing_radius=2)
    env.reset(seed=0)
    policy = make_policy("expert-online")
    policy.reset(env, seed=0)
    known_map = env.core.known_map
    assert known_map is not None
    crossed = np.zeros(env.core.grid_map.shape, dtype=bool)
    for path in policy.paths:  # type: ignore[attr-defined]
        crossed[path[:, 0], path[:, 1]] = True
    hidden = env.core.grid_map.obstacles & ~known_map.known[0]
    assert (crossed & hidden).any()  # it plans through obstacles it has not sensed yet
    assert not (crossed & known_map.known_obstacles(0)).any()


@pytest.mark.parametrize(
    ("kwargs", "message"), [({"shared_map": False}, "shared_map"), ({"sensing_radius": 0}, ">= 1")]
)
def test_expert_online_refuses_what_it_cannot_play(kwargs: dict[str, object], message: str) -> None:
    env = grid_coverage_v0.parallel_env(map="paper-a", n_robots=2, **{"sensing_radius": 2, **kwargs})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        make_policy("expert-online").reset(env, seed=0)


def test_whole_map_policies_refuse_a_sensed_env_and_the_oracle_plays_it() -> None:
    env = grid_coverage_v0.parallel_env(map="paper-a", n_robots=2, sensing_radius=2)
    env.reset(seed=0)
    for name in ("greedy-rollout", "boustrophedon"):
        with pytest.raises(ValueError, match=rf"{name}.*sensing_radius"):
            make_policy(name).reset(env, seed=0)
    assert run_episode(make_policy("expert"), env, 0)["coverage_rate"] == 1.0


TEAM_WALKERS = ("greedy-team", "greedy-sweep", "greedy-corridor")


@given(
    name=st.sampled_from(TEAM_WALKERS),
    family=st.sampled_from(FAMILIES),
    seed=st.integers(0, 10_000),
    radius=st.integers(1, 3),
    n_robots=st.integers(1, 4),
)
@SETTINGS
def test_team_walkers_complete_on_sensed_maps_without_reading_unknown_cells(
    name: str, family: str, seed: int, radius: int, n_robots: int
) -> None:
    """The team walkers play the team's known map (unknown cells free) to the end of every episode."""
    env = grid_coverage_v0.parallel_env(generator=family, n_robots=n_robots, sensing_radius=radius)
    row = run_episode(make_policy(name), env, seed)
    assert row["coverage_rate"] == 1.0 and row["terminated"], row


@pytest.mark.parametrize("name", TEAM_WALKERS)
def test_team_walkers_see_only_the_known_map(name: str) -> None:
    """Every step, the graph a team walker routes and divides on is the team's known map (its
    free cells: the cells not known to be obstacles), rebuilt as obstacles are sensed."""
    env = grid_coverage_v0.parallel_env(generator="rooms-12-12-4", n_robots=3, sensing_radius=1)
    env.reset(seed=3)
    policy = make_policy(name)
    policy.reset(env, seed=3)
    known_map = env.core.known_map
    assert known_map is not None
    sizes = set()
    while env.agents:
        actions = policy.act(None, None)
        believed_free = ~known_map.known_obstacles(0)
        assert np.array_equal(policy._cell_of, np.flatnonzero(believed_free.ravel()))  # type: ignore[attr-defined]
        assert policy._states.shape[0] == 4 * int(believed_free.sum())  # type: ignore[attr-defined]
        sizes.add(int(believed_free.sum()))
        env.step(actions)
    assert len(sizes) > 1  # obstacles were sensed on the way and the graph followed


@pytest.mark.parametrize("name", TEAM_WALKERS)
def test_team_walkers_need_a_shared_map(name: str) -> None:
    env = grid_coverage_v0.parallel_env(map="paper-a", n_robots=2, sensing_radius=2, shared_map=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shared_map=True"):
        make_policy(name).reset(env, seed=0)


@pytest.mark.parametrize("family", ["maze-16-16-2", "rooms-16-16-5", "blobs-16-16-12"])
def test_greedy_with_sensing_radius_1_or_more_walks_as_on_the_known_map(family: str) -> None:
    """The nearest uncovered cell is always a known one (R >= 1: every cell next to a covered cell is
    known, so a known uncovered cell lies before any unknown one), and its shortest route never
    enters an unknown cell: the frontier greedy makes the known-map greedy's moves."""
    walks = []
    for radius in (None, 1, 3):
        env = grid_coverage_v0.parallel_env(generator=family, n_robots=3, sensing_radius=radius)
        run_episode(make_policy("greedy"), env, 7)
        walks.append(env.trajectories)
    assert walks[0] == walks[1] == walks[2]
