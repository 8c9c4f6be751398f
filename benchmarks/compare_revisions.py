"""Planning time and env throughput of two git revisions, measured in the same run.

Each revision is checked out into a temporary ``git worktree``; every measurement runs this
script's ``--measure`` mode in a fresh subprocess with ``PYTHONPATH`` set to that tree (so it
imports that revision's ``coverage_envs`` and ``planners``), and the repetitions interleave
(base, head, base, head, ...) so that a change of the machine's load hits both alike. One
measurement is:

* **planning**: ``plan(..., method="expert")`` on a fixed set of bundled maps x robot counts
  (starts ``"spread"`` from seed 0), seconds per case and in total, and a hash of each plan's
  paths (the table says whether both revisions planned the same paths);
* **parallel env**: steps/s of ``grid_coverage_v0.parallel_env`` on ``random-64-64-10`` with 4
  robots and random valid actions (drawn from each agent's ``action_mask``), resets included;
* **Gym env**: steps/s of ``gym.make("GridCoverage-v0")`` there with random actions.

Times are CPU seconds of the measuring process by default (``--clock wall`` for wall time); the
table shows the medians per revision and their ratio head / base (below 1 is faster for times,
above 1 is faster for steps/s), and the load average before and after.

Usage: ``python benchmarks/compare_revisions.py BASE [HEAD] [--repeats 3] [--parts all|plan|env]
[--quick] [--json F]``
(HEAD defaults to ``HEAD``; ``--quick`` is one small map and few steps, to check that it runs).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

#: Bundled maps x robot counts planned by the expert, full run and ``--quick``.
PLAN_CASES = [(m, n) for m in ("paper-a", "room-32-32-4", "maze-32-32-2", "den312d", "random-64-64-10") for n in (2, 4)]
QUICK_PLAN_CASES = [("paper-a", 2)]
#: Map and robots of the env throughput, and the steps timed per measurement (full, quick).
ENV_MAP, ENV_ROBOTS = "random-64-64-10", 4
ENV_STEPS, QUICK_ENV_STEPS = 4000, 200


def _clock(name: str) -> Any:
    return time.process_time if name == "cpu" else time.perf_counter


def measure_planning(cases: list[tuple[str, int]], clock: Any) -> dict[str, Any]:
    """Seconds and a path hash per ``(map, robots)`` case of the expert planner."""
    import numpy as np

    from coverage_envs.map_io import load_map
    from coverage_envs.starts import resolve_starts
    from planners import plan

    out: dict[str, Any] = {}
    for map_name, robots in cases:
        grid_map = load_map(map_name)
        starts = resolve_starts(grid_map, "spread", robots, np.random.default_rng(0))
        began = clock()
        result = plan(grid_map, starts, method="expert")
        seconds = clock() - began
        paths = json.dumps([[list(map(int, cell)) for cell in path] for path in result.paths])
        out[f"{map_name} x {robots}"] = {"seconds": seconds, "paths": hashlib.sha256(paths.encode()).hexdigest()[:16]}
    return out


def measure_parallel_env(steps: int, clock: Any) -> float:
    """Steps/s of the parallel env with random valid actions (resets included)."""
    import numpy as np

    from coverage_envs import grid_coverage_v0

    env = grid_coverage_v0.parallel_env(map=ENV_MAP, n_robots=ENV_ROBOTS)
    _, infos = env.reset(seed=0)
    noise = np.random.default_rng(0).random((steps, ENV_ROBOTS, 5))
    began = clock()
    for k in range(steps):
        agents = env.agents
        masks = np.array([infos[agent]["action_mask"] for agent in agents])
        choice = (noise[k, : len(agents)] * masks).argmax(axis=1)  # uniform over the valid actions
        _, _, _, _, infos = env.step(dict(zip(agents, choice.tolist())))
        if not env.agents:
            _, infos = env.reset()
    return steps / (clock() - began)


def measure_gym_env(steps: int, clock: Any) -> float:
    """Steps/s of ``GridCoverage-v0`` through ``gym.make`` with random actions (resets included)."""
    import gymnasium as gym

    import coverage_envs  # noqa: F401  (registers GridCoverage-v0)

    env = gym.make("GridCoverage-v0", map=ENV_MAP, n_robots=ENV_ROBOTS)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    began = clock()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (clock() - began)


def measure(quick: bool, clock_name: str, parts: str) -> dict[str, Any]:
    """One measurement of the revision on ``PYTHONPATH`` (the ``--measure`` mode)."""
    import coverage_envs

    clock = _clock(clock_name)
    steps = QUICK_ENV_STEPS if quick else ENV_STEPS
    out: dict[str, Any] = {"imported_from": str(Path(coverage_envs.__file__).resolve().parents[1]), "planning": {}}
    if parts in ("all", "plan"):
        out["planning"] = measure_planning(QUICK_PLAN_CASES if quick else PLAN_CASES, clock)
    if parts in ("all", "env"):
        out["parallel_env"] = measure_parallel_env(steps, clock)
        out["gym_env"] = measure_gym_env(steps, clock)
    return out


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True).stdout.strip()


def _run_measurement(tree: Path, quick: bool, clock: str, parts: str) -> dict[str, Any]:
    """This script's ``--measure`` mode in a fresh process importing from ``tree``."""
    command = [sys.executable, str(Path(__file__).resolve()), "--measure", "--clock", clock, "--parts", parts]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    result = subprocess.run(command + (["--quick"] if quick else []), env=env, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"the measurement of {tree} failed:\n{result.stderr.strip()}")
    data: dict[str, Any] = json.loads(result.stdout)
    if Path(data["imported_from"]) != tree.resolve():
        raise RuntimeError(f"the measurement of {tree} imported coverage_envs from {data['imported_from']}")
    return data


