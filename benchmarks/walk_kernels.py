"""The compiled walk kernels (:mod:`planners.kernels`) against the pure-Python walks, in one run.

``python benchmarks/walk_kernels.py [--sizes 256,512,1024] [--robots 16] [--many-robots 128]
[--walk-sizes 256,512] [--walk-robots 4] [--timeout 1800] [--parts 256x128,512x16] [--baseline DIR]``
prints four markdown tables:

* **first call**: the CPU seconds of the first call of every kernel in a fresh process, with an
  empty numba cache (compiling) and again with that cache filled (loading), and the CPU seconds
  of importing numba;
* **walks**: per walk kind, the CPU seconds of the walks of the first ``--walk-robots``
  territories of the bisection division (``planners.division.bisection``) of each
  ``--walk-sizes`` map, with ``COVERAGE_ENVS_NUMBA=0`` and with the kernels, in the same process;
  every pair of walks is checked to be identical;
* **plans**: whole ``expert`` plans of each ``--sizes`` map with ``--robots`` robots (and one
  ``256 x 256`` map with ``--many-robots``), each in its own subprocess per path; CPU seconds of
  the run's process and its finished worker processes; the plans are checked (valid, full
  coverage, :func:`planner_scale.check_plan`) and both paths' plans compared (same digest);
* **parts**: the CPU seconds of the paper's compute parts (:data:`PART_KINDS`: DARP, the UF-STC
  walks of every territory of the bisection division, cropped to its box as the expert walks it)
  on each ``--parts`` problem (``SIZExROBOTS``),
  with ``COVERAGE_ENVS_NUMBA=0`` and with the kernels, each in its own subprocess after a warm-up
  call (kernels loaded); with ``--baseline DIR`` (another checkout of the project, e.g. a
  ``git worktree`` of an older commit) the same parts of that checkout too, interleaved with
  this one's, so that before and after are measured under the same load; the results of every
  run are compared (same digest).

Maps: 10 % single-cell random obstacles, seed 0, spread starts (as ``benchmarks/planner_scale.py``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from planner_scale import OBSTACLE_RATIO, check_plan, cpu_seconds

from coverage_envs.grid_map import Cell

#: The walks timed one by one: name -> what is timed (on a cropped territory and its start).
WALK_KINDS = ("greedy-warnsdorff", "greedy-heading", "lookahead", "stc-uf", "improve")
#: The paper's parts timed by the parts table: DARP (100 iterations, as a candidate division) on
#: the mega cells of the reachable cells (:func:`planners.paper.territories.prepare_division`),
#: and the UF-STC walks (turn-aware trees, without and with partial mega cells) of every
#: territory of the bisection division.
PART_KINDS = ("darp", "uf-stc", "uf-stc-full")


def problem(size: int, robots: int, seed: int = 0) -> tuple[Any, list[Cell]]:
    from coverage_envs.map_generators import random_obstacles
    from coverage_envs.starts import spread_starts

    grid_map = random_obstacles(np.random.default_rng(seed), size, size, OBSTACLE_RATIO)
    return grid_map, spread_starts(grid_map, robots, np.random.default_rng(seed))


def timed_walk(kind: str, local: np.ndarray, start: Cell) -> Callable[[], list[Cell]]:
    """A call of the walk ``kind`` as the expert makes it (``improve``: the final polish of the
    warnsdorff walk: turn-aware shortcuts and sub-walk reversals)."""
    from planners.walks.portfolio import ScoredWalk, candidate_walk, improve_walk

    if kind != "improve":
        return lambda: candidate_walk(local, start, kind, np.random.default_rng(0))
    path = candidate_walk(local, start, "greedy-warnsdorff", np.random.default_rng(0))
    walk = ScoredWalk(path, float(len(path)), len(path) - 1, 0, "greedy-warnsdorff")
    return lambda: improve_walk(walk).path


def walk_table(sizes: list[int], robots: int, limit: int) -> str:
    from planners.division.bisection import bisection_division
    from planners.kernels.jit import NUMBA_ENV
    from planners.walks.portfolio import CroppedTerritory

    first_calls()  # compiled (or loaded from the cache) before anything is timed
    lines = ["| size | territories (cells) | walk | Python CPU s | numba CPU s | speed-up | same walks |"]
    lines.append("|---|---|---|---:|---:|---:|---|")
    for size in sizes:
        grid_map, starts = problem(size, robots)
        labels = bisection_division(grid_map.reachable_mask(starts), starts)
        crops = [CroppedTerritory.of(labels == i, s, digest=False) for i, s in enumerate(starts[:limit])]
        cells = sum(int(np.count_nonzero(c.local)) for c in crops)
        for kind in WALK_KINDS:
            seconds, walks = {}, {}
            for path in ("0", "1"):
                os.environ[NUMBA_ENV] = path
                calls = [timed_walk(kind, c.local, c.start) for c in crops]
                began = time.process_time()
                walks[path] = [call() for call in calls]
                seconds[path] = time.process_time() - began
            same = "yes" if walks["0"] == walks["1"] else "NO"
            ratio = seconds["0"] / max(seconds["1"], 1e-9)
            lines.append(
                f"| {size} x {size} | {len(crops)} ({cells}) | {kind} | {seconds['0']:.2f} | {seconds['1']:.2f}"
                f" | {ratio:.1f} | {same} |"
            )
            print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines)


def first_calls() -> dict[str, float]:
    """CPU seconds of importing numba and of the first call of every kernel (a small territory)."""
    began = time.process_time()
    import numba  # noqa: F401

    figures = {"import numba": time.process_time() - began}
    territory = np.ones((12, 12), dtype=bool)
    territory[3, 4] = territory[7, 2] = False
    for kind in WALK_KINDS:
        call = timed_walk(kind, territory, (0, 0))
        began = time.process_time()
        call()
        figures[kind] = time.process_time() - began
    return figures


def first_call_table() -> str:
    lines = ["| numba cache | import numba | " + " | ".join(WALK_KINDS) + " | total |", "|---|" + "---:|" * 7]
    with tempfile.TemporaryDirectory() as cache:
        for label in ("empty (compiling)", "filled (loading)"):
            env = {**os.environ, "NUMBA_CACHE_DIR": cache, "COVERAGE_ENVS_NUMBA": "1"}
            done = subprocess.run(
                [sys.executable, __file__, "--first-calls"], env=env, stdout=subprocess.PIPE, text=True, check=True
            )
            f = json.loads(done.stdout.strip().splitlines()[-1])
            cells = [f"{f[k]:.2f}" for k in ("import numba", *WALK_KINDS)]
            lines.append(f"| {label} | " + " | ".join(cells) + f" | {sum(f.values()):.2f} |")
            print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines)


def plan_figures(size: int, robots: int) -> dict[str, Any]:
    """One expert plan in this process: CPU seconds, makespan and a digest of the paths."""
    from planners import plan

    grid_map, starts = problem(size, robots)
    cpu = cpu_seconds()
    result = plan(grid_map, starts, method="expert")
    cpu = cpu_seconds() - cpu
    paths = [r.path for r in result.robots]
    check_plan(np.asarray(grid_map.free), grid_map.reachable_mask(starts), starts, paths)
    digest = hashlib.sha256(json.dumps([[list(c) for c in p] for p in paths]).encode()).hexdigest()[:12]
    return {"cpu": cpu, "makespan": max(r.time for r in result.robots), "digest": digest}


def plan_table(jobs: list[tuple[int, int]], timeout: float) -> str:
    lines = ["| size | robots | Python CPU s | numba CPU s | speed-up | makespan | same plan |"]
    lines.append("|---|---:|---:|---:|---:|---:|---|")
    for size, robots in jobs:
        runs: dict[str, dict[str, Any] | None] = {}
        for path in ("0", "1"):
            env = {**os.environ, "COVERAGE_ENVS_NUMBA": path}
            command = [sys.executable, __file__, "--plan", f"{size},{robots}"]
            print(
                f"walk_kernels: plan {size} x {size}, {robots} robots, COVERAGE_ENVS_NUMBA={path}",
                file=sys.stderr,
                flush=True,
            )
            try:
                done = subprocess.run(command, env=env, stdout=subprocess.PIPE, text=True, timeout=timeout, check=True)
                runs[path] = json.loads(done.stdout.strip().splitlines()[-1])
            except subprocess.TimeoutExpired:
                runs[path] = None
        python, compiled = runs["0"], runs["1"]
        cell = [f"{r['cpu']:.1f}" if r else f"> {timeout:.0f} s (stopped)" for r in (python, compiled)]
        ratio = f"{python['cpu'] / compiled['cpu']:.2f}" if python and compiled else "-"
        same = ("yes" if python["digest"] == compiled["digest"] else "NO") if python and compiled else "-"
        makespan = f"{(compiled or python or {}).get('makespan', float('nan')):.0f}"
        lines.append(f"| {size} x {size} | {robots} | {cell[0]} | {cell[1]} | {ratio} | {makespan} | {same} |")
        print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines)


def part_figures(kind: str, size: int, robots: int) -> dict[str, Any]:
    """One part on one problem in this process, after a warm-up call on a small one: CPU
    seconds and a digest of the results."""
    from planners.division.bisection import bisection_division
    from planners.paper.darp import DarpOptions, darp
    from planners.paper.territories import prepare_division
    from planners.paper.uf_compensation import territory_walk
    from planners.walks.portfolio import CroppedTerritory

    def prepared(grid_map: Any, starts: list[Cell]) -> Callable[[], list[Any]]:
        reachable = grid_map.reachable_mask(starts)
        if kind == "darp":
            options = DarpOptions(max_iter=100)
            setup = prepare_division(reachable, starts)

            def divide() -> list[Any]:
                rng = np.random.default_rng(0)
                result = darp(setup.divided, setup.seeds, weights=setup.weights, rng=rng, options=options)
                return [result.assignment.tolist(), result.iterations]

            return divide
        labels = bisection_division(reachable, starts)
        crops = [CroppedTerritory.of(labels == i, s, digest=False) for i, s in enumerate(starts)]

        def walks() -> list[Any]:
            rng = np.random.default_rng(0)
            partial = kind == "uf-stc-full"
            return [territory_walk(c.local, c.start, rng, tree="turn-aware", partial=partial).path for c in crops]

        return walks

    prepared(*problem(24, 3))()
    call = prepared(*problem(size, robots))
    began = time.process_time()
    results = call()
    seconds = time.process_time() - began
    return {"cpu": seconds, "digest": hashlib.sha256(json.dumps(results).encode()).hexdigest()[:12]}


def parts_table(jobs: list[tuple[int, int]], baseline: str | None, timeout: float) -> str:
    trees = [("this", os.path.dirname(os.path.dirname(os.path.abspath(__file__))))]
    if baseline:
        trees.insert(0, ("baseline", os.path.abspath(baseline)))
    header = ["size", "robots", "part"]
    for label, _ in trees:
        header += [f"{label} Python CPU s", f"{label} numba CPU s"]
    header += ["speed-up (numba)", "speed-up (Python)"] if baseline else ["speed-up"]
    lines = ["| " + " | ".join(header) + " | same results |", "|---|---:|---|" + "---:|" * (len(header) - 3) + "---|"]
    for size, robots in jobs:
        for kind in PART_KINDS:
            runs: dict[tuple[str, str], dict[str, Any]] = {}
            for label, root in trees:
                for path in ("0", "1"):
                    env = {**os.environ, "COVERAGE_ENVS_NUMBA": path, "PYTHONPATH": root}
                    command = [sys.executable, __file__, "--part", f"{kind},{size},{robots}"]
                    print(f"walk_kernels: {kind} {size} x {size} / {robots}, {label}, numba {path}", file=sys.stderr)
                    done = subprocess.run(
                        command, env=env, stdout=subprocess.PIPE, text=True, timeout=timeout, check=True, cwd=root
                    )
                    runs[label, path] = json.loads(done.stdout.strip().splitlines()[-1])
            cells = [f"{runs[key]['cpu']:.2f}" for key in runs]
            last = trees[-1][0]
            if baseline:
                cells.append(f"{runs['baseline', '1']['cpu'] / runs[last, '1']['cpu']:.2f}")
                cells.append(f"{runs['baseline', '0']['cpu'] / runs[last, '0']['cpu']:.2f}")
            else:
                cells.append(f"{runs[last, '0']['cpu'] / runs[last, '1']['cpu']:.2f}")
            same = "yes" if len({r["digest"] for r in runs.values()}) == 1 else "NO"
            lines.append(f"| {size} x {size} | {robots} | {kind} | " + " | ".join(cells) + f" | {same} |")
            print(lines[-1], file=sys.stderr, flush=True)
    return "\n".join(lines)


def _problems(text: str) -> list[tuple[int, int]]:
    try:
        jobs = [tuple(int(v) for v in item.split("x")) for item in text.split(",") if item.strip()]
    except ValueError:
        jobs = [()]
    if any(len(job) != 2 or min(job) < 1 for job in jobs):
        raise SystemExit(f"--parts must be a comma list of SIZExROBOTS, e.g. 256x128,512x16; got {text!r}")
    return jobs  # type: ignore[return-value]


def _ints(flag: str, text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"{flag} must be a comma list of positive integers, got {text!r}") from None
    if min(values, default=0) < 1:
        raise SystemExit(f"{flag} must be a comma list of positive integers, got {text!r}")
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="256,512,1024", help="map sizes of the whole plans (default: %(default)s)")
    parser.add_argument("--robots", type=int, default=16, help="robots of those plans (default: %(default)s)")
    parser.add_argument("--many-robots", type=int, default=128, help="robots of an extra 256 x 256 plan (0: none)")
    parser.add_argument(
        "--walk-sizes", default="256,512", help="map sizes of the per-walk table (default: %(default)s)"
    )
    parser.add_argument("--walk-robots", type=int, default=4, help="territories timed per size (default: %(default)s)")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds before a plan run is stopped")
    parser.add_argument("--parts", default="256x128,512x16", help="problems of the parts table (default: %(default)s)")
    parser.add_argument("--baseline", metavar="DIR", help="another checkout whose parts are timed too (before)")
    parser.add_argument("--skip", default="", help="comma list of tables to leave out: first,walks,plans,parts")
    parser.add_argument("--part", metavar="KIND,SIZE,ROBOTS", help=argparse.SUPPRESS)
    parser.add_argument("--first-calls", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--plan", metavar="SIZE,ROBOTS", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.first_calls:
        print(json.dumps(first_calls()))
        return
    if args.part:
        kind, size, robots = args.part.split(",")
        print(json.dumps(part_figures(kind, int(size), int(robots))))
        return
    if args.plan:
        size, robots = _ints("--plan", args.plan)
        print(json.dumps(plan_figures(size, robots)))
        return
    from planners.kernels.jit import available

    if not available():
        raise SystemExit("walk_kernels: numba is not installed (pip install numba, or the project's fast extra)")
    if args.robots < 1 or args.many_robots < 0 or args.walk_robots < 1 or args.timeout <= 0:
        raise SystemExit("--robots and --walk-robots must be >= 1, --many-robots >= 0, --timeout positive")
    skip = {s.strip() for s in args.skip.split(",") if s.strip()}
    if skip - {"first", "walks", "plans", "parts"}:
        raise SystemExit(f"--skip takes first, walks, plans, parts; got {args.skip!r}")
    parts = _problems(args.parts)
    if args.baseline and not os.path.isdir(os.path.join(args.baseline, "planners")):
        raise SystemExit(f"--baseline {args.baseline!r} is not a checkout of the project (no planners/ in it)")
    sizes = _ints("--sizes", args.sizes)
    jobs = [(s, args.robots) for s in sizes] + ([(256, args.many_robots)] if args.many_robots else [])
    tables = []
    if "first" not in skip:
        tables.append(first_call_table())
    if "walks" not in skip:
        tables.append(walk_table(_ints("--walk-sizes", args.walk_sizes), args.robots, args.walk_robots))
    if "plans" not in skip:
        first_calls()  # fills numba's cache, so that the plans' processes load the kernels from it
        tables.append(plan_table(jobs, args.timeout))
    if "parts" not in skip:
        tables.append(parts_table(parts, args.baseline, args.timeout))
    print("\n\n".join(tables))


if __name__ == "__main__":
    main()
