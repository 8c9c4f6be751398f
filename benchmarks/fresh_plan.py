"""One expert plan in this (fresh) process: planning time, CPU seconds, makespan and a digest.

The map and starts are those of ``benchmarks/planner_scale.py`` (10 % single-cell random
obstacles, spread starts, ``--seed``). A fresh process pays numba's loading of the compiled
kernels from its on-disk cache inside the first plan's ``planning_time``; ``--twice`` plans the
same map again in the same process (kernels loaded), ``--warm`` plans a 48 x 48 map first. The
digest (sha256 of every path and the territories) shows that two revisions make the same plan.
Fill the kernel cache first (any plan, e.g. ``--size 48 --robots 8``).

```
PYTHONPATH=$PWD python benchmarks/fresh_plan.py                     # 256 x 256, 128 robots
PYTHONPATH=$PWD python benchmarks/fresh_plan.py --size 512 --robots 16 --twice
```

Prints one JSON line per plan: ``planning_time`` (s), ``cpu`` (user + system seconds of this
process and its finished children, the walk workers), ``makespan``, ``digest``, ``load`` (the
1-minute load average before the plan). Every plan is checked as there (``check_plan``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os

import numpy as np
from planner_scale import OBSTACLE_RATIO, check_plan, cpu_seconds


def digest(paths: list[list[tuple[int, int]]], assignment: np.ndarray) -> str:
    """sha256 (16 hex digits) of the paths and the territories."""
    found = hashlib.sha256(json.dumps([[list(map(int, c)) for c in p] for p in paths]).encode())
    found.update(np.ascontiguousarray(assignment, dtype=np.int64).tobytes())
    return found.hexdigest()[:16]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256, help="cells a side (default: %(default)s)")
    parser.add_argument("--robots", type=int, default=128, help="robots (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the map and the starts (default: %(default)s)")
    parser.add_argument("--method", default="expert", help="planner preset (default: %(default)s)")
    parser.add_argument("--twice", action="store_true", help="plan the map a second time in this process")
    parser.add_argument("--warm", action="store_true", help="plan a 48 x 48 map first (loads the kernels)")
    args = parser.parse_args(argv)
    if args.size < 4 or args.robots < 1:
        parser.error("--size must be at least 4 and --robots at least 1")

    from coverage_envs.map_generators import random_obstacles
    from coverage_envs.starts import spread_starts
    from planners import plan

    def starts_on(size: int, robots: int) -> tuple:
        grid_map = random_obstacles(np.random.default_rng(args.seed), size, size, OBSTACLE_RATIO)
        return grid_map, spread_starts(grid_map, robots, np.random.default_rng(args.seed))

    grid_map, starts = starts_on(args.size, args.robots)
    if args.warm:
        plan(*starts_on(48, 8), method=args.method)
    for run in range(2 if args.twice else 1):
        load = os.getloadavg()[0]
        before = cpu_seconds()
        result = plan(grid_map, starts, method=args.method)
        cpu = cpu_seconds() - before
        check_plan(np.asarray(grid_map.free), grid_map.reachable_mask(starts), starts, result.paths)
        figures = {
            "run": run,
            "planning_time": round(result.planning_time, 2),
            "cpu": round(cpu, 2),
            "makespan": max(r.time for r in result.robots),
            "digest": digest(result.paths, result.assignment),
            "load": round(load, 2),
        }
        print(json.dumps(figures), flush=True)


if __name__ == "__main__":
    main()
