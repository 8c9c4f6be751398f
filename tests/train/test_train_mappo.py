"""MAPPO: masking, the centralised critic's input, GAE, value normalisation, determinism,
save / reload, fine-tuning from an SB3 (BC) zip, and a smoke run that trains, saves and evaluates."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

import torch

from baselines.evaluation import evaluate
from baselines.registry import make_policy
from coverage_envs.grid_coverage_v0 import parallel_env
from train.config import parse_curriculum
from train.mappo import train_mappo
from train.mappo_config import VALIDATION_SEED_OFFSET, MAPPOConfig
from train.mappo_critic import CRITIC_CHANNELS, CentralCritic, ValueNorm, critic_inputs, gae, masked_entropy
from train.mappo_policy import (
    Actor,
    MAPPOPolicy,
    actor_from_sb3_zip,
    check_acting,
    load_policy,
    observation_settings,
    read_model,
    with_acting,
)
from train.mappo_trainer import Trainer
from train.vec_env import MapSource

SMALL = MapSource("generator", "random-8-8-10")
FAST_ENV = {"max_cycles": 40}


def _config(out: Path, **overrides: object) -> MAPPOConfig:
    options: dict[str, object] = {
        "source": SMALL,
        "n_robots": 2,
        "timesteps": 256,
        "out": out,
        "n_envs": 2,
        "arch": "mlp",
        "env_kwargs": dict(FAST_ENV),
        "n_steps": 32,
        "n_minibatches": 2,
        "n_epochs": 2,
        "eval_freq": 0,
        "eval_episodes": 1,
        "final_eval_episodes": 1,
        "progress": False,
        "references": (),
    }
    options.update(overrides)
    return MAPPOConfig(**options)  # type: ignore[arg-type]


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from(["cnn", "mlp"]))
def test_masked_actions_are_never_drawn_and_the_entropy_gradient_is_finite(seed: int, arch: str) -> None:
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    actor = Actor((11, 5, 5), arch, features_dim=16, hidden=16)
    obs = torch.as_tensor(rng.random((64, 11, 5, 5), dtype=np.float32))
    masks = rng.random((64, 5)) < 0.5
    masks[:, 0] = True  # staying is always allowed
    logits = actor(obs, torch.as_tensor(masks))
    assert torch.isneginf(logits[torch.as_tensor(~masks)]).all()
    probs = torch.softmax(logits, dim=1)
    drawn = torch.multinomial(probs, 50, replacement=True, generator=torch.Generator().manual_seed(seed))
    assert masks[np.arange(64)[:, None], drawn.numpy()].all()
    entropy = masked_entropy(logits)
    entropy.mean().backward()
    assert torch.isfinite(entropy).all()
    assert all(torch.isfinite(p.grad).all() for p in actor.parameters() if p.grad is not None)
    # The entropy of the allowed actions only: log(k) for a uniform choice among k of them.
    uniform = torch.zeros(64, 5).masked_fill(torch.as_tensor(~masks), -float("inf"))
    np.testing.assert_allclose(masked_entropy(uniform).numpy(), np.log(masks.sum(axis=1)), rtol=1e-5)


def test_rollout_actions_respect_the_masks_and_the_critic_sees_the_state(tmp_path: Path) -> None:
    trainer = Trainer(_config(tmp_path, n_envs=3, n_robots=3, n_steps=40))
    core = trainer.copies.cores[1]
    expected_state, expected_pos = core.state(), core.positions
    expected_share = core.steps / core.max_cycles
    batch = trainer.rollout()
    taken = batch["masks"][np.arange(40)[:, None], np.arange(9)[None, :], batch["actions"]]
    assert taken.all()
    # The critic's input at step 0 of copy 1 is that copy's state(), each robot's own cell, the time.
    inputs = critic_inputs(batch["states"][0], batch["positions"][0], batch["elapsed"][0], trainer.copies.owner)
    assert inputs.shape == (9, CRITIC_CHANNELS, 8, 8)
    inputs = inputs.reshape(3, 3, CRITIC_CHANNELS, 8, 8)
    for robot in range(3):
        planes = inputs[1, robot]
        np.testing.assert_array_equal(planes[:3], expected_state)
        own = np.zeros((8, 8), dtype=np.float32)
        own[tuple(expected_pos[robot])] = 1.0
        np.testing.assert_array_equal(planes[3], own)
        assert (planes[4] == np.float32(expected_share)).all()
    # ... and its value depends on the covered cells.
    critic = CentralCritic()
    changed = inputs[1].copy()
    changed[:, 1] = 1.0 - changed[:, 1]
    with torch.no_grad():
        assert not torch.allclose(critic(torch.as_tensor(inputs[1])), critic(torch.as_tensor(changed)))


def test_mixture_of_families_and_team_sizes(tmp_path: Path) -> None:
    """Copies with 1, 2 and 3 robots on maps of two families: one agent per robot, the masks
    kept, each agent's critic input its copy's state and own cell, the shaped reward reaches the
    rollout, and validation plays every family x team size."""
    source = MapSource("generator", "random-8-8-10+maze-8-8-2")
    env = {**FAST_ENV, "work_distance": True, "teammates": True, "last_blocked": True, "work_shaping": 0.5}
    config = _config(tmp_path, source=source, robot_counts=(1, 2, 3), n_envs=3, n_steps=40, env_kwargs=env)
    trainer = Trainer(config)
    copies = trainer.copies
    assert [core.n_robots for core in copies.cores] == [1, 2, 3] and copies.n_agents == 6
    assert copies.obs_shape == (18, 11, 11)
    np.testing.assert_array_equal(copies.owner, [0, 1, 1, 2, 2, 2])
    expected = [(core.state(), core.positions.copy(), core.steps / core.max_cycles) for core in copies.cores]
    batch = trainer.rollout()
    assert batch["obs"].shape == (40, 6, 18, 11, 11) and batch["rewards"].shape == (40, 6)
    taken = batch["masks"][np.arange(40)[:, None], np.arange(6)[None, :], batch["actions"]]
    assert taken.all()
    inputs = critic_inputs(batch["states"][0], batch["positions"][0], batch["elapsed"][0], copies.owner)
    for agent, k in enumerate(copies.owner):
        state, positions, share = expected[k]
        np.testing.assert_array_equal(inputs[agent, :3], state)
        robot = agent - int(np.flatnonzero(copies.owner == k)[0])
        assert inputs[agent, 3].sum() == 1 and inputs[agent, 3][tuple(positions[robot])] == 1
        assert (inputs[agent, 4] == np.float32(share)).all()
    # Team reward: the robots of one copy share it; the episode ends of a copy are its agents'.
    for k in range(3):
        block = copies.owner == k
        assert (batch["rewards"][:, block] == batch["rewards"][:, block][:, :1]).all()
        assert (batch["ended"][:, block] == batch["ended"][:, block][:, :1]).all()
    stats = trainer.update(batch)
    assert all(np.isfinite(v) for v in stats.values())
    # Both families are drawn.
    mazes = set()  # a maze-8-8-2 map has 42 obstacle cells, a random-8-8-10 map 6
    for _ in range(10):
        trainer.set_source(source)
        mazes |= {bool(core.grid_map.obstacles.sum() > 20) for core in copies.cores}
    assert mazes == {False, True}
    run = _config(tmp_path / "run", source=source, robot_counts=(1, 2), env_kwargs=env, references=("greedy",))
    result = train_mappo(run)
    assert {(r["map"], r["robots"]) for r in result["rows"]} == {(m, n) for m in source.eval_maps for n in (1, 2)}
    with pytest.raises(ValueError, match="one shape"):
        MapSource("generator", "random-8-8-10+maze-9-9-2")


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_gae_matches_the_sum_of_discounted_td_errors(seed: int) -> None:
    rng = np.random.default_rng(seed)
    steps, envs, n, gamma, lam = 7, 3, 2, 0.9, 0.8
    rewards = rng.normal(size=(steps, envs, n)).astype(np.float32)
    values = rng.normal(size=(steps, envs, n)).astype(np.float32)
    ended = rng.random((steps, envs)) < 0.3
    following = rng.normal(size=(envs, n)).astype(np.float32)
    advantages = gae(rewards, values, ended, following, gamma, lam)
    for t in range(steps):
        for e in range(envs):
            expected = np.zeros(n)
            weight = 1.0
            for u in range(t, steps):
                after = following[e] if u == steps - 1 else values[u + 1, e]
                delta = rewards[u, e] + gamma * after * (not ended[u, e]) - values[u, e]
                expected += weight * delta
                if ended[u, e]:
                    break
                weight *= gamma * lam
            np.testing.assert_allclose(advantages[t, e], expected, rtol=1e-4, atol=1e-4)


def test_value_norm_tracks_the_moments_of_all_batches() -> None:
    norm = ValueNorm()
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, size=size) for size in (10, 100, 7)]
    for batch in batches:
        norm.update(torch.as_tensor(batch, dtype=torch.float32))
    every = np.concatenate(batches)
    assert float(norm.mean) == pytest.approx(every.mean(), rel=1e-4)
    assert float(norm.var) == pytest.approx(every.var(), rel=1e-4)
    x = torch.as_tensor([1.0, 5.0])
    torch.testing.assert_close(norm.denormalize(norm.normalize(x)), x)
    assert "value_norm.mean" in CentralCritic().state_dict()


def test_same_seed_same_weights(tmp_path: Path) -> None:
    def run(seed: int) -> dict[str, torch.Tensor]:
        trainer = Trainer(_config(tmp_path, seed=seed, arch="cnn", n_steps=16))
        for _ in range(2):
            trainer.update(trainer.rollout())
        return {**trainer.actor.state_dict(), **{f"critic.{k}": v for k, v in trainer.critic.state_dict().items()}}

    first, second, other = run(3), run(3), run(4)
    assert first.keys() == second.keys()
    assert all(torch.equal(first[k], second[k]) for k in first)
    assert not all(torch.equal(first[k], other[k]) for k in first)


def test_smoke_run_trains_saves_reloads_and_evaluates(tmp_path: Path) -> None:
    out = tmp_path / "mappo"
    config = _config(
        out,
        arch="cnn",
        timesteps=512,
        eval_freq=256,
        eval_episodes=2,
        final_eval_episodes=2,
        references=("greedy",),
        env_kwargs={**FAST_ENV, "view_radius": 3},
        curriculum=parse_curriculum("random-6-6-10:256,random-8-8-10"),
    )
    result = train_mappo(config)
    for name in ("model.zip", "best_model.zip", "report.md", "learning_curve.png", "config.json", "scores.json"):
        assert (out / name).is_file(), name
    assert (out / "training_curve.png").is_file() or "nan" in (out / "progress.csv").read_text()
    assert [h["timesteps"] for h in result["history"]] == [0, 256, 512]
    assert set(result["final"]) == {"trained", "greedy"}
    assert "| greedy |" in (out / "report.md").read_text()
    progress = (out / "progress.csv").read_text().splitlines()
    assert len(progress) == 1 + 4 and progress[0].startswith("timesteps,")
    assert [int(line.split(",")[2]) for line in progress[1:]] == [0, 0, 1, 1]  # curriculum stage

    # The model file holds plain data: JSON and tensors (loaded with weights_only=True).
    meta, actor, critic_state = read_model(out / "model.zip")
    assert meta["observation"] == observation_settings(result["trainer"].copies.env_config)
    assert meta["observation"]["view_radius"] == 3
    assert critic_state is not None and "value_norm.mean" in critic_state

    # Reloaded, it acts exactly like the trained actor, on the same episodes.
    trained = result["trainer"].policy("trained")
    loaded = load_policy(out / "model.zip", "mappo")
    obs = np.random.default_rng(0).random((6, *actor.obs_shape), dtype=np.float32)
    masks = np.ones((6, 5), dtype=bool)
    np.testing.assert_array_equal(trained.probabilities(obs, masks), loaded.probabilities(obs, masks))
    spec = f"mappo:{out / 'model.zip'}"
    seeds = [VALIDATION_SEED_OFFSET, VALIDATION_SEED_OFFSET + 1]
    rows_trained = evaluate([trained], ["gen:random-8-8-10"], [2], seeds, FAST_ENV)
    # The evaluation env has the default observation (view_radius 5): the policy builds its own.
    rows_loaded = evaluate([spec], ["gen:random-8-8-10"], [2], seeds, FAST_ENV)
    keys = ("coverage_rate", "makespan", "steps", "moves", "turns")
    assert [[r[k] for k in keys] for r in rows_trained] == [[r[k] for k in keys] for r in rows_loaded]
    assert isinstance(make_policy(spec), MAPPOPolicy)
    with pytest.raises(ValueError, match="kind 'mappo'"):
        load_policy(out / "model.zip", "ppo")

    # Fine-tuning from it keeps its actor and critic.
    tuned = Trainer(_config(tmp_path / "tuned", arch="cnn", init_from=out / "model.zip", env_kwargs={"view_radius": 3}))
    for key, value in actor.state_dict().items():
        assert torch.equal(tuned.actor.state_dict()[key], value)
    assert torch.equal(tuned.critic.value_norm.mean, critic_state["value_norm.mean"])


def test_a_sampling_model_acts_by_its_stored_acting_and_repeats_its_episodes(tmp_path: Path) -> None:
    trainer = Trainer(_config(tmp_path, sample_actions=True, temperature=0.5))
    path = trainer.save(tmp_path / "sampling.zip")
    meta, _, _ = read_model(path)
    assert meta["acting"] == {"deterministic": False, "temperature": 0.5, "collision_free": True}
    policy = load_policy(path)
    assert not policy.deterministic and policy.temperature == 0.5
    seeds = [VALIDATION_SEED_OFFSET, VALIDATION_SEED_OFFSET + 1]
    keys = ("coverage_rate", "makespan", "steps", "moves", "turns")
    runs = [evaluate([f"mappo:{path}"], ["gen:random-8-8-10"], [2], seeds, FAST_ENV) for _ in range(2)]
    assert [[r[k] for k in keys] for r in runs[0]] == [[r[k] for k in keys] for r in runs[1]]  # seeded draws
    plain = with_acting(path, tmp_path / "plain.zip", deterministic=True, temperature=1.0)
    assert load_policy(plain).deterministic
    obs = np.random.default_rng(0).random((4, *trainer.actor.obs_shape), dtype=np.float32)
    masks = np.ones((4, 5), dtype=bool)
    sharp, flat = policy.probabilities(obs, masks), load_policy(plain).probabilities(obs, masks)
    np.testing.assert_array_equal(sharp.argmax(axis=1), flat.argmax(axis=1))
    assert (sharp.max(axis=1) >= flat.max(axis=1) - 1e-12).all()  # a temperature below 1 sharpens
    with pytest.raises(ValueError, match="temperature must be a positive number"):
        check_acting({"temperature": 0})
    with pytest.raises(ValueError, match="unknown acting key"):
        check_acting({"greedy": True})


def test_the_budget_holds_training_and_the_last_validation(tmp_path: Path) -> None:
    # the CPU clock: a shared machine's wall clock can stall any step past the reserve
    config = _config(tmp_path, timesteps=10**9, max_minutes=0.3, budget_clock="cpu", eval_freq=512)
    result = train_mappo(config)
    assert result["budget_minutes"] <= 0.3
    assert result["trainer"].timesteps >= 2 * 256  # it trained for more than a couple of iterations
    assert result["history"][-1]["timesteps"] == result["trainer"].timesteps  # the final weights were validated
    assert result["minutes"] > 0 and result["cpu_minutes"] > 0
    assert json.loads((tmp_path / "config.json").read_text())["budget_clock"] == "cpu"


def test_a_bad_budget_is_named(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="budget clock must be one of"):
        _config(tmp_path, budget_clock="gpu")
    with pytest.raises(ValueError, match="max_minutes must be positive"):
        _config(tmp_path, max_minutes=0)


def test_policy_checks_that_the_env_follows_its_actions() -> None:
    from train.mappo_policy import check_observation_settings

    policy = MAPPOPolicy(Actor((11, 11, 11), "mlp"), {"view_radius": 5, "global_context": True})
    env = parallel_env(generator="random-8-8-10", n_robots=1, max_cycles=30)
    observations, infos = env.reset(seed=1)
    policy.reset(env, seed=1)
    chosen = policy.act(observations, infos)["robot_0"]
    moves = [a for a in range(1, 5) if infos["robot_0"]["action_mask"][a]]
    other = 0 if chosen else moves[0]  # one robot, so a valid move is never blocked
    observations, _, _, _, infos = env.step({"robot_0": other})
    with pytest.raises(RuntimeError, match="not where this policy's actions put them"):
        policy.act(observations, infos)
    with pytest.raises(ValueError, match="does not know"):
        check_observation_settings({"view_radius": 5, "telepathy": True}, "model.zip")
    with pytest.raises(ValueError, match="give observations of shape"):
        MAPPOPolicy(Actor((11, 11, 11), "mlp"), {"view_radius": 2}).reset(env)


def test_actor_loads_the_policy_of_an_sb3_bc_zip(tmp_path: Path) -> None:
    from train.ppo import PPOConfig, make_model, make_venv

    for arch in ("cnn", "mlp"):
        ppo = PPOConfig(source=SMALL, n_envs=1, arch=arch, out=tmp_path, env_kwargs=dict(FAST_ENV))
        venv = make_venv(ppo)
        model = make_model(ppo, venv)
        model.save(tmp_path / f"{arch}.zip")
        actor = actor_from_sb3_zip(tmp_path / f"{arch}.zip", arch, (11, 11, 11))
        obs = venv.reset()
        masks = venv.action_masks()
        masks[0, 1] = False
        expected = model.policy.get_distribution(torch.as_tensor(obs), action_masks=masks).distribution.probs
        got = torch.softmax(actor(torch.as_tensor(obs), torch.as_tensor(masks)), dim=1)
        torch.testing.assert_close(got, expected.detach())
    with pytest.raises(ValueError, match="do not fit"):
        actor_from_sb3_zip(tmp_path / "mlp.zip", "cnn", (11, 11, 11))


def test_cli_train_mappo_and_evaluate(tmp_path: Path) -> None:
    from coverage_envs.cli import main

    out = tmp_path / "cli"
    code = main(
        [
            "train", "mappo", "--generator", "random-8-8-10", "--robots", "2", "--timesteps", "128",
            "--out", str(out), "--n-envs", "2", "--n-steps", "32", "--arch", "mlp", "--eval-freq", "0",
            "--eval-episodes", "1", "--final-episodes", "1", "--references", "random", "--max-cycles", "30",
            "--quiet", "--reward", "time_reward=-0.05", "--env", "view_radius=4", "--critic-warmup", "1",
        ]
    )  # fmt: skip
    assert code == 0
    text = (out / "config.json").read_text()
    assert '"time_reward": -0.05' in text and '"view_radius": 4' in text
    evaluated = tmp_path / "eval"
    assert main(["evaluate", "--policies", f"mappo:{out / 'model.zip'},greedy", "--maps", "gen:random-8-8-10",
                 "--robots", "2", "--seeds", "2000000-2000001", "--out", str(evaluated), "--quiet"]) == 0  # fmt: skip
    assert "mappo:" in (evaluated / "episodes.csv").read_text()
    base = ["train", "mappo", "--generator", "random-8-8-10", "--timesteps", "1", "--out", str(out)]
    assert main([*base, "--env", "telepathy=1"]) == 2
    assert main([*base, "--init-from", str(tmp_path / "missing.zip")]) == 2


@pytest.mark.parametrize("variant", ["bc-mappo", "scratch", "scratch-channels"])
def test_recipe_smoke_run_trains_saves_and_evaluates(
    tmp_path: Path, variant: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib
    import sys

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    recipe = importlib.import_module("train_mappo_recipe")
    out = tmp_path / variant
    argv = [
        "train_mappo_recipe.py", "--variant", variant, "--out", str(out), "--minutes", "0.2",
        "--generator", "random-8-8-10", "--max-cycles", "30", "--eval-episodes", "1", "--final-episodes", "2",
        "--references", "greedy", "--n-envs", "2", "--n-steps", "16", "--timesteps", "128",
        "--episodes", "2", "--dagger-rounds", "1", "--dagger-episodes", "1", "--epochs", "1",
        "--curriculum", "random-6-6-10:64,random-8-8-10",
    ]  # fmt: skip
    if variant == "scratch-channels":  # two families, two team sizes, the channels and the shaping
        mixture = ["--generator", "random-8-8-10+maze-8-8-2", "--robot-counts", "1,2", "--shaping", "0.5"]
        mixture += ["--work-relative", "--budget-clock", "cpu"]
        argv += [*mixture, "--curriculum", "random-6-6-10+maze-6-6-2:64,random-8-8-10+maze-8-8-2"]
    monkeypatch.setattr(sys, "argv", argv)
    recipe.main()
    for name in ("model.zip", "best_model.zip", "recipe.md", "recipe.json", "recipe.png", "report.md"):
        assert (out / name).is_file(), name
    assert "| greedy |" in (out / "recipe.md").read_text()
    rows = evaluate([f"mappo:{out / 'model.zip'}"], ["gen:random-8-8-10"], [2], [VALIDATION_SEED_OFFSET], FAST_ENV)
    assert 0 < rows[0]["coverage_rate"] <= 1
    meta, _, _ = read_model(out / "model.zip")
    assert (
        meta["observation"]["work_distance"] == meta["observation"]["work_relative"] == (variant == "scratch-channels")
    )
    if variant == "scratch-channels":
        record = json.loads((out / "recipe.json").read_text())
        assert record["scores"][next(iter(record["scores"]))]["episodes"] == 2 * 2 * 2  # families x teams x seeds

def _parsed_mappo(argv: list[str]) -> object:
    from coverage_envs.cli import build_parser

    return build_parser().parse_args(["train", "mappo", *argv])


def test_recipe_learned_rl_is_the_shipped_models_config() -> None:
    from coverage_envs.cli.mappo_recipes import CHANNEL_ITEMS
    from coverage_envs.cli.train import mappo_config
    from train.dagger import CHANNELS

    assert {item.split("=")[0]: True for item in CHANNEL_ITEMS} == CHANNELS
    root = Path(__file__).resolve().parents[2]
    shipped = json.loads((root / "docs" / "training" / "scratch-relative" / "config.json").read_text())
    config = mappo_config(_parsed_mappo(["--recipe", "learned-rl", "--out", "x"]))
    summary = json.loads(json.dumps(config.summary(), default=str))  # as config.json stores it
    for name, value in shipped.items():
        if name == "env_kwargs":  # the CLI names the default starts too
            assert summary[name] == {"starts": "spread", **value}
        elif name == "max_minutes":  # the script's 30 minutes less the moment before MAPPO started
            assert summary[name] == 30.0 and value == pytest.approx(30.0, abs=1e-3)
        elif name != "out":
            assert summary[name] == value, name
    # flags after --recipe override it; before it, a flag keeps a value other than its default
    overrides = ["--n-envs", "6", "--env", "work_relative=false", "--out", "x"]
    after = mappo_config(_parsed_mappo(["--recipe", "learned-rl", *overrides]))
    before = mappo_config(_parsed_mappo(["--n-minibatches", "4", "--recipe", "learned-rl", "--out", "x"]))
    assert after.n_envs == 6 and after.env_kwargs["work_relative"] is False and before.n_minibatches == 4
    assert (
        mappo_config(_parsed_mappo(["--recipe", "learned-rl", "--map", "paper-a", "--out", "x"])).source.kind == "map"
    )


def actor_hash(path: Path) -> str:
    """sha256 of a MAPPO zip's actor weights (names and bytes, in name order)."""
    import hashlib

    _, actor, _ = read_model(path)
    digest = hashlib.sha256()
    for name, tensor in sorted(actor.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().numpy().tobytes())
    return digest.hexdigest()


