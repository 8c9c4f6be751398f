"""Policy networks for the egocentric coverage observation.

The observation of one robot is a small channels-first float image (an egocentric window of
side ``2 * view_radius + 1`` plus pooled global channels of the same size), far below the
36 x 36 that SB3's ``NatureCNN`` (8 x 8 stride-4 first layer) needs. :class:`SmallCNN` uses
3 x 3 convolutions with padding so any window of side >= 1 works; ``"mlp"`` flattens the image.

:func:`policy_kwargs` builds the ``policy_kwargs`` for ``PPO("MlpPolicy", ...)`` or
``MaskablePPO("MlpPolicy", ...)`` for either architecture.
"""

from __future__ import annotations

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor
from torch import nn

#: Names accepted by :func:`policy_kwargs`.
ARCHITECTURES = ("cnn", "mlp")


class SmallCNN(BaseFeaturesExtractor):
    """Three padded 3 x 3 convolutions, a 2 x 2 max-pool when the window allows, and a linear layer.

    Args:
        observation_space: A ``Box`` of shape ``(channels, height, width)``.
        features_dim: Size of the output feature vector.
        channels: Output channels of the three convolutions.
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        features_dim: int = 128,
        channels: tuple[int, int, int] = (16, 32, 32),
    ) -> None:
        super().__init__(observation_space, features_dim)
        shape = observation_space.shape
        if shape is None or len(shape) != 3:
            raise ValueError(f"SmallCNN needs a (channels, height, width) Box, got shape {shape}")
        in_channels, height, width = (int(s) for s in shape)
        c1, c2, c3 = channels
        layers: list[nn.Module] = [
            nn.Conv2d(in_channels, c1, kernel_size=3, padding=1),
            nn.ReLU(),
            nn.Conv2d(c1, c2, kernel_size=3, padding=1),
            nn.ReLU(),
        ]
        if min(height, width) >= 6:
            layers.append(nn.MaxPool2d(2))
        layers += [nn.Conv2d(c2, c3, kernel_size=3, padding=1), nn.ReLU(), nn.Flatten()]
        self.cnn = nn.Sequential(*layers)
        with torch.no_grad():
            n_flat = int(self.cnn(torch.zeros(1, in_channels, height, width)).shape[1])
        self.linear = nn.Sequential(nn.Linear(n_flat, features_dim), nn.ReLU())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.linear(self.cnn(observations))


def policy_kwargs(arch: str = "cnn", features_dim: int = 128, hidden: int = 128) -> dict[str, Any]:
    """``policy_kwargs`` for an SB3 ``"MlpPolicy"`` actor-critic of the given architecture.

    Args:
        arch: ``"cnn"`` (:class:`SmallCNN` features, then one hidden layer per head) or ``"mlp"``
            (flattened observation, two hidden layers per head).
        features_dim: Output size of the CNN features extractor.
        hidden: Width of the hidden layers of the policy and value heads.

    Returns:
        A dict to pass as ``policy_kwargs=`` to ``PPO`` / ``MaskablePPO``.
    """
    if arch == "cnn":
        return {
            "features_extractor_class": SmallCNN,
            "features_extractor_kwargs": {"features_dim": features_dim},
            "net_arch": {"pi": [hidden], "vf": [hidden]},
        }
    if arch == "mlp":
        return {
            "features_extractor_class": FlattenExtractor,
            "net_arch": {"pi": [2 * hidden, hidden], "vf": [2 * hidden, hidden]},
        }
    raise ValueError(f"unknown architecture {arch!r}; choose from {', '.join(ARCHITECTURES)}")