def compare(
    repo: Path, revisions: dict[str, str], repeats: int, quick: bool, clock: str, parts: str
) -> dict[str, list[Any]]:
    """Every side's measurements, repetitions interleaved, each revision in its own worktree."""
    runs: dict[str, list[Any]] = {side: [] for side in revisions}
    with tempfile.TemporaryDirectory(prefix="compare-revisions-") as scratch:
        trees = {side: Path(scratch) / side for side in revisions}
        try:
            for side, commit in revisions.items():
                _git(repo, "worktree", "add", "--detach", "--quiet", str(trees[side]), commit)
            for repetition in range(repeats):
                for side in revisions:
                    print(f"repetition {repetition + 1}/{repeats}: {side}", file=sys.stderr, flush=True)
                    runs[side].append(_run_measurement(trees[side], quick, clock, parts))
        finally:
            for tree in trees.values():
                if tree.exists():
                    _git(repo, "worktree", "remove", "--force", str(tree))
            _git(repo, "worktree", "prune")
    return runs


def table_rows(runs: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """One row per figure: the median of each side and head / base."""

    def row(label: str, unit: str, values: dict[str, list[float]], same: bool | None = None) -> dict[str, Any]:
        base, head = (statistics.median(values[side]) for side in ("base", "head"))
        return {"figure": label, "unit": unit, "base": base, "head": head, "ratio": head / base, "same_plan": same}

    cases = list(runs["base"][0]["planning"])
    rows = []
    for case in cases:
        values = {side: [r["planning"][case]["seconds"] for r in runs[side]] for side in runs}
        same = runs["base"][0]["planning"][case]["paths"] == runs["head"][0]["planning"][case]["paths"]
        rows.append(row(f"plan expert, {case} robots", "s", values, same))
    if cases:
        totals = {side: [sum(c["seconds"] for c in r["planning"].values()) for r in runs[side]] for side in runs}
        rows.append(row(f"plan expert, all {len(cases)} cases", "s", totals))
    for key, label in (("parallel_env", "parallel env"), ("gym_env", "Gym env")):
        if key not in runs["base"][0]:
            continue
        values = {side: [r[key] for r in runs[side]] for side in runs}
        rows.append(row(f"{label}, {ENV_MAP}, {ENV_ROBOTS} robots, random actions", "steps/s", values))
    return rows


def markdown(rows: list[dict[str, Any]], revisions: dict[str, str], header: str) -> str:
    """The rows as a markdown table under ``header``."""
    lines = [
        header,
        "",
        f"| figure | base `{revisions['base'][:9]}` | head `{revisions['head'][:9]}` | head / base | same plan |",
        "| --- | ---: | ---: | ---: | :---: |",
    ]
    for r in rows:
        fmt = "{:,.3f}" if r["unit"] == "s" else "{:,.0f}"
        same = "" if r["same_plan"] is None else ("yes" if r["same_plan"] else "**no**")
        base, head = fmt.format(r["base"]), fmt.format(r["head"])
        lines.append(f"| {r['figure']} ({r['unit']}) | {base} | {head} | {r['ratio']:.3f} | {same} |")
    return "\n".join(lines)


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", nargs="?", help="the base revision (a commit, branch or tag)")
    parser.add_argument("head", nargs="?", default="HEAD", help="the revision compared with it (default HEAD)")
    parser.add_argument("--repeats", type=int, default=3, help="measurements per revision, interleaved (default 3)")
    parser.add_argument("--quick", action="store_true", help="one small map and few env steps (a check that it runs)")
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu", help="CPU time (default) or wall time")
    parser.add_argument(
        "--parts", choices=("all", "plan", "env"), default="all", help="measure planning, the envs or both (default)"
    )
    parser.add_argument("--json", default=None, help="also write the table and every measurement to this file")
    parser.add_argument("--measure", action="store_true", help=argparse.SUPPRESS)  # one measurement (internal)
    args = parser.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(args.quick, args.clock, args.parts)))
        return 0
    if args.base is None:
        parser.error("give the base revision (e.g. main~5)")
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    repo = Path(_git(Path(__file__).resolve().parent, "rev-parse", "--show-toplevel"))
    try:
        revisions = {
            side: _git(repo, "rev-parse", "--verify", f"{rev}^{{commit}}")
            for side, rev in (("base", args.base), ("head", args.head))
        }
    except subprocess.CalledProcessError:
        parser.error(f"unknown revision: {args.base!r} or {args.head!r}")
    load_before = _load()
    runs = compare(repo, revisions, args.repeats, args.quick, args.clock, args.parts)
    rows = table_rows(runs)
    header = (
        f"`python benchmarks/compare_revisions.py {' '.join(sys.argv[1:] if argv is None else argv)}`: "
        f"medians of {args.repeats} interleaved measurements, "
        f"{'CPU' if args.clock == 'cpu' else 'wall'} time; load average {load_before} before, {_load()} after "
        f"({os.cpu_count()} CPUs)"
    )
    print(markdown(rows, revisions, header))
    if args.json:
        Path(args.json).write_text(json.dumps({"revisions": revisions, "rows": rows, "runs": runs}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
