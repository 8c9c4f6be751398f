"""The local search across robots (``plan(local_search=True)``) against the expert without it.

Two tables, each plan made with and without the stage in one process, alternating which goes
first so that a slow or quiet phase of a shared machine falls on both:

* ``gaps``: every bundled map (or ``--maps``) with 4 and 8 robots, spread starts, ``--seeds``
  seeds: the certified gap (makespan over ``relaxation_lower_bound`` rounded up to the time
  step, the bound of ``plan(certify=True)``, the same for both plans) without and with the
  stage, the moves it kept and the planning seconds of both; then the means over the seeds per
  map and robot count, and the mean certified gaps per robot count and over all rows.
* ``timing``: the planning-time maps of ``planner_tables.py --only timing`` at ``--size``
  (default 64: ``random-64-64-10``, ``random-64-64-30``, ``blobs-64-64-30``, map seed = start
  seed) with ``--robots`` robots: planning seconds without and with, the ratio of their sums, the range of
  the per-plan ratios, and the mean gaps (makespan over ``ceil(N / n) - 1``).

Usage::

    python benchmarks/planner_local_search.py --seeds 1
    python benchmarks/planner_local_search.py --only timing --seeds 3 --robots 8
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from planner_tables import machine_reference, spread

from coverage_envs.grid_map import GridMap
from coverage_envs.map_generators import generator_from_spec
from coverage_envs.map_io import bundled_map_names, load_map
from planners import Plan, plan

#: The planning-time maps (``planner_tables.py --only timing``) of side ``S``.
TIMING_MAPS = ("random-S-S-10", "random-S-S-30", "blobs-S-S-30")


def pair(grid: GridMap, starts: list[tuple[int, int]], seed: int, first_with: bool, certify: bool) -> tuple[Plan, Plan]:
    """``(without, with)`` the stage, the one with it planned first when ``first_with``; the
    plan without it certified when ``certify``."""
    runs: dict[bool, Plan] = {}
    for on in (True, False) if first_with else (False, True):
        runs[on] = plan(grid, starts, method="expert", seed=seed, local_search=on, certify=certify and not on)
    return runs[False], runs[True]


def gaps(names: list[str], seeds: int) -> list[str]:
    """The ``gaps`` table (module docstring), printed row by row; the means."""
    print("| map | robots | seed | makespan | with | certified gap | with | moves | plan s | with |")
    print("|---|---|---|---|---|---|---|---|---|---|", flush=True)
    rows: dict[int, list[tuple[float, float]]] = {4: [], 8: []}
    per_map: dict[tuple[str, int], list[tuple[float, float, float, float]]] = {}
    k = 0
    for name in names:
        grid = load_map(name)
        for n in (4, 8):
            for seed in range(seeds):
                without, with_it = pair(grid, spread(grid, n, seed), seed, first_with=bool(k % 2), certify=True)
                k += 1
                bound = without.metrics["relaxation_lower_bound"]
                a, b = without.metrics["makespan"], with_it.metrics["makespan"]
                rows[n].append((a / bound, b / bound))
                per_map.setdefault((name, n), []).append(
                    (a / bound, b / bound, without.planning_time, with_it.planning_time)
                )
                print(
                    f"| {name} | {n} | {seed} | {a:.1f} | {b:.1f} | {a / bound:.3f} | {b / bound:.3f} "
                    f"| {len(with_it.diagnostics['local_search_moves'])} | {without.planning_time:.2f} "
                    f"| {with_it.planning_time:.2f} |",
                    flush=True,
                )
    lines = ["", "| map | robots | certified gap mean | with | plan s mean | with |", "|---|---|---|---|---|---|"]
    for (name, n), values in per_map.items():
        m = np.mean(np.array(values), axis=0)
        lines.append(f"| {name} | {n} | {m[0]:.3f} | {m[1]:.3f} | {m[2]:.2f} | {m[3]:.2f} |")
    lines += ["", "| robots | rows | mean certified gap | with |", "|---|---|---|---|"]
    every = rows[4] + rows[8]
    for label, group in (("4", rows[4]), ("8", rows[8]), ("4 and 8", every)):
        if group:
            mean = np.mean(np.array(group), axis=0)
            lines.append(f"| {label} | {len(group)} | {mean[0]:.4f} | {mean[1]:.4f} |")
    return lines


def timing(seeds: int, robots: list[int], size: int) -> None:
    """The ``timing`` table (module docstring), printed row by row."""
    print("| robots | plans | plan s mean | with | time ratio (sums) | per plan min | max | gap mean | with |")
    print("|---|---|---|---|---|---|---|---|---|", flush=True)
    k = 0
    for n in robots:
        secs: list[tuple[float, float]] = []
        gap: list[tuple[float, float]] = []
        for spec in TIMING_MAPS:
            make = generator_from_spec(spec.replace("S", str(size)))
            for seed in range(seeds):
                grid = make(np.random.default_rng(seed))
                without, with_it = pair(grid, spread(grid, n, seed), seed, first_with=bool(k % 2), certify=False)
                k += 1
                secs.append((without.planning_time, with_it.planning_time))
                gap.append((without.metrics["optimality_gap"], with_it.metrics["optimality_gap"]))
        s, g = np.array(secs), np.array(gap)
        ratios = s[:, 1] / s[:, 0]
        print(
            f"| {n} | {len(secs)} | {s[:, 0].mean():.2f} | {s[:, 1].mean():.2f} | {s[:, 1].sum() / s[:, 0].sum():.2f} "
            f"| {ratios.min():.2f} | {ratios.max():.2f} | {g[:, 0].mean():.4f} | {g[:, 1].mean():.4f} |",
            flush=True,
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("gaps", "timing"), help="one table (default both)")
    parser.add_argument("--seeds", type=int, default=1, help="start seeds per map and robot count")
    parser.add_argument("--maps", nargs="*", help="bundled maps of the gaps table (default all)")
    parser.add_argument("--robots", type=int, nargs="*", default=[8], help="robots of the timing table")
    parser.add_argument("--size", type=int, default=64, help="map side of the timing table")
    args = parser.parse_args()
    began = time.perf_counter()
    print(f"load average {os.getloadavg()[0]:.2f}; machine reference {machine_reference():.2f} s\n", flush=True)
    if args.only in (None, "gaps"):
        print("\n".join(gaps(args.maps or bundled_map_names(), args.seeds)) + "\n", flush=True)
    if args.only in (None, "timing"):
        timing(args.seeds, args.robots, args.size)
        print()
    print(f"load average {os.getloadavg()[0]:.2f}; machine reference {machine_reference():.2f} s")
    print(f"_({time.perf_counter() - began:.0f} s to build)_")


if __name__ == "__main__":
    main()
