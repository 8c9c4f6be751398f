"""An RLlib checkpoint as a policy of the baselines protocol: ``--policies rllib:DIR``.

``DIR`` is a ``train rllib`` output directory (its ``checkpoint/``), an algorithm checkpoint
(``Algorithm.save_to_path``) or the shared module's own checkpoint directory (what
``docs/training/rllib/module`` ships). The module is loaded with ``RLModule.from_checkpoint``
and acts for every robot (parameter sharing) exactly as :class:`train.sb3_policy.SB3Policy`
does for SB3 models: the most likely action under the env's action mask, with the same
*unstick* rule (a blocked robot or one in a loop samples from the module's distribution).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

from train.sb3_policy import SB3Policy

#: Where the shared module sits inside an algorithm checkpoint (and inside ``OUT/checkpoint``).
MODULE_SUBDIR = Path("learner_group", "learner", "rl_module", "shared")
#: A file every RLlib checkpoint directory has.
_METADATA = "metadata.json"


def module_dir(path: str | Path) -> Path:
    """The shared module's checkpoint directory for ``path`` (see the module docstring)."""
    root = Path(path)
    if not root.is_dir():
        raise ValueError(f"rllib:{path}: no such directory (give a train rllib --out directory or a checkpoint)")
    for candidate in (root / "checkpoint" / MODULE_SUBDIR, root / MODULE_SUBDIR, root):
        if (candidate / _METADATA).is_file() and (candidate / "class_and_ctor_args.pkl").is_file():
            return candidate
    raise ValueError(
        f"rllib:{path}: not an RLlib checkpoint (no {MODULE_SUBDIR}/ nor a module checkpoint with {_METADATA})"
    )


class _ModuleModel:
    """What :class:`SB3Policy` reads from a model: the (window) observation space."""

    def __init__(self, module: Any) -> None:
        from train.rllib.env import OBS_KEY

        self.module = module
        space = module.observation_space
        self.observation_space = space[OBS_KEY] if hasattr(space, "spaces") else space


class RLlibPolicy(SB3Policy):
    """A shared RLlib module (:class:`~train.rllib.model.MaskedCoverageModule`) acting for every robot.

    Args:
        module: The RLModule (trained, or loaded by :func:`load_policy`).
        name: Label in evaluation tables.
        deterministic: Most likely action (else sampled).
        unstick: Break deadlocks and loops (see :mod:`train.sb3_policy`).
    """

    def __init__(self, module: Any, name: str = "rllib", deterministic: bool = True, unstick: bool = True) -> None:
        super().__init__(_ModuleModel(module), name=name, deterministic=deterministic, use_masks=True, unstick=unstick)
        self.module = module

    def probabilities(self, observations: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        """``(n, 5)`` action probabilities (masked) for a ``(n, C, H, W)`` batch."""
        import torch
        from ray.rllib.core.columns import Columns

        from train.rllib.env import MASK_KEY, OBS_KEY

        if masks is None:
            masks = np.ones((len(observations), int(self.module.action_space.n)), dtype=bool)
        batch = {
            Columns.OBS: {
                OBS_KEY: torch.as_tensor(np.asarray(observations, dtype=np.float32)),
                MASK_KEY: torch.as_tensor(np.asarray(masks, dtype=np.float32)),
            }
        }
        with torch.no_grad():
            logits = self.module.forward_inference(batch)[Columns.ACTION_DIST_INPUTS]
            probs = torch.softmax(logits, dim=-1)
        return np.asarray(probs.cpu().numpy(), dtype=np.float64)


def load_module(path: str | Path) -> Any:
    """The shared RLModule of the checkpoint at ``path`` (``ValueError`` if there is none).

    Loaded once per process and checkpoint state (``baselines.evaluate`` builds the policy
    anew for every episode); the module is only read, never trained, so sharing it is safe.
    """
    from train.model_files import TRUST_HINT, trust_requested

    directory = module_dir(path).resolve()
    if not trust_requested():
        raise ValueError(
            f"rllib:{path}: an RLlib checkpoint is a set of pickle files, and loading one runs code "
            f"from it; load it {TRUST_HINT}"
        )
    state = directory / "module_state.pkl"
    return _load_module(str(directory), state.stat().st_mtime_ns if state.exists() else 0)


@functools.lru_cache(maxsize=4)
def _load_module(directory: str, stamp: int) -> Any:
    try:
        from ray.rllib.core.rl_module.rl_module import RLModule
    except ImportError as error:
        raise ValueError(
            f"rllib:{directory} needs Ray RLlib: make rllib, or pip install 'coverage-envs[rllib]' ({error})"
        ) from None
    module: Any = RLModule.from_checkpoint(directory)
    module.eval()
    return module


def load_policy(path: str | Path, kind: str = "rllib") -> RLlibPolicy:
    """``rllib:PATH`` for :func:`baselines.make_policy`: the checkpoint's module as a deterministic policy."""
    if kind != "rllib":
        raise ValueError(f"unknown model kind {kind!r} for an RLlib checkpoint; use rllib:PATH")
    return RLlibPolicy(load_module(path), name=f"rllib:{path}")
