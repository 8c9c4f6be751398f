"""Trained SB3 models as policies of the baselines protocol (:class:`baselines.policy.Policy`).

``coverage-envs evaluate --policies expert,ppo:runs/x/model.zip`` reaches :func:`load_policy`
through :func:`baselines.make_policy`. Each robot's observation goes through the same shared
network (parameter sharing, as in training); actions are the network's most likely ones, with
the env's action mask applied when the model is a ``MaskablePPO`` model.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from baselines.policy import EnvView

#: Model kinds :func:`load_policy` accepts (``bc`` models are saved as PPO / MaskablePPO zips).
KINDS = ("ppo", "maskable-ppo", "bc")


def is_maskable_zip(path: str | Path) -> bool:
    """Whether an SB3 model zip holds a ``MaskablePPO`` (sb3-contrib) policy."""
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    module = str(data.get("policy_class", {}).get("__module__", ""))
    return module.startswith("sb3_contrib")


def load_model(path: str | Path, device: str = "cpu") -> Any:
    """Load a ``PPO`` or ``MaskablePPO`` model zip (which one is read from the file)."""
    target = Path(path)
    if not target.is_file():
        raise FileNotFoundError(f"no model file {str(target)!r}")
    if is_maskable_zip(target):
        from sb3_contrib import MaskablePPO

        return MaskablePPO.load(target, device=device)
    from stable_baselines3 import PPO

    return PPO.load(target, device=device)


class SB3Policy:
    """A shared-parameter SB3 actor-critic acting for every robot.

    Args:
        model: A ``PPO`` or ``MaskablePPO`` model (or anything with SB3's ``predict`` and
            ``observation_space``).
        name: Label in evaluation tables.
        deterministic: Take the most likely action (else sample from the policy).
        use_masks: Pass the env's action masks to ``predict``; defaults to whether the model is
            a ``MaskablePPO``.
    """

    def __init__(
        self,
        model: Any,
        name: str = "ppo",
        deterministic: bool = True,
        use_masks: bool | None = None,
    ) -> None:
        self.model = model
        self.name = name
        self.deterministic = deterministic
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
        if seed is not None and not self.deterministic:
            import torch

            torch.manual_seed(seed)

    def robot_actions(self, observations: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        """``(n,)`` actions for a ``(n, C, H, W)`` batch of robot observations."""
        kwargs = {"action_masks": masks} if self.use_masks and masks is not None else {}
        actions, _ = self.model.predict(observations, deterministic=self.deterministic, **kwargs)
        return np.asarray(actions, dtype=np.int64).reshape(-1)

    def act(self, observations: Any, infos: Any) -> Any:
        """Actions for all live robots, in the env's format."""
        view = self.view
        if view is None:
            raise RuntimeError(f"{self.name}.act called before reset(env)")
        if isinstance(observations, dict):
            assert view.agents is not None
            agents = [agent for agent in view.agents if agent in observations]
            batch = np.stack([np.asarray(observations[agent], dtype=np.float32) for agent in agents])
            masks = None
            if self.use_masks:
                masks = np.stack([np.asarray(infos[agent]["action_mask"]) for agent in agents]).astype(bool)
            actions = self.robot_actions(batch, masks)
            return {agent: int(a) for agent, a in zip(agents, actions)}
        batch = np.asarray(observations, dtype=np.float32).reshape(-1, *self.obs_shape)
        masks = view.action_masks().astype(bool) if self.use_masks else None
        return view.format(self.robot_actions(batch, masks))


def load_policy(path: str | Path, kind: str = "ppo") -> SB3Policy:
    """A trained model file as a :class:`~baselines.policy.Policy`.

    Args:
        path: A model zip saved by ``coverage-envs train ppo|bc`` (or any SB3 ``PPO`` /
            ``MaskablePPO`` zip whose observation space is one robot's observation).
        kind: ``"ppo"``, ``"maskable-ppo"`` or ``"bc"``; the label of the policy. Whether the
            model is maskable is read from the file itself.

    Returns:
        A deterministic policy; masked when the model is a ``MaskablePPO``.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown model kind {kind!r}; choose from {', '.join(KINDS)}")
    model = load_model(path)
    return SB3Policy(model, name=f"{kind}:{path}")
