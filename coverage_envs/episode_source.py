"""Where an episode's map and starts come from: a fixed map or a generator, and the starts mode.

:class:`EpisodeSource` loads a fixed map once and calls a generator once per episode, both
from the caller's RNG, and checks ``n_robots`` / ``view_radius`` against the map before any
engine or space is built.
"""

from __future__ import annotations

import numpy as np

from coverage_envs.env_config import EnvConfig, MapGenerator
from coverage_envs.grid_map import Cell, GridMap
from coverage_envs.map_io import load_map
from coverage_envs.starts import resolve_starts


class EpisodeSource:
    """Draws the map and the starts of each episode from an RNG, as ``config`` asks.

    A fixed map is loaded once, here; a generator is called once per :meth:`draw`.
    """

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.fixed_map: GridMap | None = load_map(config.map) if config.map is not None else None
        self.generator: MapGenerator | None = config.map_generator()
        #: The maps' ``(rows, cols)``, once known (a fixed map, or a spec generator's first map).
        self.shape: tuple[int, int] | None = None
        if self.fixed_map is not None:
            self.shape = self.fixed_map.shape
            config.check_fits(self.shape, self.fixed_map.n_free)
        elif config.generator is None or isinstance(config.generator, str):
            # A spec generator is a pure function of its RNG: probing it costs one map and lets a
            # bad n_robots / view_radius fail here, before any per-robot space is built. (A user
            # callable is not probed here: it may keep state; its maps are checked at reset.)
            self.shape = self.probe_shape()
            config.check_fits(self.shape, self.shape[0] * self.shape[1])

    def draw(self, rng: np.random.Generator) -> tuple[GridMap, list[Cell]]:
        """A map (fixed or generated from ``rng``) and validated starts (drawn from ``rng``)."""
        if self.fixed_map is not None:
            grid_map = self.fixed_map
        else:
            assert self.generator is not None
            grid_map = self.generator(rng)
            if not isinstance(grid_map, GridMap):
                raise ValueError(f"the map generator returned {type(grid_map).__name__}, not a GridMap")
        starts = resolve_starts(grid_map, self.config.starts, self.config.n_robots, rng)
        return grid_map, starts

    def probe_shape(self) -> tuple[int, int]:
        """The ``(rows, cols)`` of this source's maps (a generator is run once with seed 0)."""
        if self.shape is None:
            assert self.generator is not None
            self.shape = self.generator(np.random.default_rng(0)).shape
        return self.shape


__all__ = ["EpisodeSource"]
