"""sensing_radius / shared_map: what the robots know is exactly what they have sensed."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_env_golden import PARALLEL, _stored, parallel_episode_hash

from coverage_envs import grid_coverage_v0
from coverage_envs.observation_features import ExtraChannels

SETTINGS = settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


def _window_union(history: np.ndarray, shape: tuple[int, int], radius: int) -> np.ndarray:
    """``(n, rows, cols)``: per robot, the union of its sensing windows over ``history``."""
    rows, cols = np.indices(shape)
    union = np.zeros((history.shape[1], *shape), dtype=bool)
    for step in history:
        for robot, (r, c) in enumerate(step):
            union[robot] |= (np.abs(rows - r) <= radius) & (np.abs(cols - c) <= radius)
    return union


@given(
    seed=st.integers(0, 10_000),
    radius=st.integers(0, 4),
    shared=st.booleans(),
    n_robots=st.integers(1, 4),
    steps=st.integers(0, 30),
)
@SETTINGS
def test_known_cells_are_the_union_of_the_sensed_windows(
    seed: int, radius: int, shared: bool, n_robots: int, steps: int
) -> None:
    env = grid_coverage_v0.parallel_env(
        generator="random-12-12-20", n_robots=n_robots, sensing_radius=radius, shared_map=shared, view_radius=3
    )
    rng = np.random.default_rng(seed)
    _, infos = env.reset(seed=seed)
    for _ in range(steps):
        if not env.agents:
            break
        actions = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}
        _, _, _, _, infos = env.step(actions)
    core = env.core
    assert core.known_map is not None
    union = _window_union(core.history, core.grid_map.shape, radius)
    if shared:
        union[:] = union.any(axis=0)
    known = core.known_map.known[core.known_map.map_of]
    np.testing.assert_array_equal(known, union)  # never a cell outside the windows, every cell in them
    obstacles = core.grid_map.obstacles
    assert not (core.known_map.known_obstacles(0) & ~obstacles).any()  # known obstacles are true ones
    if env.agents:
        assert [infos[a]["known_cells"] for a in env.agents] == union.sum(axis=(1, 2)).tolist()
    # The observation windows show the known obstacles and the unknown cells, nothing else.
    r = core.radius
    padded_obstacles = np.pad(obstacles, r, constant_values=True)
    padded_known = np.pad(known, ((0, 0), (r, r), (r, r)), constant_values=True)
    for robot, (row, col) in enumerate(core.positions):
        view = core.observations()[robot]
        window = (slice(row, row + 2 * r + 1), slice(col, col + 2 * r + 1))
        np.testing.assert_array_equal(view[-1], ~padded_known[robot][window])
        np.testing.assert_array_equal(view[0], padded_obstacles[window] & padded_known[robot][window])


def test_frontier_cells_are_known_free_cells_next_to_unknown_ones() -> None:
    env = grid_coverage_v0.parallel_env(map="room-32-32-4", n_robots=2, sensing_radius=2)
    _, infos = env.reset(seed=3)
    known = env.core.known_map.known[0]  # type: ignore[union-attr]
    free = ~env.core.grid_map.obstacles
    rows, cols = known.shape
    expected = 0
    for r in range(rows):
        for c in range(cols):
            if known[r, c] and free[r, c]:
                near = [(r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)]
                expected += any(0 <= a < rows and 0 <= b < cols and not known[a, b] for a, b in near)
    assert infos["robot_0"]["frontier_cells"] == expected > 0


@pytest.mark.parametrize("name", ["non-square-3-random", "gen-16-5", "room-4-r3-local"])
def test_sensing_radius_none_is_the_golden_episode(name: str) -> None:
    spec = {**PARALLEL[name], "sensing_radius": None, "shared_map": True}
    assert parallel_episode_hash(spec) == _stored()[name]


def test_the_score_does_not_depend_on_sensing() -> None:
    """The same actions give the same rewards, episode end and metrics with and without sensing."""
    runs = []
    for radius in (None, 1):
        env = grid_coverage_v0.parallel_env(map="paper-a", n_robots=2, sensing_radius=radius, max_cycles=300)
        rng = np.random.default_rng(0)
        _, infos = env.reset(seed=1)
        trace = []
        while env.agents:
            actions = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}
            _, rewards, terms, truncs, infos = env.step(actions)
            trace.append((rewards, terms, truncs))
        runs.append((trace, infos["robot_0"]["metrics"]))
    assert runs[0] == runs[1]


def test_gym_env_takes_the_keywords() -> None:
    env = gym.make("GridCoverage-v0", n_robots=2, sensing_radius=3, shared_map=False, flatten_obs=False)
    observation, info = env.reset(seed=0)
    assert observation.shape[1] == len(env.unwrapped.core.channels)  # type: ignore[attr-defined]
    assert env.unwrapped.core.channels[-1] == "unknown"  # type: ignore[attr-defined]
    assert info["known_cells"].shape == (2,) and (info["frontier_cells"] >= 0).all()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sensing_radius": -1}, "sensing_radius"),
        ({"sensing_radius": 1.5}, "sensing_radius"),
        ({"sensing_radius": True}, "sensing_radius"),
        ({"sensing_radius": 2, "shared_map": 1}, "shared_map"),
    ],
)
def test_bad_sensing_values_name_the_keyword(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        grid_coverage_v0.parallel_env(map="paper-a", **kwargs)


def test_no_sensing_keeps_the_channels_and_infos() -> None:
    env = grid_coverage_v0.parallel_env(map="paper-a", n_robots=2)
    _, infos = env.reset(seed=0)
    assert "unknown" not in env.core.channels and env.core.known_map is None
    assert "known_cells" not in infos["robot_0"]


WHOLE_MAP_CHANNELS = {"work_distance": True, "work_relative": True, "region_distance": True, "pooled_scales": (3,)}


def _random_play(env: object, seed: int, steps: int) -> list[dict[str, np.ndarray]]:
    """The observations of ``steps`` random masked steps after ``reset(seed)``."""
    rng = np.random.default_rng(seed)
    observations, infos = env.reset(seed=seed)  # type: ignore[attr-defined]
    seen = [observations]
    for _ in range(steps):
        if not env.agents:  # type: ignore[attr-defined]
            break
        actions = {a: int(rng.choice(np.flatnonzero(infos[a]["action_mask"]))) for a in env.agents}  # type: ignore[attr-defined]
        observations, _, _, _, infos = env.step(actions)  # type: ignore[attr-defined]
        seen.append(observations)
    return seen


@given(seed=st.integers(0, 10_000), shared=st.booleans(), n_robots=st.integers(1, 3), steps=st.integers(0, 25))
@SETTINGS
def test_whole_map_channels_of_a_fully_sensed_map_are_the_known_map_ones(
    seed: int, shared: bool, n_robots: int, steps: int
) -> None:
    """A radius that senses the whole map from any cell: every channel but ``unknown`` is the
    known-map env's (the known-map channels are the same computation on the believed map)."""
    kwargs = {"generator": "rooms-12-12-3", "n_robots": n_robots, "view_radius": 3, "teammates": True}
    known = grid_coverage_v0.parallel_env(**kwargs, **WHOLE_MAP_CHANNELS)
    sensed = grid_coverage_v0.parallel_env(**kwargs, **WHOLE_MAP_CHANNELS, sensing_radius=12, shared_map=shared)
    for plain, with_sensing in zip(_random_play(known, seed, steps), _random_play(sensed, seed, steps), strict=True):
        for agent, observation in plain.items():
            np.testing.assert_array_equal(with_sensing[agent][:-1], observation)


