"""How each robot's view is handed out: the ``obs_layout`` and ``action_mask_in_obs`` keywords.

The core makes channels-first views, ``(n, C, w, w)``. ``obs_layout="channels_last"`` gives
``(w, w, C)`` per robot (the layout RLlib's convolutions read), ``"flat"`` gives ``(C * w * w,)``
(the C-order flattening of the channels-first view). With ``action_mask_in_obs`` each
observation is a Dict ``{"observations": view, "action_mask": (5,) int8}``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from coverage_envs.env_config import EnvConfig

#: Key of the view and of the mask in a Dict observation (RLlib's names).
OBSERVATIONS_KEY = "observations"
ACTION_MASK_KEY = "action_mask"


def view_shape(config: EnvConfig, n_channels: int) -> tuple[int, ...]:
    """The shape of one robot's view under ``config.obs_layout``."""
    w = config.window
    if config.obs_layout == "channels_last":
        return (w, w, n_channels)
    if config.obs_layout == "flat":
        return (n_channels * w * w,)
    return (n_channels, w, w)


def format_views(views: np.ndarray, layout: str) -> np.ndarray:
    """``(n, C, w, w)`` views in ``layout``, ``(n, *view_shape)``, a new C-contiguous array."""
    if layout == "channels_last":
        return np.ascontiguousarray(views.transpose(0, 2, 3, 1))
    if layout == "flat":
        return views.reshape(len(views), -1)
    return views


def mask_space(shape: tuple[int, ...] = (5,)) -> spaces.Box:
    """``Box(0, 1, shape, int8)`` of an action mask."""
    return spaces.Box(0, 1, shape, np.int8)


def with_mask_space(view: spaces.Box, mask_shape: tuple[int, ...] = (5,)) -> spaces.Dict:
    """The Dict space ``{"observations": view, "action_mask": mask}``."""
    return spaces.Dict({OBSERVATIONS_KEY: view, ACTION_MASK_KEY: mask_space(mask_shape)})
