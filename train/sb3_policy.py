"""Trained SB3 models as policies of the baselines protocol (:class:`baselines.policy.Policy`).

``coverage-envs evaluate --policies expert,ppo:runs/x/model.zip`` reaches :func:`load_policy`
through :func:`baselines.make_policy`. Each robot's observation goes through the same shared
network (parameter sharing, as in training); actions are the network's most likely ones, with
the env's action mask applied when the model is a ``MaskablePPO`` model.

Deadlock and loop breaking (``unstick``, on by default): a memoryless deterministic policy
repeats itself forever once its observation repeats. Two such situations are detected and
answered with a draw from the policy's own distribution (seeded by ``reset(env, seed)``):

* a robot whose last move was blocked (the env blocks both robots that head for one cell, so
  two robots of a shared deterministic policy can block each other for good) samples with the
  blocked move removed, as the greedy baseline takes a random move when blocked;
* a robot that sees an observation it already saw since the team last covered a cell (it is in
  a cycle) samples its action.

Every other step is the policy's most likely action. ``unstick=False`` turns this off.

Collision-free acting (``collision_free``; off for the SB3 zips of :func:`load_policy`, which
store no acting; a MAPPO model's ``acting`` says for its own policy, on by default, see
:data:`train.mappo_policy.DEFAULT_ACTING`): the team's chosen actions go through
:func:`train.collision_free.collision_free_actions` before they are played, so a robot whose
choice the env would block (its target holds a robot, or a robot of lower index takes the same
cell) plays its next most likely safe action, or waits. No move is then blocked, so the first
``unstick`` rule only meets moves that did not happen for another reason (a slip); a robot kept
waiting by its teammates that sees its observation again is caught by the second rule.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from baselines.policy import EnvView
from train.collision_free import collision_free_actions, preferences
from train.model_files import load_model, read_archive

__all__ = ["KINDS", "SB3Policy", "is_maskable_zip", "load_model", "load_policy"]

#: Model kinds :func:`load_policy` accepts (``bc`` models are saved as PPO / MaskablePPO zips).
KINDS = ("ppo", "maskable-ppo", "bc")


def is_maskable_zip(path: str | Path) -> bool:
    """Whether an SB3 model zip holds a ``MaskablePPO`` (sb3-contrib) policy (read without unpickling)."""
    return read_archive(path).maskable


class SB3Policy:
    """A shared-parameter SB3 actor-critic acting for every robot.

    Args:
        model: A ``PPO`` or ``MaskablePPO`` model (or anything with SB3's ``predict`` and
            ``observation_space``).
        name: Label in evaluation tables.
        deterministic: Take the most likely action (else sample from the policy).
        use_masks: Pass the env's action masks to the policy; defaults to whether the model is
            a ``MaskablePPO``.
        unstick: Break deadlocks (see the module docstring).
        collision_free: Resolve the team's actions so that the env blocks none of them (see the
            module docstring).
    """

    def __init__(
        self,
        model: Any,
        name: str = "ppo",
        deterministic: bool = True,
        use_masks: bool | None = None,
        unstick: bool = True,
        collision_free: bool = False,
    ) -> None:
        self.model = model
        self.name = name
        self.deterministic = deterministic
        self.unstick = unstick
        self.collision_free = collision_free
        self.rng = np.random.default_rng()
        self._last_positions: np.ndarray | None = None
        self._last_actions: np.ndarray | None = None
        self._covered_count = -1
        self._seen: list[set[int]] = []
        if use_masks is None:
            use_masks = type(model).__module__.startswith("sb3_contrib")
        self.use_masks = use_masks
        self.obs_shape = tuple(int(s) for s in model.observation_space.shape)
        self.view: EnvView | None = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Bind to ``env``'s episode and check its observations fit the model."""
        self.view = EnvView(env)
        base = self.view.env
        space = base.observation_space(base.possible_agents[0]) if self.view.agents else None
        if space is not None and tuple(space.shape) != self.obs_shape:
            raise ValueError(
                f"{self.name}: the model was trained on observations of shape {self.obs_shape} but the "
                f"env gives {tuple(space.shape)}; use the view_radius / global_context of training"
            )
        self.rng = np.random.default_rng(seed)
        self._last_positions = None
        self._last_actions = None
        self._covered_count = -1
        self._seen = []

    def probabilities(self, observations: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        """``(n, 5)`` action probabilities for a ``(n, C, H, W)`` batch (masked if maskable)."""
        import torch

        policy = self.model.policy
        obs, _ = policy.obs_to_tensor(observations)
        with torch.no_grad():
            if self.use_masks and masks is not None:
                dist = policy.get_distribution(obs, action_masks=masks)
            else:
                dist = policy.get_distribution(obs)
        return np.asarray(dist.distribution.probs.cpu().numpy(), dtype=np.float64)

    def robot_actions(self, observations: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        """``(n,)`` actions (most likely, or sampled) for a ``(n, C, H, W)`` batch, no deadlock breaking."""
        return self._choose(self.probabilities(observations, masks), np.zeros(len(observations), dtype=bool))

    def _choose(self, probs: np.ndarray, blocked: np.ndarray, looping: np.ndarray | None = None) -> np.ndarray:
        actions = probs.argmax(axis=1) if self.deterministic else self._sample(probs)
        if looping is not None and looping.any():
            actions[looping] = self._sample(probs[looping])
        if blocked.any():
            alternative = probs[blocked].copy()
            alternative[np.arange(len(alternative)), self._last_actions[blocked]] = 0.0  # type: ignore[index]
            actions[blocked] = self._sample(alternative)
        return actions.astype(np.int64)

    def _sample(self, probs: np.ndarray) -> np.ndarray:
        """One draw per row (rows of zeros, which cannot happen with softmax, give 0: stay)."""
        totals = probs.sum(axis=1, keepdims=True)
        cumulative = (probs / np.where(totals > 0, totals, 1.0)).cumsum(axis=1)
        keys = self.rng.random((len(probs), 1))
        drawn = np.minimum((cumulative < keys).sum(axis=1), probs.shape[1] - 1)
        return np.where(totals[:, 0] > 0, drawn, 0)

    def _actions_for(self, view: EnvView, batch: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        positions = view.positions
        n = len(batch)
        blocked = np.zeros(n, dtype=bool)
        looping = np.zeros(n, dtype=bool)
        if self.unstick:
            if self._last_positions is not None and self._last_actions is not None and len(self._last_actions) == n:
                blocked = (self._last_actions != 0) & (positions == self._last_positions).all(axis=1)
            covered = int(view.covered.sum())
            if covered != self._covered_count or len(self._seen) != n:
                self._covered_count = covered
                self._seen = [set() for _ in range(n)]
            for robot in range(n):
                key = hash(batch[robot].tobytes())
                looping[robot] = key in self._seen[robot]
                self._seen[robot].add(key)
        probs = self.probabilities(batch, masks)
        actions = self._choose(probs, blocked, looping & ~blocked)
        if self.collision_free:
            allowed = masks if masks is not None else view.action_masks().astype(bool)
            actions = collision_free_actions(preferences(probs, actions), positions, allowed)
        self._last_positions = positions
        self._last_actions = actions
        return actions

    def act(self, observations: Any, infos: Any) -> Any:
        """Actions for all live robots, in the env's format."""
        view = self.view
        if view is None:
            raise RuntimeError(f"{self.name}.act called before reset(env)")
        if isinstance(observations, dict):
            assert view.agents is not None
            agents = [agent for agent in view.agents if agent in observations]
            batch = np.stack([np.asarray(observations[agent], dtype=np.float32) for agent in agents])
            if len(agents) != view.n_robots:
                raise ValueError(f"{self.name}: expected observations of all {view.n_robots} robots")
            masks = None
            if self.use_masks:
                masks = np.stack([np.asarray(infos[agent]["action_mask"]) for agent in agents]).astype(bool)
            actions = self._actions_for(view, batch, masks)
            return {agent: int(a) for agent, a in zip(agents, actions)}
        batch = np.asarray(observations, dtype=np.float32).reshape(-1, *self.obs_shape)
        masks = view.action_masks().astype(bool) if self.use_masks else None
        return view.format(self._actions_for(view, batch, masks))


def load_policy(path: str | Path, kind: str = "ppo", *, trust_model: bool = False) -> SB3Policy:
    """A trained model file as a :class:`~baselines.policy.Policy`.

    Args:
        path: A model zip saved by ``coverage-envs train ppo|bc`` (or any SB3 ``PPO`` /
            ``MaskablePPO`` zip whose observation space is one robot's observation).
        kind: ``"ppo"``, ``"maskable-ppo"`` or ``"bc"``; the label of the policy. Whether the
            model is maskable is read from the file itself.
        trust_model: Unpickle the model's entries the SB3 way, which runs code from the file;
            only for files you trust (also on with ``COVERAGE_ENVS_TRUST_MODELS=1``, which the
            ``--trust-models`` flag of ``evaluate`` / ``replay`` sets). By default nothing is
            unpickled and a file that would need it is refused (:mod:`train.model_files`).

    Returns:
        A deterministic policy; masked when the model is a ``MaskablePPO``.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown model kind {kind!r}; choose from {', '.join(KINDS)}")
    model = load_model(path, trust_model=trust_model)
    return SB3Policy(model, name=f"{kind}:{path}")