@pytest.mark.slow
def test_recipe_learned_rl_gives_the_weights_of_the_recipe_script(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``train mappo --recipe learned-rl`` trains as the script that built the shipped model did
    with its recorded flags (a tiny run of each in this process: same actor weights)."""
    import importlib

    from coverage_envs.cli import main

    cli = ["train", "mappo", "--recipe", "learned-rl", "--timesteps", "3000", "--quiet", "--out", str(tmp_path / "cli")]
    assert main(cli) == 0
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2] / "benchmarks"))
    script = importlib.import_module("train_mappo_recipe")
    flags = ["--variant", "scratch-channels", "--work-relative", "--n-minibatches", "8", "--shaping", "0", "--minutes"]
    script.main([*flags, "30", "--budget-clock", "cpu", "--timesteps", "3000", "--out", str(tmp_path / "s")])
    assert actor_hash(tmp_path / "cli" / "model.zip") == actor_hash(tmp_path / "s" / "model.zip")


def test_train_mappo_without_a_map_source_or_timesteps_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    from coverage_envs.cli import main

    assert main(["train", "mappo", "--timesteps", "10", "--out", "x"]) == 2
    assert main(["train", "mappo", "--generator", "random-8-8-10", "--out", "x"]) == 2
    assert main(["train", "mappo", "--generator", "random-8-8-10", "--robot-counts", "2,x", "--timesteps", "9",
                 "--out", "x"]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "--map / --generator is required" in err and "--timesteps is required" in err and "--robot-counts" in err
