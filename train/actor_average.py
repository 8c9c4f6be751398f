"""Checkpoint averaging: one MAPPO actor whose weights are the mean of several model zips'.

The rounds of one DAgger run (``--keep-rounds``: ``OUT/round-K.zip``) are nearby points of one
optimisation path (every round refits the same actor further on the grown dataset), and the
student's score moves from round to round about as much as its gap to its teacher. Averaging the
weights of several late rounds (stochastic weight averaging, checkpoint averaging) gives one
actor between them, which acts like a single model (same cost, same ``mappo:PATH`` loader).

:func:`average_models` reads the zips with :func:`train.mappo_policy.read_model`, checks that
they share the actor's architecture (``arch``, ``features_dim``, ``hidden``, ``obs_shape``) and
every observation setting (else a :class:`ValueError` naming the file and the setting), takes the
uniform mean of every actor parameter (:func:`average_parameters`) and writes a new model zip
with :func:`train.mappo_policy.save_model`: the observation settings, ``acting`` and ``info`` of
the *last* input, ``info["averaged"]`` recording what was averaged (each file's path, its
``actor.pt`` SHA-256 and its round). The critic is not averaged (no ``critic.pt``): it plays no
part in acting, and a MAPPO fine-tune from the averaged model starts a fresh critic.

The :class:`~train.mappo_policy.Actor` has no normalisation layers (its state is parameters
only: convolutions and linear layers; max-pool, ReLU and Tanh hold none). A network with
buffers, such as the running mean / variance of a batch norm, is refused: the mean of running
statistics is not the statistics of the averaged network (SWA recomputes them on data).

An existing output file is never replaced unless ``overwrite=True``: the zip is written under a
temporary name in the output's directory, checked to load, and then linked to the output name
(which fails if that name exists) or, with ``overwrite``, renamed over it.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from torch import nn

from train.mappo_policy import Actor, read_model, save_model

#: What ``info["averaged"]["method"]`` says.
AVERAGE_METHOD = "uniform mean of the actor parameters"


def average_parameters(modules: Sequence[nn.Module], names: Sequence[str] | None = None) -> dict[str, torch.Tensor]:
    """The uniform mean of each parameter of ``modules`` (same architecture), as a ``state_dict``.

    Each mean is computed in float64 and returned in the parameter's own dtype.

    Args:
        modules: The networks to average (at least one).
        names: What to call each module in errors (default ``model 0``, ``model 1``, ...).

    Raises:
        ValueError: No modules; a module with buffers (running statistics of a normalisation
            layer, which a mean of would not describe the averaged network); parameters of other
            names, shapes or dtypes than the first module's; a parameter that is not floating point.
    """
    if not modules:
        raise ValueError("nothing to average: give at least one model")
    labels = list(names) if names is not None else [f"model {k}" for k in range(len(modules))]
    if len(labels) != len(modules):
        raise ValueError(f"{len(labels)} names for {len(modules)} modules")
    states = []
    for label, module in zip(labels, modules, strict=True):
        buffers = [name for name, _ in module.named_buffers()]
        if buffers:
            raise ValueError(
                f"{label}: the network has buffers ({', '.join(buffers)}), e.g. running statistics of a "
                "normalisation layer; their mean is not the statistics of the averaged network, so it is not averaged"
            )
        states.append(dict(module.named_parameters()))
    first = states[0]
    for label, state in zip(labels[1:], states[1:], strict=True):
        if state.keys() != first.keys():
            differ = sorted(set(state) ^ set(first))
            raise ValueError(f"{label}: its parameters differ from {labels[0]}'s in {', '.join(differ)}")
        for key, value in state.items():
            if value.shape != first[key].shape or value.dtype != first[key].dtype:
                raise ValueError(
                    f"{label}: parameter {key} is {value.dtype} {tuple(value.shape)}, "
                    f"{labels[0]}'s is {first[key].dtype} {tuple(first[key].shape)}"
                )
    averaged: dict[str, torch.Tensor] = {}
    with torch.no_grad():
        for key, value in first.items():
            if not value.is_floating_point():
                raise ValueError(f"{labels[0]}: parameter {key} is {value.dtype}, not floating point")
            stacked = torch.stack([state[key].detach().to(torch.float64) for state in states])
            averaged[key] = stacked.mean(dim=0).to(value.dtype)
    return averaged


def _check_same_settings(first: tuple[Path, dict[str, Any]], other: tuple[Path, dict[str, Any]]) -> None:
    """A :class:`ValueError` naming ``other``'s file and the first actor or observation setting
    (``actor.hidden``, ``observation.view_radius``, ...) in which it differs from ``first``'s."""
    (first_path, first_meta), (path, meta) = first, other
    for section in ("observation", "actor"):
        mine, theirs = meta[section], first_meta[section]
        for key in sorted(set(mine) | set(theirs)):
            if mine.get(key) != theirs.get(key):
                raise ValueError(
                    f"{path}: {section} setting {key!r} is {mine.get(key)!r}, but {first_path} has "
                    f"{theirs.get(key)!r}; averaged models must share the architecture and the observation settings"
                )


