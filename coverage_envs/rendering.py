"""Rendering of a coverage episode's :class:`Frame`: ``rgb_array``, ``ansi``, ``human``.

The renderer reads only a :class:`Frame` (the eight fields it draws), which the adapters make
from the engine (:func:`coverage_envs.core_env.frame_of`), so it knows nothing of the engine.

``rgb_array`` is pure numpy with a tile cache (as Minigrid does): one pre-drawn
``tile x tile`` image per cell kind (free, obstacle, covered by robot ``k``) and per robot and
heading, assembled by fancy indexing. ``human`` shows the same image in a pygame window;
pygame is imported only there and a missing install raises
:class:`gymnasium.error.DependencyNotInstalled` with the command that fixes it.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

FREE_RGB = (245, 245, 245)
OBSTACLE_RGB = (45, 45, 50)
GRID_RGB = (205, 205, 210)
NOSE_RGB = (20, 20, 20)
#: Robot colours (tab10); more robots get evenly spaced hues.
ROBOT_RGB = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
PIP_HINT = 'pip install "coverage-envs[render]"  (or: pip install pygame)'


@dataclass(frozen=True)
class Frame:
    """One step of an episode as the renderer draws it.

    Attributes:
        obstacles: ``(rows, cols)`` bool.
        covered_by: ``(rows, cols)`` int: the robot that covered each cell first, -1 if none.
        positions: ``(n_robots, 2)`` int ``(row, col)``.
        headings: ``(n_robots,)`` int: 0 none, 1 up, 2 left, 3 down, 4 right.
        steps, max_cycles: The step and the truncation step (the ``ansi`` header).
        n_covered, n_reachable: Covered and reachable cells (the ``ansi`` header).
    """

    obstacles: np.ndarray
    covered_by: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    steps: int
    max_cycles: int
    n_covered: int
    n_reachable: int


def robot_colours(n_robots: int) -> np.ndarray:
    """``(n_robots, 3)`` uint8 colours, one per robot."""
    colours = [ROBOT_RGB[k] for k in range(min(n_robots, len(ROBOT_RGB)))]
    extra = n_robots - len(colours)
    for k in range(extra):
        r, g, b = colorsys.hsv_to_rgb((k * 0.618034) % 1.0, 0.75, 0.85)
        colours.append((int(r * 255), int(g * 255), int(b * 255)))
    return np.array(colours, dtype=np.uint8).reshape(n_robots, 3)


class Renderer:
    """Draws one core; caches tiles per cell kind and per (robot, heading).

    Args:
        n_robots: Number of robots (fixes the palette).
        tile_size: Pixels per cell side.
        fps: Frame rate of the ``human`` window.
    """

    def __init__(self, n_robots: int, tile_size: int = 16, fps: int = 8) -> None:
        self.n_robots = n_robots
        self.tile_size = tile_size
        self.fps = fps
        self.colours = robot_colours(n_robots)
        # Cell tiles: 0 free, 1 obstacle, 2 + k covered by robot k.
        fills = np.vstack([np.array([FREE_RGB, OBSTACLE_RGB], dtype=np.uint8), self._pale(self.colours)])
        self._cell_tiles = np.stack([self._cell_tile(fill) for fill in fills])
        self._robot_tiles: dict[tuple[int, int], np.ndarray] = {}
        self._window: Any = None
        self._clock: Any = None

    # -- tiles -----------------------------------------------------------------------------
    @staticmethod
    def _pale(colours: np.ndarray) -> np.ndarray:
        return (0.45 * colours + 0.55 * 255).astype(np.uint8)

    def _cell_tile(self, fill: np.ndarray) -> np.ndarray:
        tile = np.empty((self.tile_size, self.tile_size, 3), dtype=np.uint8)
        tile[:] = fill
        tile[0, :] = GRID_RGB
        tile[:, 0] = GRID_RGB
        return tile

    def robot_tile(self, robot: int, heading: int) -> np.ndarray:
        """The tile of ``robot`` with ``heading`` (0 none, 1 up, 2 left, 3 down, 4 right), cached."""
        key = (robot, heading)
        tile = self._robot_tiles.get(key)
        if tile is None:
            size = self.tile_size
            tile = self._cell_tiles[2 + robot].copy()
            centre = (size - 1) / 2.0
            yy, xx = np.mgrid[0:size, 0:size]
            radius = 0.38 * size
            tile[(yy - centre) ** 2 + (xx - centre) ** 2 <= radius**2] = self.colours[robot]
            half = max(1.0, size / 10.0)
            if heading:
                # A dark bar from the centre to the rim in the heading direction.
                d_row, d_col = ((-1, 0), (0, -1), (1, 0), (0, 1))[heading - 1]
                along = (yy - centre) * d_row + (xx - centre) * d_col
                across = (yy - centre) * d_col - (xx - centre) * d_row
                tile[(along >= 0) & (along <= radius) & (np.abs(across) <= half)] = NOSE_RGB
            self._robot_tiles[key] = tile
        return tile

    # -- modes -----------------------------------------------------------------------------
    def rgb_array(self, frame: Frame) -> np.ndarray:
        """``(rows * tile, cols * tile, 3)`` uint8: obstacles, cells coloured by the robot that
        covered them, robots with a bar pointing along their heading."""
        obstacles = frame.obstacles
        rows, cols = obstacles.shape
        size = self.tile_size
        codes = np.where(obstacles, 1, 0)
        owner = frame.covered_by
        codes = np.where(owner >= 0, owner.astype(np.intp) + 2, codes)
        image = self._cell_tiles[codes].transpose(0, 2, 1, 3, 4).reshape(rows * size, cols * size, 3)
        cells = image.reshape(rows, size, cols, size, 3).transpose(0, 2, 1, 3, 4)  # a view
        positions = frame.positions
        headings = frame.headings
        tiles = np.stack([self.robot_tile(k, int(h)) for k, h in enumerate(headings.tolist())])
        cells[positions[:, 0], positions[:, 1]] = tiles
        return image

    def ansi(self, frame: Frame) -> str:
        """Text: ``#`` obstacle, ``.`` uncovered, ``a``-``z`` covered by robot 0-25 (cycling),
        ``A``-``Z`` the robots, under a header line with the step and the coverage."""
        owner = frame.covered_by
        chars = np.where(frame.obstacles, "#", ".").astype("<U1")
        letters = np.array([chr(ord("a") + k % 26) for k in range(self.n_robots)])
        chars = np.where(owner >= 0, letters[np.maximum(owner, 0)], chars)
        positions = frame.positions
        chars[positions[:, 0], positions[:, 1]] = [chr(ord("A") + k % 26) for k in range(self.n_robots)]
        header = f"step {frame.steps}/{frame.max_cycles}  coverage {frame.n_covered}/{frame.n_reachable}"
        return header + "\n" + "\n".join("".join(row) for row in chars) + "\n"

    def human(self, frame: Frame) -> None:
        """Show the frame in a pygame window (opened on first use)."""
        pygame = import_pygame()
        image = self.rgb_array(frame)
        if self._window is None:
            pygame.init()
            pygame.display.init()
            pygame.display.set_caption("GridCoverage")
            self._window = pygame.display.set_mode((image.shape[1], image.shape[0]))
            self._clock = pygame.time.Clock()
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(image.transpose(1, 0, 2)))
        self._window.blit(surface, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        """Close the pygame window, if one is open."""
        if self._window is not None:
            pygame = import_pygame()
            pygame.display.quit()
            pygame.quit()
            self._window = None
            self._clock = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_window"] = None
        state["_clock"] = None
        return state


def import_pygame() -> Any:
    """Import pygame, or raise :class:`DependencyNotInstalled` saying how to install it."""
    try:
        import pygame
    except ImportError as error:
        raise DependencyNotInstalled(f"pygame is not installed; run `{PIP_HINT}`") from error
    return pygame
