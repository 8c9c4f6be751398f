"""Policies by name: ``make_policy("expert")``, ``make_policy("ppo:runs/x/model.zip")``.

Names: the planner presets (``expert``, ``expert-fast``, ``astar-darp-uf-stc``, ``darp-stc``) as
:class:`~baselines.expert.ExpertPolicy`; ``expert-replan``, the closed-loop expert
(``ExpertPolicy(replan=True)``: it replans on breakdowns); ``greedy``;
``greedy-team`` (each robot in its own Voronoi region); ``greedy-sweep`` (balanced regions,
hole-avoiding sweeps); ``greedy-corridor`` (greedy-sweep with its hand rule only in corridors); ``greedy-rollout``
(greedy-corridor improved by multi-agent rollout: each robot's move chosen by playing
greedy-corridor to the end of the episode from each candidate); ``greedy-rollout-start`` (the same
rollout for an episode's first few team steps only: which way each robot sets off);
``random``; ``boustrophedon``; the shipped
learned baselines of :data:`LEARNED_MODELS` (``learned``, ``learned-32``); and ``KIND:PATH`` for a
trained model (``ppo``, ``maskable-ppo``, ``bc`` and ``mappo`` zips, loaded by
``train.sb3_policy.load_policy`` / ``train.mappo_policy.load_policy``, need the ``train`` extra;
``rllib:DIR``, an RLlib checkpoint loaded by ``train.rllib.policy.load_policy``, needs the
``rllib`` extra).
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from baselines.policy import Policy

#: Trained-model kinds, each loaded by ``module:function(path, kind) -> Policy``.
MODEL_KINDS = {
    "ppo": "train.sb3_policy:load_policy",
    "maskable-ppo": "train.sb3_policy:load_policy",
    "bc": "train.sb3_policy:load_policy",
    "mappo": "train.mappo_policy:load_policy",
    "rllib": "train.rllib.policy:load_policy",
}

#: Model kinds whose PATH is a directory (an RLlib checkpoint), not a file.
DIRECTORY_KINDS = frozenset({"rllib"})

#: The source checkout: shipped models live under its ``docs/training/``.
REPO_ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class ShippedModel:
    """A trained model shipped with the repository, usable by name.

    Attributes:
        kind: A key of :data:`MODEL_KINDS`.
        path: The model zip, relative to the repository root.
        note: What it is (trained on what, by which recipe).
    """

    kind: str
    path: str
    note: str


#: The best shipped model per name: ``evaluate --policies learned`` compares against the learned
#: baseline without knowing its path or kind. ``learned-32`` is the 32 x 32 DAgger model (the
#: ``greedy-sweep`` student with the ``work_relative`` channel, a fresh actor trained on 32 x 32
#: maps, 4 robots; better on ``validation-32`` than the ``greedy-team`` student before it,
#: ``docs/training/dagger-32/``); ``learned`` is the student of the ``greedy-corridor``
#: teacher with the ``work_relative`` channel after BC and 8 DAgger rounds in 30 CPU minutes
#: (better on ``validation-16`` than the ``greedy-sweep`` students with and without the channel,
#: ``docs/training/dagger-sweep-relative/`` and ``docs/training/dagger-sweep-rounds/``).
LEARNED_MODELS: dict[str, ShippedModel] = {
    "learned": ShippedModel(
        "mappo",
        "docs/training/dagger-corridor-relative/model.zip",
        "BC + 8 DAgger rounds of greedy-corridor with the work_distance / region_distance / work_relative / teammates "
        "/ last_blocked channels, four 16 x 16 families, 2-4 robots, 30 CPU minutes (benchmarks/train_dagger_recipe.py "
        "--teacher greedy-corridor --work-relative --budget-clock cpu --minutes 30 --dagger-rounds 8 --epochs 4 "
        "--dagger-epochs 2 --dagger-episodes 64)",
    ),
    "learned-32": ShippedModel(
        "mappo",
        "docs/training/dagger-32-relative/model.zip",
        "a fresh actor, BC + 5 DAgger rounds of greedy-sweep with the work_distance / work_relative / "
        "region_distance / teammates / last_blocked channels, six 32 x 32 families (mazes twice), 4 robots, "
        "35 CPU minutes "
        "(benchmarks/train_dagger_recipe.py --size 32 --teacher greedy-sweep --work-relative --init-from none; "
        "see docs/training-32.md)",
    ),
    "learned-rl": ShippedModel(
        "mappo",
        "docs/training/scratch-relative/model.zip",
        "MAPPO from scratch, no teacher: work_distance / work_relative / teammates / last_blocked channels, "
        "four 16 x 16 families, 2-4 robots, 30 CPU minutes (benchmarks/train_mappo_recipe.py --variant "
        "scratch-channels --work-relative --n-minibatches 8 --budget-clock cpu)",
    ),
}


def _scripted() -> dict[str, Callable[[], Policy]]:
    from baselines.boustrophedon import BoustrophedonPolicy
    from baselines.expert import ExpertPolicy
    from baselines.greedy import GreedyPolicy
    from baselines.greedy_rollout import GreedyRolloutPolicy, GreedyRolloutStartPolicy
    from baselines.greedy_sweep import GreedyCorridorPolicy, GreedySweepPolicy
    from baselines.greedy_team import GreedyTeamPolicy
    from baselines.random_policy import RandomPolicy
    from planners import PRESETS

    table: dict[str, Callable[[], Policy]] = {name: functools.partial(ExpertPolicy, method=name) for name in PRESETS}
    table["expert-replan"] = functools.partial(ExpertPolicy, method="expert", replan=True)
    table.update(greedy=GreedyPolicy, random=RandomPolicy, boustrophedon=BoustrophedonPolicy)
    table["greedy-team"] = GreedyTeamPolicy
    table["greedy-sweep"] = GreedySweepPolicy
    table["greedy-corridor"] = GreedyCorridorPolicy
    table["greedy-rollout"] = GreedyRolloutPolicy
    table["greedy-rollout-start"] = GreedyRolloutStartPolicy
    return table


def policy_names() -> list[str]:
    """Names :func:`make_policy` accepts (besides ``KIND:PATH`` model specs)."""
    return [*_scripted(), *LEARNED_MODELS, *(f"{kind}:PATH" for kind in MODEL_KINDS)]


def is_model_spec(spec: str) -> bool:
    """Whether ``spec`` names a trained model (``KIND:PATH`` or a :data:`LEARNED_MODELS` name)."""
    return ":" in spec or spec in LEARNED_MODELS


def model_file(spec: str) -> tuple[str, Path]:
    """The kind and model zip a model spec names (``KIND:PATH`` or a :data:`LEARNED_MODELS`
    name), checked: a known kind and an existing file, else a :class:`ValueError` naming it."""
    if spec in LEARNED_MODELS:
        shipped = LEARNED_MODELS[spec]
        path = REPO_ROOT / shipped.path
        if not path.is_file():
            raise ValueError(
                f"policy {spec!r} is the shipped model {shipped.path}, which is not here ({path}): the shipped "
                "models come with the source checkout (docs/training/); pass KIND:PATH to a model file instead"
            )
        return shipped.kind, path
    kind, _, path_text = spec.partition(":")
    if kind not in MODEL_KINDS:
        raise ValueError(f"unknown model kind {kind!r} in {spec!r}; kinds: {', '.join(MODEL_KINDS)}")
    if not path_text:
        raise ValueError(f"policy spec {spec!r} needs a model path after '{kind}:'")
    if kind in DIRECTORY_KINDS:
        if not Path(path_text).is_dir():
            raise ValueError(f"policy {spec!r}: no checkpoint directory {path_text}")
    elif not Path(path_text).is_file():
        raise ValueError(f"policy {spec!r}: no model file {path_text}")
    return kind, Path(path_text)


def _load_model(spec: str, kind: str, path: str | Path) -> Policy:
    module_name, _, function = MODEL_KINDS[kind].partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ValueError(
            f"loading {spec!r} needs the training extra: pip install 'coverage-envs[train]' ({error})"
        ) from None
    policy: Policy = getattr(module, function)(path, kind)
    return policy


def make_policy(spec: str) -> Policy:
    """A fresh policy from its name (see the module docstring)."""
    if is_model_spec(spec):
        kind, path = model_file(spec)
        # A KIND:PATH model keeps the path it was given (its label); a shipped one its name.
        policy = _load_model(spec, kind, path if spec in LEARNED_MODELS else spec.partition(":")[2])
        if spec in LEARNED_MODELS:
            policy.name = spec
        return policy
    table = _scripted()
    if spec not in table:
        raise ValueError(f"unknown policy {spec!r}; choose from {', '.join(policy_names())}")
    return table[spec]()
