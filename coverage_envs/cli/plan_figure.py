"""Figure of a coverage plan (Huang, Li and Zhao, Figures 6 and 7): map, regions, paths, small cells.

Matplotlib is imported lazily (Agg backend) so the planners stay free of plotting code.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from coverage_envs.grid_map import GridMap

if TYPE_CHECKING:
    from planners import Plan


def draw_plan(grid_map: GridMap, result: Plan, out: str | Path, title: str | None = None) -> Path:
    """Write a PNG of ``result`` on ``grid_map``.

    Obstacles are black, each robot's territory is tinted in its colour (small cells in a
    darker shade, with a dot), its path is drawn on top (start marked with a circle, end with
    a cross).

    Args:
        grid_map: The planned map.
        result: The plan.
        out: PNG file to write.
        title: Figure title (defaults to a one-line summary of the metrics).

    Returns:
        The written path.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError("drawing plans needs matplotlib: pip install 'coverage-envs[render]'") from error

    rows, cols = grid_map.shape
    n = len(result.robots)
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    colours = np.array([cmap(i % cmap.N)[:3] for i in range(n)])
    image = np.ones((rows, cols, 3))
    owned = result.assignment >= 0
    image[owned] = 0.55 + 0.45 * colours[result.assignment[owned]]
    tinted = owned & result.small_cells
    image[tinted] = 0.3 + 0.45 * colours[result.assignment[tinted]]  # small cells: a darker shade
    image[grid_map.obstacles] = 0.0
    scale = max(4.0, min(12.0, 64.0 / max(rows, cols) * 6.0))
    fig, ax = plt.subplots(figsize=(scale * cols / max(rows, cols) + 0.5, scale * rows / max(rows, cols) + 0.8))
    ax.imshow(image, interpolation="nearest", extent=(-0.5, cols - 0.5, rows - 0.5, -0.5))
    small = np.argwhere(result.small_cells)
    if small.size:
        ax.scatter(small[:, 1], small[:, 0], s=max(2.0, 600.0 / max(rows, cols)), c="0.15", marker=".", lw=0)
    width = max(0.6, 2.5 * 32.0 / max(rows, cols))
    for i, robot in enumerate(result.robots):
        path = np.asarray(robot.path)
        colour = 0.6 * colours[i]
        ax.plot(path[:, 1], path[:, 0], "-", color=colour, lw=width)
        ax.plot(path[0, 1], path[0, 0], "o", color=colour, ms=2.5 * width + 2, mec="white")
        ax.plot(path[-1, 1], path[-1, 0], "x", color=colour, ms=2.5 * width + 2)
    metrics = result.metrics
    if title is None:
        title = (
            f"{grid_map.name or 'map'} · {result.options.get('method', '')} · {n} robots · "
            f"coverage {metrics['coverage_rate'] * 100:.1f}% · makespan {metrics['makespan']:.1f} "
            f"(LB {metrics['lower_bound']:.0f})"
        )
    ax.set_title(title, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
