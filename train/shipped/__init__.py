"""The trained models shipped with the package: ``learned``, ``learned-32``, ``learned-rl`` and
``learned-online``.

Each has a folder of its name here, installed as package data: ``model.zip`` (a MAPPO zip with
its observation settings), ``MODEL_CARD.md`` (the recipe command, the observation settings, the
held-out figures) and ``learning_curve.png``. :mod:`baselines.registry` finds them by name
through the ``coverage_envs.shipped_models`` entry points of ``pyproject.toml``, which point at
the :class:`~baselines.registry.ShippedModel` values below.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from baselines.registry import ShippedModel


def model_path(name: str) -> Path:
    """The installed ``model.zip`` of the shipped model ``name`` (its folder in this package)."""
    return Path(str(files(__name__).joinpath(name, "model.zip")))


learned = ShippedModel(
    "mappo",
    model_path("learned"),
    "BC + 8 DAgger rounds of greedy-corridor with the work_distance / region_distance / work_relative / teammates "
    "/ last_blocked channels, four 16 x 16 families, 2-4 robots, 30 CPU minutes (coverage-envs train dagger)",
)

learned_32 = ShippedModel(
    "mappo",
    model_path("learned-32"),
    "a fresh actor, BC + 5 DAgger rounds of greedy-sweep with the work_distance / work_relative / "
    "region_distance / teammates / last_blocked channels, six 32 x 32 families (mazes twice), 4 robots, "
    "35 CPU minutes (coverage-envs train dagger --size 32)",
)

learned_rl = ShippedModel(
    "mappo",
    model_path("learned-rl"),
    "MAPPO from scratch, no teacher: work_distance / work_relative / teammates / last_blocked channels, "
    "four 16 x 16 families, 2-4 robots, 30 CPU minutes (coverage-envs train mappo --recipe learned-rl)",
)

learned_online = ShippedModel(
    "mappo",
    model_path("learned-online"),
    "for maps the robots sense as they go (sensing_radius): BC + 5 DAgger rounds of greedy-sweep on the team's "
    "known map, the work_distance / work_relative / region_distance / teammates / last_blocked channels on the "
    "known map and the unknown channel, six 32 x 32 families at sensing radius 2 and 4, 4 robots "
    "(coverage-envs train dagger --size 32 --sensing-radius 2,4)",
)
