"""Planning time, peak memory and makespan gap of the expert planner against map size.

``python benchmarks/planner_scale.py [--sizes 256,512,1024,2048] [--robots 16] [--many-robots 128]
[--method expert] [--timeout 900] [--profile DIR]``: for each size ``S`` a map of ``S x S`` cells with
10 % single-cell random obstacles (:func:`coverage_envs.map_generators.random_obstacles`, seed
``--seed``) and ``--robots`` spread starts, plus one ``256 x 256`` run with ``--many-robots``
robots (0: none). Each run is a fresh subprocess (its peak resident memory, ``ru_maxrss``, is
the run's own), stopped after ``--timeout`` seconds. Every plan is checked: paths start at their
robot's start, move between 4-neighbours, never enter an obstacle, and together cover every
reachable cell. Prints a markdown table (progress on stderr):

* ``plan s``: seconds of :func:`planners.plan` (its own ``planning_time``: lower bounds included);
  ``plan CPU s``: the CPU seconds of the run's process (and finished worker processes) meanwhile;
* ``division CPU s``: of those, the CPU seconds in the division (:data:`DIVISION_FUNCTIONS` and
  the refinement's own work, without the walks it evaluates);
* ``peak MB``: the run's peak resident memory;
* ``gap``: makespan / :func:`coverage_envs.lower_bounds.turn_lower_bound`; ``cells gap``:
  makespan / the cell-count bound (``metrics["optimality_gap"]``);
* ``s / cell vs 256``: CPU seconds per reachable cell, relative to the ``256`` row of the same
  robot count (1.0 = linear in the cells);
* ``division kept``: the kind of division the plan kept (``darp``, ``growth``, ``bisection``).

With ``--profile DIR`` each run also writes a cProfile dump ``DIR/plan-S-R.prof``. With
``--division-only`` each run times only the division stages (no walks; the divisions are
checked to be connected, hold their starts and cover every reachable cell).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

OBSTACLE_RATIO = 0.10


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and its finished children (on a shared machine
    a fairer measure than the wall clock)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _positive_ints(flag: str, text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"{flag} must be a comma list of positive integers, got {text!r}") from None
    if not values or min(values) < 1:
        raise SystemExit(f"{flag} must be a comma list of positive integers, got {text!r}")
    return values


def check_plan(free: np.ndarray, reachable: np.ndarray, starts: list[tuple[int, int]], paths: list[list]) -> None:
    """Raise ``AssertionError`` unless every path starts at its start, steps between free
    4-neighbours, and the paths together cover every reachable cell."""
    covered = np.zeros_like(reachable)
    for robot, (start, path) in enumerate(zip(starts, paths)):
        cells = np.asarray(path, dtype=np.int64).reshape(-1, 2)
        begins = cells.shape[0] >= 1 and tuple(cells[0]) == tuple(start)
        assert begins, f"robot {robot}: the path does not begin at its start"
        steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
        assert np.all(steps == 1), f"robot {robot}: a step that is not between 4-neighbours"
        assert free[cells[:, 0], cells[:, 1]].all(), f"robot {robot}: the path enters an obstacle"
        covered[cells[:, 0], cells[:, 1]] = True
    missed = int(np.count_nonzero(reachable & ~covered))
    assert missed == 0, f"{missed} reachable cells are not covered"


#: The division's functions as :mod:`planners.pipeline` calls them (their time, minus the walks
#: the refinement asks for, is the ``division s`` column).
DIVISION_FUNCTIONS = ("prepare_division", "darp", "territories", "growth_division", "bisection_division")


def time_the_division(clock: dict[str, float]) -> None:
    """Wrap the division's functions in :mod:`planners.pipeline` so ``clock["division"]``
    collects their seconds (the refinement's without the walks it evaluates)."""
    import functools

    from planners import pipeline

    def timed(function: Any, walks_inside: bool = False) -> Any:
        @functools.wraps(function)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            began, walked = time.process_time(), clock["walks"]
            if walks_inside:
                args = (*args[:3], timed_walk(args[3]), *args[4:])
            try:
                return function(*args, **kwargs)
            finally:
                clock["division"] += time.process_time() - began - (clock["walks"] - walked)

        return wrapper

    def timed_walk(walk: Any) -> Any:
        def wrapper(*args: Any) -> Any:
            began = time.process_time()
            try:
                return walk(*args)
            finally:
                clock["walks"] += time.process_time() - began

        return wrapper

    for name in DIVISION_FUNCTIONS:
        setattr(pipeline, name, timed(getattr(pipeline, name)))
    pipeline.rebalance_territories = timed(pipeline.rebalance_territories, walks_inside=True)


def run_one(size: int, robots: int, seed: int, method: str, profile: str | None) -> dict[str, Any]:
    """One plan in this process: its figures as a dict (printed as JSON by ``--child``)."""
    import logging

    from coverage_envs.map_generators import random_obstacles
    from coverage_envs.starts import spread_starts
    from planners import plan

    logging.basicConfig(stream=sys.stderr, level=logging.WARNING, format="  [%(name)s] %(message)s")
    logging.getLogger("planners").setLevel(logging.INFO)
    began = time.perf_counter()
    grid_map = random_obstacles(np.random.default_rng(seed), size, size, OBSTACLE_RATIO)
    starts = spread_starts(grid_map, robots, np.random.default_rng(seed))
    print(f"  map and starts: {time.perf_counter() - began:.1f} s", file=sys.stderr, flush=True)
    clock = {"division": 0.0, "walks": 0.0}
    time_the_division(clock)
    cpu = cpu_seconds()
    if profile:
        import cProfile

        profiler = cProfile.Profile()
        result = profiler.runcall(plan, grid_map, starts, method=method)
        Path(profile).mkdir(parents=True, exist_ok=True)
        profiler.dump_stats(str(Path(profile) / f"plan-{size}-{robots}.prof"))
    else:
        result = plan(grid_map, starts, method=method)
    cpu = cpu_seconds() - cpu
    free = np.asarray(grid_map.free)
    reachable = grid_map.reachable_mask(starts)
    check_plan(free, reachable, starts, [r.path for r in result.robots])
    makespan = max(r.time for r in result.robots)
    return {
        "size": size,
        "robots": robots,
        "cells": int(np.count_nonzero(reachable)),
        "seconds": float(result.planning_time),
        "cpu_seconds": cpu,
        "division_seconds": clock["division"],
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "makespan": float(makespan),
        "gap": float(result.metrics["turn_gap"]),
        "cells_gap": float(result.metrics["optimality_gap"]),
        "division": result.diagnostics["division_kind"],
    }


def run_division(size: int, robots: int, seed: int) -> dict[str, Any]:
    """Only the division stages as the expert runs them once (no walks): the steps 1-3 setup,
    one DARP run, its territories and the bisection division, each checked to be connected
    territories holding their starts and covering every reachable cell."""
    from coverage_envs.map_generators import random_obstacles
    from coverage_envs.starts import spread_starts
    from planners.division.bisection import bisection_division
    from planners.paper.darp import DarpOptions, darp
    from planners.paper.regions import territories_valid
    from planners.paper.territories import prepare_division, territories
    from planners.pipeline import candidate_darp_iterations

    grid_map = random_obstacles(np.random.default_rng(seed), size, size, OBSTACLE_RATIO)
    starts = spread_starts(grid_map, robots, np.random.default_rng(seed))
    reachable = grid_map.reachable_mask(starts)
    began, cpu = time.perf_counter(), cpu_seconds()
    setup = prepare_division(reachable, starts)
    options = DarpOptions(max_iter=candidate_darp_iterations(robots))
    result = darp(setup.divided, setup.seeds, weights=setup.weights, rng=np.random.default_rng(seed), options=options)
    divisions = [territories(result.assignment, setup, reachable, starts), bisection_division(reachable, starts)]
    seconds, cpu = time.perf_counter() - began, cpu_seconds() - cpu
    for labels in divisions:
        assert territories_valid(labels, starts) and np.array_equal(labels >= 0, reachable), "a bad division"
    return {
        "size": size,
        "robots": robots,
        "cells": int(np.count_nonzero(reachable)),
        "seconds": seconds,
        "cpu_seconds": cpu,
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def run_in_subprocess(size: int, robots: int, args: argparse.Namespace) -> dict[str, Any] | None:
    command = [sys.executable, __file__, "--child", f"{size},{robots}", "--seed", str(args.seed)]
    command += ["--method", args.method]
    if args.division_only:
        command.append("--division-only")
    if args.profile:
        command += ["--profile", args.profile]
    print(f"planner_scale: {size} x {size}, {robots} robots ...", file=sys.stderr, flush=True)
    began = time.perf_counter()
    try:
        done = subprocess.run(command, stdout=subprocess.PIPE, text=True, timeout=args.timeout, check=False)
    except subprocess.TimeoutExpired:
        print(f"planner_scale: {size} x {size} stopped after {args.timeout:.0f} s", file=sys.stderr, flush=True)
        return None
    if done.returncode != 0:
        raise SystemExit(f"planner_scale: the run {size} x {size}, {robots} robots failed (exit {done.returncode})")
    figures: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    print(f"planner_scale: done in {time.perf_counter() - began:.1f} s wall", file=sys.stderr, flush=True)
    return figures


#: The table's columns after size and robots: header and format of a run's figures.
PLAN_COLUMNS = (
    ("reachable cells", "{cells}"),
    ("plan s", "{seconds:.1f}"),
    ("plan CPU s", "{cpu_seconds:.1f}"),
    ("division CPU s", "{division_seconds:.1f}"),
    ("peak MB", "{peak_mb:.0f}"),
    ("makespan", "{makespan:.0f}"),
    ("gap", "{gap:.3f}"),
    ("cells gap", "{cells_gap:.3f}"),
    ("s / cell vs 256", "{relative}"),
    ("division kept", "{division}"),
)
DIVISION_COLUMNS = (
    ("reachable cells", "{cells}"),
    ("division s", "{seconds:.1f}"),
    ("division CPU s", "{cpu_seconds:.1f}"),
    ("peak MB", "{peak_mb:.0f}"),
    ("s / cell vs 256", "{relative}"),
)


def table(runs: list[tuple[int, int, dict[str, Any] | None]], timeout: float, columns: tuple) -> str:
    """Markdown rows of ``columns``; ``relative`` is the seconds per cell over the 256 run's of the
    same robot count; a stopped run shows its timeout."""
    reference = {r: f for s, r, f in runs if s == 256 and f is not None}
    lines = ["| size | robots | " + " | ".join(h for h, _ in columns) + " |"]
    lines.append("|---|---:|" + "---:|" * (len(columns) - 1) + "---|")
    for size, robots, f in runs:
        if f is None:
            cells = ["-", f"> {timeout:.0f} (stopped)"] + ["-"] * (len(columns) - 2)
        else:
            ref = reference.get(robots)
            per_cell = f["cpu_seconds"] / f["cells"]
            relative = f"{per_cell / (ref['cpu_seconds'] / ref['cells']):.2f}" if ref else "-"
            cells = [fmt.format(relative=relative, **f) for _, fmt in columns]
        lines.append(f"| {size} x {size} | {robots} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="256,512,1024,2048", help="comma list of map sizes (default: %(default)s)")
    parser.add_argument("--robots", default="16", help="comma list of robot counts per size (default: %(default)s)")
    parser.add_argument("--many-robots", type=int, default=128, help="robots of the extra 256 x 256 run (0: none)")
    parser.add_argument("--method", default="expert", help="planner preset (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the maps and the starts (default: %(default)s)")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds before a run is stopped")
    parser.add_argument("--profile", metavar="DIR", help="write a cProfile dump of each run into DIR")
    parser.add_argument(
        "--division-only", action="store_true", help="time only the division stages (no walks): setup, DARP, bisection"
    )
    parser.add_argument("--child", metavar="SIZE,ROBOTS", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        size, robots = _positive_ints("--child", args.child)
        if args.division_only:
            figures = run_division(size, robots, args.seed)
        else:
            figures = run_one(size, robots, args.seed, args.method, args.profile)
        print(json.dumps(figures), flush=True)
        return
    from planners.options import PRESETS

    if args.method not in PRESETS:
        raise SystemExit(f"--method must be one of {sorted(PRESETS)}, got {args.method!r}")
    if args.many_robots < 0 or args.timeout <= 0:
        raise SystemExit("--many-robots must be >= 0 and --timeout positive")
    sizes = _positive_ints("--sizes", args.sizes)
    robot_counts = _positive_ints("--robots", args.robots)
    jobs = [(s, r) for s in sizes for r in robot_counts]
    if args.many_robots:
        jobs.append((256, args.many_robots))
    load_before = os.getloadavg()
    runs = [(s, r, run_in_subprocess(s, r, args)) for s, r in jobs]
    print(table(runs, args.timeout, DIVISION_COLUMNS if args.division_only else PLAN_COLUMNS))
    print()
    print(conditions(args.method, load_before, os.getloadavg()))


def conditions(method: str, load_before: tuple[float, ...], load_after: tuple[float, ...]) -> str:
    """The line under the table: preset, cores, walk workers, compiled kernels, load average."""
    from planners.kernels.jit import enabled
    from planners.walks.territory_pool import POOL_MIN_CELLS, pool_workers

    workers = pool_workers(POOL_MIN_CELLS) or 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    before, after = (" ".join(f"{x:.2f}" for x in load) for load in (load_before, load_after))
    return (
        f"`{method}` preset, {cores} cores, {workers} walk worker(s), compiled kernels "
        f"{'on' if enabled() else 'off'}; load average {before} before, {after} after"
    )


if __name__ == "__main__":
    main()
