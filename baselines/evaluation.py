"""One scoring harness for scripted and learned policies: full episodes in the environment.

Nothing is measured outside the environment: each row's score is the env's own
end-of-episode ``info["metrics"]`` (the shared :func:`coverage_envs.compute_metrics`), so the
expert, the scripted peers and trained models are compared on the same maps, starts and seeds.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from baselines.policy import Policy
from baselines.registry import make_policy
from coverage_envs.grid_map import GridMap
from coverage_envs.map_generators import generator_from_spec
from coverage_envs.map_io import load_map

#: Column order of :func:`evaluate` rows (and of ``episodes.csv``).
ROW_KEYS = (
    "policy",
    "map",
    "robots",
    "seed",
    "coverage_rate",
    "makespan",
    "min_time",
    "mean_time",
    "time_ratio",
    "turns",
    "moves",
    "collisions",
    "steps",
    "terminated",
    "truncated",
    "covered_cells",
    "reachable_cells",
    "planning_seconds",
    "episode_seconds",
)


def _map_kwargs(map_spec: str | GridMap) -> tuple[str, dict[str, Any]]:
    """A label and env kwargs for a map entry: a name/path, ``gen:SPEC`` or a GridMap."""
    if isinstance(map_spec, GridMap):
        return (map_spec.name or f"map-{map_spec.rows}x{map_spec.cols}"), {"map": map_spec}
    if map_spec.startswith("gen:"):
        return map_spec, {"generator": map_spec[len("gen:") :]}
    return os.path.splitext(os.path.basename(map_spec))[0], {"map": map_spec}


def _policy_label(policy: str | Policy) -> str:
    return policy if isinstance(policy, str) else str(getattr(policy, "name", type(policy).__name__))


def run_episode(policy: Policy, env: Any, seed: int, label: str = "", map_label: str = "") -> dict[str, Any]:
    """Play one full episode of the PettingZoo parallel ``env`` and return its score row."""
    started = time.perf_counter()
    observations, infos = env.reset(seed=seed)
    plan_started = time.perf_counter()
    policy.reset(env, seed=seed)
    planning_seconds = time.perf_counter() - plan_started
    terminated = truncated = False
    while env.agents:
        observations, _, terms, truncs, infos = env.step(policy.act(observations, infos))
        terminated = terminated or any(terms.values())
        truncated = truncated or any(truncs.values())
    episode_seconds = time.perf_counter() - started
    metrics = next((info["metrics"] for info in infos.values() if "metrics" in info), None)
    if metrics is None:
        raise RuntimeError("the episode ended without info['metrics'] from the environment")
    return {
        "policy": label or _policy_label(policy),
        "map": map_label,
        "robots": len(metrics["times"]),
        "seed": seed,
        "coverage_rate": float(metrics["coverage_rate"]),
        "makespan": float(metrics["makespan"]),
        "min_time": float(metrics["min_time"]),
        "mean_time": float(metrics["mean_time"]),
        "time_ratio": float(metrics["time_ratio"]),
        "turns": int(sum(metrics["turns"])),
        "moves": int(sum(metrics["moves"])),
        "collisions": int(metrics["collisions"]),
        "steps": int(metrics["steps"]),
        "terminated": bool(terminated),
        "truncated": bool(truncated and not terminated),
        "covered_cells": int(metrics.get("covered_cells", 0)),
        "reachable_cells": int(metrics.get("reachable_cells", 0)),
        "planning_seconds": planning_seconds,
        "episode_seconds": episode_seconds,
    }


def _run_job(job: tuple[str | Policy, str | GridMap, int, int, dict[str, Any]]) -> dict[str, Any]:
    from coverage_envs.grid_coverage_v0 import parallel_env

    policy_spec, map_spec, n_robots, seed, env_kwargs = job
    map_label, map_kwargs = _map_kwargs(map_spec)
    policy = make_policy(policy_spec) if isinstance(policy_spec, str) else policy_spec
    kwargs = {"starts": "spread", **env_kwargs, **map_kwargs, "n_robots": n_robots}
    env = parallel_env(**kwargs)
    try:
        return run_episode(policy, env, seed, label=_policy_label(policy_spec), map_label=map_label)
    finally:
        env.close()


def parse_seeds(text: str) -> list[int]:
    """``"0-9"``, ``"0,3,7"`` or ``"0-4,10-12"`` as a list of ints."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        low, sep, high = part.partition("-")
        try:
            if sep:
                first, last = int(low), int(high)
                if last < first:
                    raise ValueError
                seeds.extend(range(first, last + 1))
            else:
                seeds.append(int(part))
        except ValueError:
            raise ValueError(f"bad seed range {part!r}: use N, A-B (A <= B) or a comma list") from None
    if not seeds:
        raise ValueError(f"no seeds in {text!r}")
    return seeds


