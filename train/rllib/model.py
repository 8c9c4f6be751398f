"""The RLlib module: :class:`~train.networks.SmallCNN` on the window, two heads, masked logits.

RLlib's default conv filters are sized for Atari frames (and expect channels-last images);
our observation is a channels-first ``(C, 11, 11)`` window. :class:`MaskedCoverageModule` is a
``TorchRLModule`` with the same network as the SB3 recipe (``--arch cnn``): the shared
:class:`SmallCNN` features (three padded 3 x 3 convolutions, a 2 x 2 max-pool, a linear
layer), one hidden layer for the policy and one for the value head. The env's action mask
(the ``"action_mask"`` entry of the ``Dict`` observation, see :mod:`train.rllib.env`) adds
``log(mask)`` (clamped at RLlib's ``FLOAT_MIN``) to the logits in every forward pass, so
masked moves are never sampled in training nor chosen in inference.

``model_config`` keys: ``features_dim`` (128) and ``hidden`` (128).
"""

from __future__ import annotations

from typing import Any

import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis.value_function_api import ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.utils.torch_utils import FLOAT_MIN
from torch import nn

from train.networks import SmallCNN
from train.rllib.env import MASK_KEY, OBS_KEY


class MaskedCoverageModule(TorchRLModule, ValueFunctionAPI):  # type: ignore[misc]
    """Shared-parameter actor-critic for one robot's ``Dict`` observation (PPO)."""

    def setup(self) -> None:
        config: dict[str, Any] = self.model_config if isinstance(self.model_config, dict) else {}
        features = int(config.get("features_dim", 128))
        hidden = int(config.get("hidden", 128))
        observation_space: Any = self.observation_space
        action_space: Any = self.action_space
        window = observation_space[OBS_KEY]
        n_actions = int(action_space.n)
        self.encoder = SmallCNN(window, features_dim=features)
        self.pi = nn.Sequential(nn.Linear(features, hidden), nn.ReLU(), nn.Linear(hidden, n_actions))
        self.vf = nn.Sequential(nn.Linear(features, hidden), nn.ReLU(), nn.Linear(hidden, 1))

    def _masked_logits(self, batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
        obs = batch[Columns.OBS]
        embeddings = self.encoder(obs[OBS_KEY])
        logits = self.pi(embeddings) + torch.clamp(torch.log(obs[MASK_KEY]), min=FLOAT_MIN)
        return embeddings, logits

    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        _, logits = self._masked_logits(batch)
        return {Columns.ACTION_DIST_INPUTS: logits}

    def _forward_train(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        embeddings, logits = self._masked_logits(batch)
        return {Columns.ACTION_DIST_INPUTS: logits, Columns.EMBEDDINGS: embeddings}

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        if embeddings is None:
            embeddings = self.encoder(batch[Columns.OBS][OBS_KEY])
        values: torch.Tensor = self.vf(embeddings).squeeze(-1)
        return values
