"""Models of maps sensed as the robots go: ``train dagger --sensing-radius``, the stored setting,
and a sensed model played at any radius, never on a known map (and the other way round)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from baselines.evaluation import evaluate
from baselines.registry import make_policy
from coverage_envs.env_config import EnvConfig, same_observations
from coverage_envs.grid_coverage_v0 import parallel_env
from train.bc import collect
from train.dagger import DAGGER_SEED_OFFSET, DaggerConfig, collect_mixture
from train.mappo_policy import Actor, EnvObservationStudent, MAPPOPolicy, observation_settings
from train.vec_env import MapSource

SENSED = {"work_distance": True, "work_relative": True, "region_distance": True, "teammates": True}


def _sensed_policy(radius: int = 2) -> MAPPOPolicy:
    settings = observation_settings(EnvConfig(**SENSED, sensing_radius=radius))
    core_channels = len(parallel_env(map="paper-a", n_robots=2, **SENSED, sensing_radius=radius).core.channels)
    return MAPPOPolicy(Actor((core_channels, 11, 11)), settings, name="sensed")


def test_the_sensing_radius_is_an_observation_setting_of_which_only_its_presence_counts() -> None:
    known = observation_settings(EnvConfig(**SENSED))
    two, four = (observation_settings(EnvConfig(**SENSED, sensing_radius=r)) for r in (2, 4))
    assert known["sensing_radius"] is None and two["sensing_radius"] == 2
    assert same_observations(two, four) and not same_observations(known, two)
    assert not same_observations(two, {**four, "teammates": False})


def test_a_sensed_model_plays_at_any_radius_and_shares_the_envs_known_map() -> None:
    policy = _sensed_policy(2)
    for radius, shared in ((2, True), (4, True), (1, False)):
        env = parallel_env(map="paper-a", n_robots=2, sensing_radius=radius, shared_map=shared, max_cycles=30)
        observations, _ = env.reset(seed=0)
        policy.reset(env, seed=0)
        for _ in range(5):
            actions = policy.act(observations, None)  # the mirror has replayed the env's last step
            mirror = policy.mirror
            assert mirror is not None and mirror.known_map is not None
            assert mirror.config.sensing_radius == radius and mirror.config.shared_map == shared
            np.testing.assert_array_equal(mirror.known_map.known, env.core.known_map.known)
            observations, *_ = env.step(actions)


@pytest.mark.parametrize(
    ("model", "env_kwargs", "message"),
    [
        ("sensed", {}, "trained on sensed maps .* the env knows the map"),
        ("learned", {"sensing_radius": 2}, "trained on known maps .* senses the map"),
    ],
)
def test_a_model_and_an_env_that_differ_in_sensing_are_refused_naming_it(
    model: str, env_kwargs: dict[str, object], message: str
) -> None:
    policy = _sensed_policy() if model == "sensed" else make_policy("learned")
    env = parallel_env(map="paper-a", n_robots=2, **env_kwargs)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        policy.reset(env, seed=0)


def test_dagger_sensing_radii_cycle_the_episodes_and_label_sensed_states() -> None:
    config = DaggerConfig(
        out=Path("unused"), families=("random-8-8-10",), robot_counts=(2,), teacher="greedy-corridor",
        observation=dict(SENSED), sensing_radii=(2, 4), env_kwargs={"max_cycles": 40},
    )  # fmt: skip
    episodes = config.episode_list(4, DAGGER_SEED_OFFSET)
    assert [f for f, _, _ in episodes] == ["sensed-2:random-8-8-10", "sensed-4:random-8-8-10"] * 2
    assert config.observation_settings()["sensing_radius"] == 2
    data = collect_mixture(config, episodes[:2])
    actor = config.initial_actor()
    assert data.observations.shape[1:] == actor.obs_shape  # the unknown channel included
    student = EnvObservationStudent(actor, config.observation_settings(), deterministic=False)
    again = collect("greedy-corridor", MapSource("generator", "random-8-8-10"), 2, [DAGGER_SEED_OFFSET],
                    {**SENSED, "sensing_radius": 4, "max_cycles": 40}, student=student)  # fmt: skip
    assert len(again) > 0  # a student of radius 2 drives a radius-4 episode


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"sensing_radii": (0,)}, "sensing_radii"),
        ({"sensing_radii": (2.0,)}, "sensing_radii"),
        ({"observation": {"sensing_radius": 2}}, "sensing_radii"),
        ({"env_kwargs": {"shared_map": False}}, "sensing_radii"),
        ({"sensing_radii": (2,), "second_teacher": "greedy-rollout"}, "second teacher"),
    ],
)
def test_dagger_config_refuses_bad_sensing_naming_it(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        DaggerConfig(out=Path("unused"), **kwargs)  # type: ignore[arg-type]


def test_a_sensed_model_is_evaluated_on_sensed_entries() -> None:
    policy = _sensed_policy(2)
    rows = evaluate([policy], ["sensed-3:gen:random-8-8-10"], [2], [10_600_000], {"max_cycles": 30})
    assert rows[0]["map"] == "sensed-3:gen:random-8-8-10" and 0 < rows[0]["coverage_rate"] <= 1
