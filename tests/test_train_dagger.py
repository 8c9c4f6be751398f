"""DAgger teachers and recipe: the replanning teacher labels any state with the first move of a
replan and plans only when the state leaves its plan; the recipe entry point trains, saves a model
that carries its observation settings, reloads and evaluates (a smoke run)."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from baselines.evaluation import evaluate
from baselines.registry import make_policy
from coverage_envs import GridMap
from coverage_envs.actions import ACTION_DELTAS
from coverage_envs.grid_coverage_v0 import parallel_env
from planners.replan import replan
from train.dagger import DAGGER_SEED_OFFSET, DaggerConfig, collect_mixture
from train.mappo_policy import read_model
from train.teachers import ReplanTeacher

ROOM = GridMap(np.array([[c == "#" for c in row] for row in ["......", ".##...", "......", "...#..", "......"]]))


def _env() -> object:
    return parallel_env(map=ROOM, n_robots=2, starts=[(0, 0), (4, 5)], max_cycles=200)


def test_replan_teacher_drives_its_plan_to_completion_with_one_plan() -> None:
    env = _env()
    teacher = ReplanTeacher()
    observations, infos = env.reset(seed=0)
    teacher.reset(env, seed=0)
    while env.agents:
        observations, _, _, _, infos = env.step(teacher.act(observations, infos))
    metrics = next(info["metrics"] for info in infos.values())
    assert metrics["coverage_rate"] == 1.0
    assert teacher.replans == 1


def test_replan_teacher_labels_a_state_off_its_plan_with_the_first_move_of_a_replan() -> None:
    env = _env()
    teacher = ReplanTeacher()
    observations, infos = env.reset(seed=0)
    teacher.reset(env, seed=0)
    first = teacher.act(observations, infos)
    # Drive the robots elsewhere: the opposite of the teacher's first moves where allowed.
    masks = {agent: infos[agent]["action_mask"] for agent in first}
    detour = {agent: next(a for a in (3, 4, 1, 2) if masks[agent][a] and a != first[agent]) for agent in first}
    observations, _, _, _, infos = env.step(detour)
    labels = teacher.act(observations, infos)
    assert teacher.replans == 2
    expected = replan(
        ROOM, env.positions.tolist(), env.covered, headings=[int(h) for h in env.core.headings], method="expert"
    )
    for i, agent in enumerate(env.possible_agents):
        path = expected.robots[i].path
        move = (0, 0) if len(path) < 2 else (path[1][0] - path[0][0], path[1][1] - path[0][1])
        assert tuple(ACTION_DELTAS[labels[agent]]) == move
        assert infos[agent]["action_mask"][labels[agent]]


def test_dagger_config_checks_its_teacher_and_observation() -> None:
    with pytest.raises(ValueError, match="teacher must label any state"):
        DaggerConfig(out=Path("unused"), teacher="expert")
    with pytest.raises(ValueError, match="work_distance must be True or False"):
        DaggerConfig(out=Path("unused"), observation={"work_distance": 1})


def test_mixture_cycles_through_families_and_robot_counts() -> None:
    config = DaggerConfig(out=Path("unused"), families=("random-8-8-10", "rooms-12-12-4"), robots=(2, 3))
    episodes = config.episode_list(6, DAGGER_SEED_OFFSET)
    assert [(f, n) for f, n, _ in episodes[:4]] == [
        ("random-8-8-10", 2), ("random-8-8-10", 3), ("rooms-12-12-4", 2), ("rooms-12-12-4", 3)
    ]  # fmt: skip
    assert [s for *_, s in episodes] == list(range(DAGGER_SEED_OFFSET, DAGGER_SEED_OFFSET + 6))
    data = collect_mixture(config, episodes[:4])
    assert data.episodes == 4 and data.observations.shape[1] == 11 + 1 + 5 + 1
    assert data.masks[np.arange(len(data)), data.actions].all()


def test_recipe_smoke_run_trains_saves_reloads_and_evaluates(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    recipe = importlib.import_module("train_dagger_recipe")
    out = tmp_path / "dagger"
    recipe.main(["--smoke", "--out", str(out), "--minutes", "1"])
    for name in ("model.zip", "progress.csv", "learning_curve.png", "recipe.md", "recipe.json"):
        assert (out / name).is_file(), name
    meta, _, _ = read_model(out / "model.zip")
    assert meta["observation"]["work_distance"] and meta["observation"]["teammates"]
    # Scored on the default observation: the policy builds its own from the stored settings.
    rows = evaluate([f"mappo:{out / 'model.zip'}"], ["gen:random-8-8-10"], [2], [10_600_000], {"max_cycles": 40})
    assert 0 < rows[0]["coverage_rate"] <= 1
    policy = make_policy(f"mappo:{out / 'model.zip'}")
    again = evaluate([policy], ["gen:random-8-8-10"], [2], [10_600_000], {"max_cycles": 40})
    assert again[0]["makespan"] == rows[0]["makespan"]
