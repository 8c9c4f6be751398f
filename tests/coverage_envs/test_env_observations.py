"""The optional observation channels (``work_distance``, ``pooled_scales``, ``teammates``,
``teammates_ahead``, ``last_blocked``) against brute-force recomputations from the core's state, on random
non-square maps, and the round trip of the observation keywords through a plain dict."""

from __future__ import annotations

import json
from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coverage_envs import EnvConfig, GridMap, grid_coverage_v0
from coverage_envs.coverage_core import CoverageCore, observation_channels
from coverage_envs.observation_features import box_counts, distance_to_sources

EXTRAS = {
    "work_distance": True,
    "pooled_scales": (3, 5),
    "teammates": True,
    "teammates_ahead": True,
    "last_blocked": True,
}


def _bfs(free: np.ndarray, sources: list[tuple[int, int]]) -> dict[tuple[int, int], int]:
    rows, cols = free.shape
    dist = dict.fromkeys(sources, 0)
    queue = deque(sources)
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((-1, 0), (0, -1), (1, 0), (0, 1)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < rows and 0 <= nc < cols and free[nr, nc] and (nr, nc) not in dist:
                dist[(nr, nc)] = dist[(r, c)] + 1
                queue.append((nr, nc))
    return dist


def _expected(core: CoverageCore, blocked: np.ndarray) -> np.ndarray:
    """The extra channels recomputed cell by cell from the public state of ``core``."""
    grid = core.grid_map
    rows, cols = grid.shape
    free, covered = grid.free, core.covered
    uncovered = grid.reachable_mask(core.starts) & ~covered
    dist = _bfs(free, [(int(r), int(c)) for r, c in zip(*np.nonzero(uncovered))])
    r, w, n = core.radius, core.window, core.n_robots
    positions = [tuple(p) for p in core.positions.tolist()]
    headings = core.headings.tolist()
    norm = rows + cols
    planes: list[np.ndarray] = []
    for me, (row, col) in enumerate(positions):
        work = np.ones((w, w))
        for i in range(w):
            for j in range(w):
                cell = (row + i - r, col + j - r)
                if cell in dist and free[cell]:
                    work[i, j] = min(dist[cell], norm) / norm
        channels = [work]
        for s in core.config.pooled_scales:
            pooled = np.zeros((3, w, w))
            for i in range(w):
                for j in range(w):
                    for a in range(-(s // 2), s // 2 + 1):
                        for b in range(-(s // 2), s // 2 + 1):
                            cr, cc = row + s * (i - r) + a, col + s * (j - r) + b
                            inside = 0 <= cr < rows and 0 <= cc < cols
                            pooled[0, i, j] += not inside or grid.obstacles[cr, cc]
                            pooled[1, i, j] += inside and uncovered[cr, cc]
                            pooled[2, i, j] += any(k != me and positions[k] == (cr, cc) for k in range(n))
            channels.extend(pooled / (s * s))
        mates = np.zeros((5, w, w))
        for k, (orow, ocol) in enumerate(positions):
            if k != me:
                i, j = min(max(orow - row, -r), r) + r, min(max(ocol - col, -r), r) + r
                mates[0, i, j] += 1
                if headings[k]:
                    mates[headings[k], i, j] += 1
        channels.extend(mates / max(n - 1, 1))
        ahead = np.zeros((w, w))
        for orow, ocol in positions[:me]:  # the robots of a lower index
            ahead[min(max(orow - row, -r), r) + r, min(max(ocol - col, -r), r) + r] += 1
        channels.append(ahead / max(n - 1, 1))
        channels.append(np.full((w, w), float(blocked[me])))
        planes.append(np.stack(channels))
    return np.stack(planes)


@st.composite
def _episode(draw: st.DrawFn) -> tuple[GridMap, int, int, int, list[list[int]]]:
    rows = draw(st.integers(3, 9))
    cols = draw(st.integers(3, 11).filter(lambda c: c != rows))
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    obstacles = rng.random((rows, cols)) < draw(st.sampled_from([0.0, 0.15, 0.3]))
    if obstacles.all():
        obstacles[0, 0] = False
    grid = GridMap(obstacles)
    n_robots = draw(st.integers(1, min(6, grid.n_free)))
    radius = draw(st.integers(1, 3))
    actions = draw(st.lists(st.lists(st.integers(0, 4), min_size=n_robots, max_size=n_robots), max_size=12))
    return grid, n_robots, radius, seed, actions


@settings(max_examples=40, deadline=None)
@given(_episode())
def test_extra_channels_match_a_brute_force_recomputation(case: tuple[GridMap, int, int, int, list[list[int]]]) -> None:
    grid, n_robots, radius, seed, actions = case
    config = EnvConfig(map=grid, n_robots=n_robots, starts="random", view_radius=radius, **EXTRAS)
    plain = CoverageCore(EnvConfig(map=grid, n_robots=n_robots, starts="random", view_radius=radius))
    core = CoverageCore(config)
    starts = [tuple(c) for c in np.argwhere(grid.free)[np.random.default_rng(seed).permutation(grid.n_free)[:n_robots]]]
    core.reset(grid, starts)
    plain.reset(grid, starts)
    blocked = np.zeros(n_robots, dtype=bool)
    for step in [None, *actions]:
        if step is not None:
            if core.done:
                break
            result = core.step(np.array(step))
            plain.step(np.array(step))
            blocked = result.blocked
        obs = core.observations()
        base = plain.n_channels
        np.testing.assert_array_equal(obs[:, :base], plain.observations())  # the old channels are untouched
        np.testing.assert_allclose(obs[:, base:], _expected(core, blocked), rtol=0, atol=1e-6)


def test_channel_names_and_order() -> None:
    names = observation_channels(EnvConfig(**EXTRAS))
    assert names[11:] == (
        "work_distance",
        "pooled3_obstacle",
        "pooled3_uncovered",
        "pooled3_robots",
        "pooled5_obstacle",
        "pooled5_uncovered",
        "pooled5_robots",
        "teammates",
        "teammate_heading_up",
        "teammate_heading_left",
        "teammate_heading_down",
        "teammate_heading_right",
        "teammates_ahead",
        "last_move_blocked",
    )
    env = grid_coverage_v0.parallel_env(map="room-32-32-4", n_robots=2, **EXTRAS)
    obs, _ = env.reset(seed=0)
    assert obs["robot_0"].shape == (25, 11, 11) == env.observation_space("robot_0").shape
    assert env.observation_space("robot_0").contains(obs["robot_0"])


def test_defaults_add_no_channel() -> None:
    assert len(observation_channels(EnvConfig())) == 11
    assert len(observation_channels(EnvConfig(global_context=False))) == 7


@given(st.integers(0, 2**16), st.integers(1, 4))
@settings(max_examples=30, deadline=None)
def test_box_counts_and_distances_match_loops(seed: int, half: int) -> None:
    rng = np.random.default_rng(seed)
    mask = rng.random((rng.integers(1, 9), rng.integers(1, 9))) < 0.4
    counts = box_counts(mask, half)
    for (i, j), value in np.ndenumerate(counts):
        assert value == mask[max(i - half, 0) : i + half + 1, max(j - half, 0) : j + half + 1].sum()
    free = np.pad(~mask, 1, constant_values=False)
    cols = free.shape[1]
    sources = np.flatnonzero(free.ravel() & (rng.random(free.size) < 0.2))
    dist = distance_to_sources(free.ravel(), sources, np.array([-cols, -1, cols, 1]))
    brute = _bfs(free, [divmod(int(s), cols) for s in sources])
    for flat, value in enumerate(dist.tolist()):
        assert value == brute.get(divmod(flat, cols), -1)


def test_observation_kwargs_round_trip_through_json() -> None:
    config = EnvConfig(view_radius=4, global_context=False, **EXTRAS, obs_layout="channels_last")
    stored = json.loads(json.dumps(config.observation_kwargs()))
    assert stored == {
        "view_radius": 4,
        "global_context": False,
        "work_distance": True,
        "work_relative": False,
        "region_distance": False,
        "pooled_scales": [3, 5],
        "teammates": True,
        "teammates_ahead": True,
        "last_blocked": True,
        "obs_layout": "channels_last",
        "action_mask_in_obs": False,
        "sensing_radius": None,
    }
    again = EnvConfig(map="paper-d", **stored)
    assert again.observation_kwargs() == stored
    assert observation_channels(again) == observation_channels(config)
    env = grid_coverage_v0.parallel_env(map="paper-d", **stored)
    assert env.core.channels == observation_channels(config)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"pooled_scales": (4,)}, "pooled_scales must be odd"),
        ({"pooled_scales": (1,)}, "pooled_scales must be at least 3"),
        ({"pooled_scales": (3, 3)}, "at most 4 distinct"),
        ({"pooled_scales": 3}, "pooled_scales must be a tuple"),
        ({"pooled_scales": (3, 5, 7, 9, 11)}, "at most 4 distinct"),
        ({"work_distance": 1}, "work_distance must be True or False"),
        ({"obs_layout": "nhwc"}, "unknown obs_layout 'nhwc'"),
        ({"map": "paper-d", "pooled_scales": (99,)}, "a block of 99 is larger than"),
    ],
)
def test_bad_observation_keywords_are_named(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        grid_coverage_v0.parallel_env(**kwargs)


def test_teammates_ahead_alone_holds_the_robots_of_a_lower_index() -> None:
    env = grid_coverage_v0.parallel_env(map="room-32-32-4", n_robots=3, teammates_ahead=True, view_radius=32)
    obs, _ = env.reset(seed=3)
    assert env.core.channels[-1] == "teammates_ahead" and len(env.core.channels) == 12
    ahead = [obs[f"robot_{i}"][-1] for i in range(3)]
    assert ahead[0].sum() == 0 and ahead[1].sum() == pytest.approx(0.5) and ahead[2].sum() == pytest.approx(1.0)
    positions = env.core.positions
    for i in (1, 2):
        for k in range(i):  # robot k is drawn at its offset from robot i (the window is wide enough here)
            offset = positions[k] - positions[i] + 32
            assert ahead[i][offset[0], offset[1]] >= 0.5