def _actor_digest(path: Path) -> str:
    with zipfile.ZipFile(path) as archive:
        return hashlib.sha256(archive.read("actor.pt")).hexdigest()


def average_models(paths: Sequence[str | Path], out: str | Path, *, overwrite: bool = False) -> Path:
    """Write to ``out`` a MAPPO model zip whose actor is the mean of the actors of ``paths``.

    Args:
        paths: MAPPO model zips (at least one) of the same architecture and observation settings;
            the output keeps the last one's observation settings, ``acting`` and ``info``.
        out: The new model zip; it loads as ``mappo:OUT``.
        overwrite: Replace ``out`` if it exists (else a :class:`FileExistsError`, before any work).

    Returns:
        ``out`` as a :class:`~pathlib.Path`.

    Raises:
        FileNotFoundError: An input that does not exist.
        FileExistsError: ``out`` exists and ``overwrite`` is false.
        ValueError: No inputs; an input that is not a MAPPO model; inputs of another architecture
            or observation setting than the first (the message names the file and the setting).
    """
    target = Path(out)
    sources = [Path(p) for p in paths]
    if not sources:
        raise ValueError("nothing to average: give at least one model zip")
    if target.exists() and not overwrite:
        raise FileExistsError(f"{target} exists; choose another output or ask to overwrite it")
    if target.resolve() in {s.resolve() for s in sources}:
        raise ValueError(f"{target} is one of the models averaged; write the average to another file")
    loaded = [read_model(path)[:2] for path in sources]
    for path, (meta, _) in zip(sources[1:], loaded[1:], strict=True):
        _check_same_settings((sources[0], loaded[0][0]), (path, meta))
    actors = [actor for _, actor in loaded]
    averaged = actors[-1]
    averaged.load_state_dict(average_parameters(actors, [str(p) for p in sources]))
    last = loaded[-1][0]
    info = {
        **last.get("info", {}),
        "averaged": {
            "method": AVERAGE_METHOD,
            "models": [
                {"path": str(path), "actor_sha256": _actor_digest(path), "round": meta.get("info", {}).get("round")}
                for path, (meta, _) in zip(sources, loaded, strict=True)
            ],
        },
    }
    return _write_new(target, averaged, last, info, overwrite)


def _write_new(target: Path, actor: Actor, meta: dict[str, Any], info: dict[str, Any], overwrite: bool) -> Path:
    """Save under a temporary name beside ``target``, check it loads, then move it into place
    (without ``overwrite``: a hard link, which fails if ``target`` appeared meanwhile)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        save_model(temporary, actor, meta["observation"], info=info, acting=meta["acting"])
        read_model(temporary)
        if overwrite:
            os.replace(temporary, target)
        else:
            os.link(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)
    return target
