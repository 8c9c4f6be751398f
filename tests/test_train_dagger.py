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
    recipe.main(["--smoke", "--out", str(out), "--minutes", "1", "--keep-rounds"])
    names = ("model.zip", "round-0.zip", "round-1.zip", "progress.csv", "learning_curve.png", "recipe.md")
    for name in (*names, "recipe.json"):
        assert (out / name).is_file(), name
    meta, _, _ = read_model(out / "model.zip")
    assert meta["observation"]["work_distance"] and meta["observation"]["teammates"]
    # Scored on the default observation: the policy builds its own from the stored settings.
    rows = evaluate([f"mappo:{out / 'model.zip'}"], ["gen:random-8-8-10"], [2], [10_600_000], {"max_cycles": 40})
    assert 0 < rows[0]["coverage_rate"] <= 1
    policy = make_policy(f"mappo:{out / 'model.zip'}")
    again = evaluate([policy], ["gen:random-8-8-10"], [2], [10_600_000], {"max_cycles": 40})
    assert again[0]["makespan"] == rows[0]["makespan"]


def test_replan_teacher_with_a_bound_ends_a_student_episode_early() -> None:
    from train.bc import collect
    from train.vec_env import MapSource

    class Wanderer:
        """Always the last allowed move: leaves any plan at once."""

        def reset(self, env: object, seed: int | None = None) -> None:
            self.env = env

        def act(self, observations: dict, infos: dict) -> dict:
            return {a: int(np.flatnonzero(infos[a]["action_mask"])[-1]) for a in observations}

    data = collect(
        "replan", MapSource("generator", "random-6-6-10"), 2, [DAGGER_SEED_OFFSET], {"max_cycles": 200},
        student=Wanderer(), teacher_options={"max_replans": 3},
    )  # fmt: skip
    assert data.episodes == 1 and 0 < len(data) <= 2 * 3 and data.coverage < 1.0


def test_recipe_training_seeds_are_disjoint_from_the_suites() -> None:
    from baselines.suites import HELDOUT_SEEDS, VALIDATION_SEEDS
    from train.dagger import CURVE_SEEDS

    config = DaggerConfig(out=Path("unused"))
    last = DAGGER_SEED_OFFSET + 10_000 * config.seed + config.episodes + config.dagger_rounds * config.dagger_episodes
    training = range(DAGGER_SEED_OFFSET, last)
    for reserved in (HELDOUT_SEEDS, VALIDATION_SEEDS):
        assert training.stop <= reserved.start or training.start >= reserved.stop
    assert config.episodes + 12 * config.dagger_episodes < 10_000  # the recipe's most rounds stay in its seed's block
    # The learning-curve episodes are validation seeds, past those of the validation suites.
    from baselines.suites import SUITES

    suite_seeds = {seed for name in ("validation-16", "validation-32") for *_, seed in SUITES[name].episodes()}
    assert CURVE_SEEDS in VALIDATION_SEEDS and CURVE_SEEDS > max(suite_seeds)


def test_mappo_recipe_fine_tunes_a_dagger_model(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / "benchmarks"))
    dagger = importlib.import_module("train_dagger_recipe")
    mappo = importlib.import_module("train_mappo_recipe")
    dagger.main(["--smoke", "--out", str(tmp_path / "dagger")])
    out = tmp_path / "ft"
    mappo.main([
        "--variant", "finetune", "--init-from", str(tmp_path / "dagger" / "model.zip"), "--out", str(out),
        "--minutes", "0.2", "--generator", "random-8-8-10", "--robots", "3", "--max-cycles", "30",
        "--eval-episodes", "1", "--final-episodes", "1", "--references", "greedy", "--n-envs", "2",
        "--n-steps", "16", "--timesteps", "96",
    ])  # fmt: skip
    meta, _, _ = read_model(out / "model.zip")
    assert meta["observation"]["work_distance"] and meta["observation"]["last_blocked"]
    assert "MAPPO fine-tuning" in (out / "recipe.md").read_text()
    with pytest.raises(SystemExit):
        mappo.parse_args(["--variant", "finetune"])