def _sensed_play(
    generator: str, n_robots: int, radius: int, shared: bool, seed: int, steps: int, **channels: object
) -> tuple[Any, dict[str, np.ndarray]]:
    """An env of ``generator`` sensed with ``radius`` and its last observations after
    ``steps`` random steps (window radius 3)."""
    env = grid_coverage_v0.parallel_env(
        generator=generator, n_robots=n_robots, view_radius=3, sensing_radius=radius, shared_map=shared, **channels
    )
    return env, _random_play(env, seed, steps)[-1]


def _bfs(free: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Reference BFS steps from the ``sources`` over ``free`` cells (-1 unreached)."""
    dist = np.full(free.shape, -1, dtype=np.int64)
    frontier = [tuple(cell) for cell in np.argwhere(sources & free)]
    for cell in frontier:
        dist[cell] = 0
    while frontier:
        grown = []
        for r, c in frontier:
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                q = (r + dr, c + dc)
                if 0 <= q[0] < free.shape[0] and 0 <= q[1] < free.shape[1] and free[q] and dist[q] < 0:
                    dist[q] = dist[r, c] + 1
                    grown.append(q)
        frontier = grown
    return dist


@given(seed=st.integers(0, 10_000), radius=st.integers(1, 3), shared=st.booleans(), steps=st.integers(0, 30))
@SETTINGS
def test_work_distance_runs_through_unknown_cells_as_free(seed: int, radius: int, shared: bool, steps: int) -> None:
    """``work_distance`` on a sensed map is the BFS distance over the cells not known to be
    obstacles, to the uncovered ones reachable from the starts that way (a reference BFS)."""
    env, observations = _sensed_play("random-12-12-20", 2, radius, shared, seed, steps, work_distance=True)
    if not env.agents:
        return
    core = env.core
    assert core.known_map is not None
    channel = core.channels.index("work_distance")
    rows, cols = core.grid_map.shape
    r = core.radius
    starts = np.zeros((rows, cols), dtype=bool)
    for row, col in core.starts:
        starts[row, col] = True
    for robot, agent in enumerate(env.agents):
        believed_free = ~core.known_map.known_obstacles(int(core.known_map.map_of[robot]))
        reachable = _bfs(believed_free, starts) >= 0
        dist = _bfs(believed_free, reachable & ~core.covered)
        expected = np.ones((rows + 2 * r, cols + 2 * r))
        inside = np.where(dist >= 0, np.minimum(dist, rows + cols) / (rows + cols), 1.0)
        expected[r : r + rows, r : r + cols] = inside
        row, col = core.positions[robot]
        window = expected[row : row + 2 * r + 1, col : col + 2 * r + 1]
        np.testing.assert_allclose(observations[agent][channel], window, atol=1e-6)


@given(seed=st.integers(0, 10_000), radius=st.integers(1, 3), shared=st.booleans(), steps=st.integers(0, 30))
@SETTINGS
def test_whole_map_channels_kept_up_to_date_equal_ones_made_afresh(
    seed: int, radius: int, shared: bool, steps: int
) -> None:
    """The channels a sensed episode keeps up to date (rebuilt as obstacles are sensed, counts
    lowered as cells are covered) equal the ones made from scratch on the same state."""
    channels = {"teammates": True, **WHOLE_MAP_CHANNELS}
    env, observations = _sensed_play("rooms-12-12-3", 3, radius, shared, seed, steps, **channels)
    if not env.agents:
        return
    core = env.core
    assert core._extras is not None
    fresh = ExtraChannels(core.config)
    fresh.reset(core)
    out = np.zeros((core.n_robots, len(fresh.names), core.window, core.window), dtype=np.float32)
    fresh.fill(core, out)
    start = core.channels.index(fresh.names[0])
    for robot, agent in enumerate(env.agents):
        np.testing.assert_allclose(observations[agent][start : start + len(fresh.names)], out[robot], atol=1e-6)
