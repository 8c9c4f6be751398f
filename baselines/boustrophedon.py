"""Boustrophedon ("ox-turning") sweeps over each robot's territory of the expert's division.

The territory of each robot comes from the planner (DARP division plus the small cells it
hands out); inside it the robot sweeps row by row, alternating direction, and walks a shortest
path inside its territory whenever the next cell of the sweep is not adjacent. A scripted peer
that keeps the expert's division but replaces spanning-tree coverage with lawnmower sweeps.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csgraph

from baselines.path_follower import PathFollowerPolicy
from baselines.policy import EnvView
from coverage_envs.grid_graph import grid_graph
from coverage_envs.grid_map import Cell


def sweep_path(territory: np.ndarray, start: Cell) -> list[Cell]:
    """A path from ``start`` through every cell of ``territory`` (4-connected bool mask)."""
    rows, cols = territory.shape
    cells = np.argwhere(territory)
    # Serpentine order: rows top to bottom, even rows left to right, odd rows right to left.
    key_col = np.where(cells[:, 0] % 2 == 0, cells[:, 1], cols - 1 - cells[:, 1])
    order = cells[np.lexsort((key_col, cells[:, 0]))]
    flat_free = np.flatnonzero(territory.ravel())
    node_of = np.full(rows * cols, -1, dtype=np.int64)
    node_of[flat_free] = np.arange(flat_free.size)
    graph = grid_graph(territory)
    visited = np.zeros(territory.shape, dtype=bool)
    path: list[Cell] = [start]
    visited[start] = True
    for r, c in order:
        if visited[r, c]:
            continue
        cr, cc = path[-1]
        if abs(cr - r) + abs(cc - c) == 1:
            path.append((int(r), int(c)))
            visited[r, c] = True
            continue
        source = int(node_of[cr * cols + cc])
        goal = int(node_of[r * cols + c])
        _, pred = csgraph.dijkstra(graph, indices=source, unweighted=True, return_predecessors=True)
        hops = [goal]
        while hops[-1] != source:
            previous = int(pred[hops[-1]])
            if previous < 0:
                raise ValueError(f"territory cell {(int(r), int(c))} is not connected to {start}")
            hops.append(previous)
        for node in reversed(hops[:-1]):
            cell = divmod(int(flat_free[node]), cols)
            path.append((int(cell[0]), int(cell[1])))
            visited[cell] = True
    return path


class BoustrophedonPolicy(PathFollowerPolicy):
    """Lawnmower sweeps over each robot's territory of the ``division`` planner preset."""

    name = "boustrophedon"

    def __init__(self, division: str = "expert", seed: int = 0) -> None:
        super().__init__()
        self.division = division
        self.seed = seed

    def plan_paths(self, view: EnvView) -> list[list[Cell]]:
        from planners import plan

        division = plan(view.grid_map, view.starts, method=self.division, seed=self.seed)
        assignment = np.asarray(division.assignment)
        return [sweep_path(assignment == robot, start) for robot, start in enumerate(view.starts)]
