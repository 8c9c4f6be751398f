"""Policies by name: ``make_policy("expert")``, ``make_policy("ppo:runs/x/model.zip")``.

Names: the planner presets (``expert``, ``expert-fast``, ``astar-darp-uf-stc``, ``darp-stc``) as
:class:`~baselines.expert.ExpertPolicy`; ``greedy``; ``random``; ``boustrophedon``; and
``KIND:PATH`` for a trained model (``ppo``, ``maskable-ppo``, ``bc``), loaded by
``train.sb3_policy.load_policy`` (needs the ``train`` extra), or an RLlib checkpoint
(``rllib:DIR``, ``train.rllib.policy.load_policy``, needs the ``rllib`` extra).
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable

from baselines.policy import Policy

#: Trained-model kinds, each loaded by ``module:function(path, kind) -> Policy``.
MODEL_KINDS = {
    "ppo": "train.sb3_policy:load_policy",
    "maskable-ppo": "train.sb3_policy:load_policy",
    "bc": "train.sb3_policy:load_policy",
    "rllib": "train.rllib.policy:load_policy",
}


def _scripted() -> dict[str, Callable[[], Policy]]:
    from baselines.boustrophedon import BoustrophedonPolicy
    from baselines.expert import ExpertPolicy
    from baselines.greedy import GreedyPolicy
    from baselines.random_policy import RandomPolicy
    from planners import PRESETS

    table: dict[str, Callable[[], Policy]] = {name: functools.partial(ExpertPolicy, method=name) for name in PRESETS}
    table.update(greedy=GreedyPolicy, random=RandomPolicy, boustrophedon=BoustrophedonPolicy)
    return table


def policy_names() -> list[str]:
    """Names :func:`make_policy` accepts (besides ``KIND:PATH`` model specs)."""
    return [*_scripted(), *(f"{kind}:PATH" for kind in MODEL_KINDS)]


def make_policy(spec: str) -> Policy:
    """A fresh policy from its name (see the module docstring)."""
    kind, sep, path = spec.partition(":")
    if sep:
        if kind not in MODEL_KINDS:
            raise ValueError(f"unknown model kind {kind!r} in {spec!r}; kinds: {', '.join(MODEL_KINDS)}")
        if not path:
            raise ValueError(f"policy spec {spec!r} needs a model path after '{kind}:'")
        module_name, _, function = MODEL_KINDS[kind].partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as error:
            raise ValueError(
                f"loading {spec!r} needs the training extra: pip install 'coverage-envs[train]' ({error})"
            ) from None
        policy: Policy = getattr(module, function)(path, kind)
        return policy
    table = _scripted()
    if spec not in table:
        raise ValueError(f"unknown policy {spec!r}; choose from {', '.join(policy_names())}")
    return table[spec]()
