"""One MAPPO learner (:class:`Trainer`): the actor and the critic, a rollout of the env copies
and the clipped PPO update of both networks (separate Adam optimisers)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from torch import nn

from coverage_envs.env_config import EnvConfig
from train.config import Stage
from train.core_copies import CoreCopies
from train.mappo_config import MAPPOConfig
from train.mappo_critic import CentralCritic, critic_inputs, gae, masked_entropy
from train.mappo_policy import (
    Actor,
    MAPPOPolicy,
    actor_from_sb3_zip,
    check_acting,
    is_mappo_zip,
    observation_settings,
    read_model,
    save_model,
)
from train.vec_env import MapSource


def initial_actor(config: MAPPOConfig, obs_shape: tuple[int, int, int]) -> tuple[Actor, dict[str, torch.Tensor] | None]:
    """A fresh actor, or the one of ``config.init_from`` (with its critic's weights if MAPPO)."""
    if config.init_from is None:
        return Actor(obs_shape, config.arch), None
    if is_mappo_zip(config.init_from):
        _, actor, critic_state = read_model(config.init_from)
        if actor.obs_shape != obs_shape:
            raise ValueError(
                f"--init-from {config.init_from}: its actor takes observations of shape {actor.obs_shape}, "
                f"training gives {obs_shape} (use its observation settings)"
            )
        return actor, critic_state
    return actor_from_sb3_zip(config.init_from, config.arch, obs_shape), None


def mappo_copies(config: MAPPOConfig, source: MapSource) -> CoreCopies:
    """The env copies of a MAPPO rollout: ``config.n_envs`` copies, copy ``k`` with
    ``config.copy_robots()[k]`` robots and its own generator (``SeedSequence(seed)`` spawned)."""
    robots = config.copy_robots()
    configs = {
        n: EnvConfig.from_kwargs(**source.env_kwargs(), n_robots=n, **config.train_env_kwargs())
        for n in dict.fromkeys(robots)
    }
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(config.seed).spawn(config.n_envs)]
    copies = CoreCopies([configs[n] for n in robots], rngs)
    copies.reset_all()
    return copies


def _episode_configs(copies: CoreCopies, source: MapSource) -> list[EnvConfig]:
    """Each copy's config with its maps drawn from ``source`` instead (one per team size)."""
    by_robots: dict[int, EnvConfig] = {}
    for config in copies.configs:
        if config.n_robots not in by_robots:
            settings = {f: getattr(config, f) for f in config.__dataclass_fields__}
            settings.update({"map": None, "generator": None, **source.env_kwargs(), "n_robots": config.n_robots})
            by_robots[config.n_robots] = EnvConfig.from_kwargs(**settings)
    return [by_robots[config.n_robots] for config in copies.configs]