def evaluate(
    policies: Sequence[str | Policy],
    maps: Sequence[str | GridMap],
    robot_counts: Iterable[int],
    seeds: Iterable[int],
    env_kwargs: dict[str, Any] | None = None,
    *,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every policy x map x robot count x seed as one full episode in the env.

    Args:
        policies: Policy names for :func:`baselines.make_policy` (``"expert"``, ``"greedy"``,
            ``"ppo:DIR/model.zip"``, ...) or policy objects.
        maps: Bundled map names, map file paths, ``"gen:SPEC"`` generator specs (a new map per
            seed, see :func:`coverage_envs.generator_from_spec`) or :class:`GridMap` objects.
        robot_counts: Numbers of robots.
        seeds: Episode seeds (``env.reset(seed=...)``; they fix the starts and generated maps).
        env_kwargs: Extra keyword arguments for ``grid_coverage_v0.parallel_env`` (starts
            default to ``"spread"``).
        workers: Processes to run episodes in (1 runs them here, in order).
        progress: Called as ``progress(done, total)`` after each episode.

    Returns:
        One dict per episode with the keys of :data:`ROW_KEYS`, in job order.
    """
    counts = [int(n) for n in robot_counts]
    seed_list = [int(s) for s in seeds]
    if not policies or not maps or not counts or not seed_list:
        raise ValueError("evaluate needs at least one policy, map, robot count and seed")
    if any(n < 1 for n in counts):
        raise ValueError(f"robot counts must be positive, got {counts}")
    if int(workers) < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    for spec in policies:  # fail fast on unknown names, before any episode runs
        if isinstance(spec, str) and ":" not in spec:
            make_policy(spec)
    for map_spec in maps:  # and on unknown maps / generator specs
        _, map_kwargs = _map_kwargs(map_spec)
        if "map" in map_kwargs:
            load_map(map_kwargs["map"])
        else:
            generator_from_spec(map_kwargs["generator"])
    jobs = [
        (policy, map_spec, n, seed, dict(env_kwargs or {}))
        for policy in policies
        for map_spec in maps
        for n in counts
        for seed in seed_list
    ]
    rows: list[dict[str, Any]] = []
    if workers <= 1:
        for job in jobs:
            rows.append(_run_job(job))
            if progress:
                progress(len(rows), len(jobs))
        return rows
    if any(not isinstance(job[0], str) for job in jobs):
        raise ValueError("workers > 1 needs policies given by name (policy objects are not shipped)")
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for row in pool.map(_run_job, jobs):
            rows.append(row)
            if progress:
                progress(len(rows), len(jobs))
    return rows


def summarize(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean and spread per policy x map x robots (in first-seen order)."""
    groups: dict[tuple[str, str, int], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["policy"], row["map"], row["robots"]), []).append(row)

    def stats(values: list[float]) -> tuple[float, float]:
        finite = [v for v in values if math.isfinite(v)]
        if not finite:
            return math.inf, 0.0
        mean = sum(finite) / len(finite)
        var = sum((v - mean) ** 2 for v in finite) / max(1, len(finite) - 1)
        return mean, math.sqrt(var)

    summary = []
    for (policy, map_name, robots), group in groups.items():
        entry: dict[str, Any] = {"policy": policy, "map": map_name, "robots": robots, "episodes": len(group)}
        for key in (
            "coverage_rate",
            "makespan",
            "min_time",
            "mean_time",
            "time_ratio",
            "turns",
            "collisions",
        ):
            entry[key], entry[f"{key}_std"] = stats([float(r[key]) for r in group])
        entry["complete"] = sum(r["coverage_rate"] >= 1.0 for r in group) / len(group)
        entry["planning_seconds"] = stats([r["planning_seconds"] for r in group])[0]
        entry["episode_seconds"] = stats([r["episode_seconds"] for r in group])[0]
        summary.append(entry)
    return summary
