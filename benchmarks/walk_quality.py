"""Where the expert's makespan goes: each robot's walk against its own territory's certified bound.

For every robot of an ``expert`` plan, ``relaxation_lower_bound(territory, [start])`` bounds the
fastest coverage of its territory alone, so ``walk time / own bound`` measures the walk (how
far it is from the best walk of that territory at most), independently of the division. A map
whose robots all sit near 1.0 while the plan's certified gap is high loses in the division;
one with high ratios loses in the walks. Usage::

    python benchmarks/walk_quality.py                       # bundled hard maps, 4 and 8 robots
    python benchmarks/walk_quality.py --maps den312d --robots 4 --seeds 3
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from coverage_envs.lower_bounds import relaxation_lower_bound
from coverage_envs.map_io import load_map
from coverage_envs.starts import resolve_starts
from planners import plan

DEFAULT_MAPS = "den312d,random-64-64-10,warehouse-10-20-10-2-1,room-32-32-4,paper-c"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", default=DEFAULT_MAPS, help="comma list of bundled maps or files")
    parser.add_argument("--robots", default="4,8", help="comma list of robot counts")
    parser.add_argument("--seeds", type=int, default=3, help="start seeds per map and robot count")
    args = parser.parse_args()
    began = time.perf_counter()
    lines = [
        "| map | robots | robot walks | walk / own bound: min | mean | max | certified gap mean "
        "| kinds of the worst walks |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in args.maps.split(","):
        grid = load_map(name)
        for n in (int(k) for k in args.robots.split(",")):
            ratios: list[float] = []
            gaps: list[float] = []
            worst: Counter[str] = Counter()
            for seed in range(args.seeds):
                starts = resolve_starts(grid, "spread", n, np.random.default_rng(seed))
                result = plan(grid, starts, method="expert", seed=seed, certify=True)
                gaps.append(result.metrics["relaxation_gap"])
                mine = []
                for i, robot in enumerate(result.robots):
                    bound = relaxation_lower_bound(result.assignment == i, [robot.start])
                    mine.append(robot.time / bound if bound > 0 else 1.0)
                ratios += mine
                worst[result.diagnostics["walks"][int(np.argmax(mine))]] += 1
            kinds = ", ".join(f"{k} {v}" for k, v in worst.most_common())
            lines.append(
                f"| {name} | {n} | {len(ratios)} | {min(ratios):.3f} | {np.mean(ratios):.3f} | {max(ratios):.3f} "
                f"| {np.mean(gaps):.3f} | {kinds} |"
            )
    print("\n".join(lines))
    print(f"\n_({time.perf_counter() - began:.0f} s to build)_")


if __name__ == "__main__":
    main()