class Trainer:
    """The state of one MAPPO run (see :func:`train_mappo`)."""

    def __init__(self, config: MAPPOConfig, init_actor: Actor | None = None) -> None:
        self.config = config
        torch.manual_seed(config.seed)
        self.sampler = torch.Generator().manual_seed(config.seed)
        self.rng = np.random.default_rng(config.seed)
        stages = config.curriculum or [Stage(config.source)]
        self.stages, self.stage = stages, 0
        self.copies = mappo_copies(config, stages[0].source)
        self.finished: list[dict[str, float]] = []  # metrics of episodes ended since the last read
        critic_state = None
        if init_actor is not None:
            if init_actor.obs_shape != self.copies.obs_shape:
                raise ValueError(
                    f"the initial actor takes {init_actor.obs_shape}, training gives {self.copies.obs_shape}"
                )
            self.actor = init_actor
        else:
            self.actor, critic_state = initial_actor(config, self.copies.obs_shape)
        self.critic = CentralCritic()
        if critic_state is not None:
            self.critic.load_state_dict(critic_state)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.learning_rate, eps=1e-5)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=config.critic_lr, eps=1e-5)
        self.observation = observation_settings(self.copies.env_config)
        self.timesteps = 0
        self.iteration = 0

    # -- rollout ---------------------------------------------------------------------------
    def rollout(self) -> dict[str, np.ndarray]:
        """``n_steps`` steps of every copy with the current actor."""
        cfg, copies = self.config, self.copies
        steps, agents = cfg.n_steps, copies.n_agents
        obs_buf = np.zeros((steps, agents, *copies.obs_shape), dtype=np.float32)
        mask_buf = np.zeros((steps, agents, 5), dtype=bool)
        act_buf = np.zeros((steps, agents), dtype=np.int64)
        logp_buf = np.zeros((steps, agents), dtype=np.float32)
        rew_buf = np.zeros((steps, agents), dtype=np.float32)
        end_buf = np.zeros((steps, agents), dtype=bool)
        states, positions, elapsed = [], [], []
        self.actor.eval()
        for t in range(steps):
            obs, masks = copies.observations()
            state, pos, share = copies.critic_state()
            states.append(state)
            positions.append(pos)
            elapsed.append(share)
            with torch.no_grad():
                logits = self.actor(torch.from_numpy(obs), torch.from_numpy(masks))
                log_probs = torch.log_softmax(logits, dim=1)
                actions = torch.multinomial(log_probs.exp(), 1, generator=self.sampler).squeeze(1)
            obs_buf[t], mask_buf[t] = obs, masks
            act_buf[t] = actions.numpy()
            logp_buf[t] = log_probs.gather(1, actions[:, None]).squeeze(1).numpy()
            rew_buf[t], end_buf[t] = self.step(act_buf[t])
        state, pos, share = copies.critic_state()
        states.append(state)
        positions.append(pos)
        elapsed.append(share)
        self.timesteps += steps * agents
        return {
            "obs": obs_buf,
            "masks": mask_buf,
            "actions": act_buf,
            "log_probs": logp_buf,
            "rewards": rew_buf,
            "ended": end_buf,
            "states": np.stack(states),  # (T + 1, E, 3, rows, cols)
            "positions": np.stack(positions),  # (T + 1, A, 2)
            "elapsed": np.stack(elapsed),  # (T + 1, E)
        }

    def values(self, inputs: np.ndarray, chunk: int = 4096) -> np.ndarray:
        """Denormalised critic values of ``(B, CRITIC_CHANNELS, rows, cols)`` inputs."""
        out = []
        with torch.no_grad():
            for start in range(0, len(inputs), chunk):
                normalised = self.critic(torch.from_numpy(inputs[start : start + chunk]))
                out.append(self.critic.value_norm.denormalize(normalised).numpy())
        return np.concatenate(out)

    # -- update ----------------------------------------------------------------------------
    def update(self, batch: dict[str, np.ndarray]) -> dict[str, float]:
        """Advantages, then ``n_epochs`` of clipped PPO on the actor and value regression."""
        cfg = self.config
        data, returns, values = self._training_batch(batch)
        size = len(data["actions"])
        train_actor = self.iteration >= cfg.critic_warmup
        self.actor.train()
        self.critic.train()
        sums = {"policy_loss": 0.0, "value_loss": 0.0, "entropy": 0.0, "clip_fraction": 0.0, "approx_kl": 0.0}
        updates = 0
        minibatch = math.ceil(size / cfg.n_minibatches)
        for _ in range(cfg.n_epochs):
            order = torch.from_numpy(self.rng.permutation(size))
            for start in range(0, size, minibatch):
                idx = order[start : start + minibatch]
                sums["value_loss"] += self._critic_step(data, idx)
                if train_actor:
                    for key, value in self._actor_step(data, idx).items():
                        sums[key] += value
                updates += 1
        self.iteration += 1
        stats = {key: value / max(1, updates) for key, value in sums.items()}
        stats["actor_trained"] = float(train_actor)
        explained = 1.0 - float(np.var(returns - values)) / max(float(np.var(returns)), 1e-8)
        stats["explained_variance"] = explained
        return stats

    def _training_batch(self, batch: dict[str, np.ndarray]) -> tuple[dict[str, torch.Tensor], np.ndarray, np.ndarray]:
        """The rollout's flat tensors with GAE advantages (normalised) and value targets
        (normalised; the value normaliser is updated here), plus the raw returns and values."""
        cfg = self.config
        steps, agents = batch["rewards"].shape
        envs = self.copies.n_envs
        rows, cols = batch["states"].shape[-2:]
        owner = (np.arange(steps + 1)[:, None] * envs + self.copies.owner[None, :]).reshape(-1)
        inputs = critic_inputs(
            batch["states"].reshape(-1, 3, rows, cols),
            batch["positions"].reshape(-1, 2),
            batch["elapsed"].reshape(-1),
            owner,
        )
        self.critic.eval()
        all_values = self.values(inputs).reshape(steps + 1, agents)
        values = all_values[:steps]
        advantages = gae(batch["rewards"], values, batch["ended"], all_values[steps], cfg.gamma, cfg.gae_lambda)
        returns = advantages + values
        size = steps * agents
        adv = torch.from_numpy(advantages.reshape(size))
        ret = torch.from_numpy(returns.reshape(size).astype(np.float32))
        old_values = torch.from_numpy(values.reshape(size).astype(np.float32))
        norm = self.critic.value_norm
        norm.update(ret)
        data = {
            "inputs": torch.from_numpy(inputs[:size]),
            "obs": torch.from_numpy(batch["obs"].reshape(size, *batch["obs"].shape[2:])),
            "masks": torch.from_numpy(batch["masks"].reshape(size, 5)),
            "actions": torch.from_numpy(batch["actions"].reshape(size)),
            "old_log_probs": torch.from_numpy(batch["log_probs"].reshape(size)),
            "advantages": (adv - adv.mean()) / (adv.std() + 1e-8),
            "target": norm.normalize(ret),
            "old_values": norm.normalize(old_values),
        }
        return data, returns, values

    def _critic_step(self, data: dict[str, torch.Tensor], idx: torch.Tensor) -> float:
        """One clipped Huber value-regression step on minibatch ``idx``; its loss."""
        cfg = self.config

        def huber(predicted: torch.Tensor, wanted: torch.Tensor) -> torch.Tensor:
            return nn.functional.huber_loss(predicted, wanted, delta=cfg.huber_delta, reduction="none")

        target, old = data["target"][idx], data["old_values"][idx]
        predicted = self.critic(data["inputs"][idx])
        value_loss = huber(predicted, target)
        if cfg.value_clip > 0:
            change = (predicted - old).clamp(-cfg.value_clip, cfg.value_clip)
            value_loss = torch.maximum(value_loss, huber(old + change, target))
        value_loss = value_loss.mean()
        self.critic_optimizer.zero_grad()
        value_loss.backward()
        nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
        self.critic_optimizer.step()
        return value_loss.item()

    def _actor_step(self, data: dict[str, torch.Tensor], idx: torch.Tensor) -> dict[str, float]:
        """One clipped-PPO step of the actor on minibatch ``idx``; its statistics."""
        cfg = self.config
        adv = data["advantages"][idx]
        logits = self.actor(data["obs"][idx], data["masks"][idx])
        log_probs = torch.log_softmax(logits, dim=1).gather(1, data["actions"][idx, None]).squeeze(1)
        ratio = torch.exp(log_probs - data["old_log_probs"][idx])
        gain = torch.minimum(ratio * adv, ratio.clamp(1 - cfg.clip_range, 1 + cfg.clip_range) * adv)
        entropy = masked_entropy(logits).mean()
        policy_loss = -gain.mean() - cfg.ent_coef * entropy
        self.actor_optimizer.zero_grad()
        policy_loss.backward()
        nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.max_grad_norm)
        self.actor_optimizer.step()
        with torch.no_grad():
            return {
                "policy_loss": policy_loss.item(),
                "entropy": entropy.item(),
                "clip_fraction": float(((ratio - 1).abs() > cfg.clip_range).float().mean()),
                "approx_kl": float(((ratio - 1) - torch.log(ratio)).mean()),
            }

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step every copy (``(A,)`` actions); ``(A,)`` rewards and ``(A,)`` episode ends (of each
        agent's copy). Ended copies start a new episode; their metrics go to :attr:`finished`."""
        rewards, ended = self.copies.step(actions)
        done = np.zeros(self.copies.n_envs, dtype=bool)
        for k, _ in ended:
            done[k] = True
            metrics = self.copies.cores[k].metrics()
            self.finished.append(
                {"coverage": float(metrics["coverage_rate"]), "makespan": float(metrics["makespan"])}  # type: ignore[arg-type]
            )
            self.copies.reset_copy(k)
        return rewards, done[self.copies.owner]

    def set_source(self, source: MapSource) -> None:
        """Draw maps from ``source`` and start a new episode in every copy."""
        self.copies.set_episodes(_episode_configs(self.copies, source))
        self.copies.reset_all()

    def maybe_next_stage(self) -> bool:
        """Switch to the next curriculum stage once its bound is passed (before a rollout)."""
        stage = self.stages[self.stage]
        if stage.until is not None and self.timesteps >= stage.until and self.stage + 1 < len(self.stages):
            self.stage += 1
            self.set_source(self.stages[self.stage].source)
            return True
        return False

    # -- outputs ---------------------------------------------------------------------------
    def policy(self, name: str = "mappo") -> MAPPOPolicy:
        """The current actor as a baselines policy (acting as :meth:`MAPPOConfig.acting` says, with unstick)."""
        self.actor.eval()
        acting = check_acting(self.config.acting(), "MAPPOConfig")
        return MAPPOPolicy(
            self.actor,
            self.observation,
            name=name,
            deterministic=acting["deterministic"],
            temperature=acting["temperature"],
            collision_free=acting["collision_free"],
        )

    def save(self, path: Path) -> Path:
        info = {"timesteps": self.timesteps, "iterations": self.iteration, "config": self.config.summary()}
        return save_model(
            path,
            self.actor,
            self.observation,
            critic=self.critic,
            critic_spec=self.critic.spec(),
            info=info,
            acting=self.config.acting(),
        )
