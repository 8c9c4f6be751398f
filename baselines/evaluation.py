"""One scoring harness for scripted and learned policies: full episodes in the environment.

Nothing is measured outside the environment: each row's score is the env's own
end-of-episode ``info["metrics"]`` (the shared :func:`coverage_envs.compute_metrics`), so the
expert, the scripted peers and trained models are compared on the same maps, starts and seeds.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Collection, Generator, Iterable, Sequence
from typing import Any

from baselines.policy import Policy
from baselines.registry import is_model_spec, make_policy, model_file
from coverage_envs.grid_map import GridMap
from coverage_envs.map_generators import generator_from_spec
from coverage_envs.map_io import load_map
from coverage_envs.worker_processes import ctrl_c_held_while_starting_workers, start_pool_worker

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
    "unreachable_cells",
    "coverable_rate",
    "breakdowns",
    "slip",
    "decision_seconds",
)

#: The row columns that are wall-clock times (they differ between two runs of one episode):
#: ``planning_seconds`` (a planner's plan at reset and its replans), ``episode_seconds`` (reset to
#: the last step, planning included) and ``decision_seconds`` (all the policy's ``act`` calls).
TIMING_KEYS = ("planning_seconds", "episode_seconds", "decision_seconds")

#: The row figures :func:`summarize` gives as mean and spread (``key`` and ``key_std``).
SUMMARY_METRICS = ("coverage_rate", "makespan", "min_time", "mean_time", "time_ratio", "turns", "collisions")

#: At most this many episodes per :func:`evaluate` call (and ``--seeds`` values per run), so a
#: typo such as ``--seeds 0-1000000000`` is an error, not a list that fills the memory.
MAX_EPISODES = 100_000

#: One episode: ``(map, robots, seed)`` (the map a name, path, ``gen:SPEC`` or GridMap).
Episode = tuple["str | GridMap", int, int]
#: What identifies a result row: ``(policy, map, robots, seed)`` (labels as in the rows).
RowKey = tuple[str, str, int, int]


#: A map entry ``sensed-R:MAP`` is ``MAP`` sensed as the robots go, ``sensing_radius=R``.
SENSED_PREFIX = "sensed-"


def split_sensed(map_spec: str) -> tuple[int | None, str]:
    """``(R, MAP)`` of a ``sensed-R:MAP`` entry, ``(None, map_spec)`` of any other."""
    if not map_spec.startswith(SENSED_PREFIX):
        return None, map_spec
    radius, sep, inner = map_spec[len(SENSED_PREFIX) :].partition(":")
    if not sep or not radius.isdigit() or not inner:
        raise ValueError(f"map {map_spec!r}: write a sensed map as sensed-R:MAP, R an integer >= 0")
    return int(radius), inner


def sensed_entry(map_spec: str, radius: int | None) -> str:
    """The map entry ``sensed-R:MAP`` of ``map_spec`` sensed with ``radius`` (``map_spec`` itself
    for ``None``): the inverse of :func:`split_sensed`."""
    return map_spec if radius is None else f"{SENSED_PREFIX}{radius}:{map_spec}"


def _map_kwargs(map_spec: str | GridMap) -> tuple[str, dict[str, Any]]:
    """A label and env kwargs for a map entry: a name/path, ``gen:SPEC``, a GridMap, or one of
    those as ``sensed-R:MAP`` (the label keeps the prefix, the kwargs add ``sensing_radius=R``)."""
    if isinstance(map_spec, str) and map_spec.startswith(SENSED_PREFIX):
        radius, inner = split_sensed(map_spec)
        label, kwargs = _map_kwargs(inner)
        return sensed_entry(label, radius), {**kwargs, "sensing_radius": radius}
    if isinstance(map_spec, GridMap):
        return (map_spec.name or f"map-{map_spec.rows}x{map_spec.cols}"), {"map": map_spec}
    if map_spec.startswith("gen:"):
        return map_spec, {"generator": map_spec[len("gen:") :]}
    return os.path.splitext(os.path.basename(map_spec))[0], {"map": map_spec}


def _policy_label(policy: str | Policy) -> str:
    return policy if isinstance(policy, str) else str(getattr(policy, "name", type(policy).__name__))


def run_episode(policy: Policy, env: Any, seed: int, label: str = "", map_label: str = "") -> dict[str, Any]:
    """Play one full episode of the PettingZoo parallel ``env`` and return its score row (a policy's
    optional ``prepare()``, its one-time set-up, runs first and is not timed)."""
    prepare = getattr(policy, "prepare", None)
    if callable(prepare):
        prepare()
    started = time.perf_counter()
    observations, infos = env.reset(seed=seed)
    plan_started = time.perf_counter()
    policy.reset(env, seed=seed)
    planning_seconds = time.perf_counter() - plan_started
    terminated = truncated = False
    decision_seconds = 0.0
    while env.agents:
        decided = time.perf_counter()
        actions = policy.act(observations, infos)
        decision_seconds += time.perf_counter() - decided
        observations, _, terms, truncs, infos = env.step(actions)
        terminated = terminated or any(terms.values())
        truncated = truncated or any(truncs.values())
    episode_seconds = time.perf_counter() - started
    planning_seconds += float(getattr(policy, "replanning_seconds", 0.0))  # a closed-loop expert's replans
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
        "unreachable_cells": int(metrics.get("unreachable_cells", 0)),
        "coverable_rate": float(metrics.get("coverable_rate", metrics["coverage_rate"])),
        "breakdowns": fault_label(env.unwrapped.config.breakdowns),
        "slip": float(env.unwrapped.config.slip),
        "decision_seconds": decision_seconds,
    }


def fault_label(breakdowns: object) -> str:
    """The ``breakdowns`` column: ``none``, a probability, ``robot@step`` pairs (``0@120,2@300``) or
    ``never`` (an empty list)."""
    if breakdowns is None:
        return "none"
    if isinstance(breakdowns, float):
        return repr(breakdowns)
    return ",".join(f"{robot}@{step}" for robot, step in breakdowns) or "never"  # type: ignore[attr-defined]


def row_key(row: dict[str, Any]) -> RowKey:
    """The ``(policy, map, robots, seed)`` of a result row."""
    return str(row["policy"]), str(row["map"]), int(row["robots"]), int(row["seed"])


Job = tuple["str | Policy", "str | GridMap", int, int, dict[str, Any]]

# Model policies (a zip to load, torch to import) are built once per process (per file version)
# and reset per episode; scripted ones are cheap to build fresh.
_MODEL_POLICIES: dict[tuple[str, int, int], Policy] = {}
_IN_WORKER = False


def _policy_for(spec: str | Policy) -> Policy:
    if not isinstance(spec, str):
        return spec
    if not is_model_spec(spec):
        return make_policy(spec)
    stat = model_file(spec)[1].stat()
    key = (spec, stat.st_mtime_ns, stat.st_size)  # a model file rewritten in this process is reloaded
    if key not in _MODEL_POLICIES:
        _MODEL_POLICIES[key] = make_policy(spec)
        if _IN_WORKER:  # one episode per process: one torch thread each (oversubscription is 8x slower)
            one_torch_thread()
    return _MODEL_POLICIES[key]


def one_torch_thread() -> None:
    """``torch.set_num_threads(1)`` if torch is loaded (the fastest setting for inference here)."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def episode_env(map_spec: str | GridMap, n_robots: int, env_kwargs: dict[str, Any] | None = None) -> tuple[str, Any]:
    """``(map label, PettingZoo parallel env)`` of an episode's map and robot count as
    :func:`evaluate` plays it: spread starts unless ``env_kwargs`` say otherwise (reset it with
    the episode's seed)."""
    from coverage_envs.grid_coverage_v0 import parallel_env

    map_label, map_kwargs = _map_kwargs(map_spec)
    return map_label, parallel_env(**{"starts": "spread", **(env_kwargs or {}), **map_kwargs, "n_robots": n_robots})


def _run_job(job: Job) -> dict[str, Any]:
    policy_spec, map_spec, n_robots, seed, env_kwargs = job
    policy = _policy_for(policy_spec)
    map_label, env = episode_env(map_spec, n_robots, env_kwargs)
    try:
        return run_episode(policy, env, seed, label=_policy_label(policy_spec), map_label=map_label)
    finally:
        env.close()


def parse_seeds(text: str) -> list[int]:
    """``"0-9"``, ``"0,3,7"`` or ``"0-4,10-12"`` as a list of ints (at most :data:`MAX_EPISODES`,
    counted before the list is built)."""
    ranges: list[range] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        low, sep, high = part.partition("-")
        try:
            first, last = (int(low), int(high)) if sep else (int(part), int(part))
            if last < first or first < 0:
                raise ValueError
        except ValueError:
            raise ValueError(f"bad seed range {part!r}: use N, A-B (0 <= A <= B) or a comma list") from None
        ranges.append(range(first, last + 1))
    total = sum(len(r) for r in ranges)
    if not total:
        raise ValueError(f"no seeds in {text!r}")
    if total > MAX_EPISODES:
        raise ValueError(
            f"--seeds {text!r} asks for {total:,} seeds; at most {MAX_EPISODES:,} episodes per run "
            "(split the range over several runs into separate --out directories)"
        )
    return [seed for r in ranges for seed in r]


def check_inputs(policies: Sequence[str | Policy], maps: Iterable[str | GridMap]) -> None:
    """Fail fast, before any episode: unknown policy names, model specs of an unknown kind, absent
    model files or ones that do not load, unknown maps / generator specs."""
    for spec in policies:
        if not isinstance(spec, str):
            continue
        if is_model_spec(spec):
            _policy_for(spec)  # checks the kind and the file, loads it (kept for the episodes)
        else:
            make_policy(spec)
    for map_spec in dict.fromkeys(maps):
        _, map_kwargs = _map_kwargs(map_spec)
        if "map" in map_kwargs:
            load_map(map_kwargs["map"])
        else:
            generator_from_spec(map_kwargs["generator"])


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
            ``"learned"``, ``"ppo:DIR/model.zip"``, ...) or policy objects.
        maps: Bundled map names, map file paths, ``"gen:SPEC"`` generator specs (a new map per
            seed, see :func:`coverage_envs.generator_from_spec`) or :class:`GridMap` objects.
        robot_counts: Numbers of robots.
        seeds: Episode seeds (``env.reset(seed=...)``; they fix the starts and generated maps).
        env_kwargs: Extra keyword arguments for ``grid_coverage_v0.parallel_env`` (starts
            default to ``"spread"``).
        workers: Processes to run episodes in (1 runs them here: episode by episode, every
            policy on an episode before the next one, so the rows' times compare under the same load).
        progress: Called as ``progress(done, total)`` after each episode.

    Returns:
        One dict per episode with the keys of :data:`ROW_KEYS`, in job order.
    """
    counts = [int(n) for n in robot_counts]
    if isinstance(seeds, Collection) and len(seeds) > MAX_EPISODES:
        raise ValueError(f"{len(seeds):,} seeds: at most {MAX_EPISODES:,} episodes per evaluate call")
    seed_list = [int(s) for s in seeds]
    if not maps or not counts or not seed_list:
        raise ValueError("evaluate needs at least one policy, map, robot count and seed")
    if len(maps) * len(counts) * len(seed_list) * max(1, len(policies)) > MAX_EPISODES:
        raise ValueError(
            f"{len(policies)} policies x {len(maps)} maps x {len(counts)} robot counts x {len(seed_list)} seeds "
            f"is more than {MAX_EPISODES:,} episodes: use fewer --seeds"
        )
    episodes = [(map_spec, n, seed) for map_spec in maps for n in counts for seed in seed_list]
    return evaluate_episodes(policies, episodes, env_kwargs, workers=workers, progress=progress)


def evaluate_episodes(
    policies: Sequence[str | Policy],
    episodes: Sequence[Episode],
    env_kwargs: dict[str, Any] | None = None,
    *,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    skip: Collection[RowKey] = (),
) -> list[dict[str, Any]]:
    """Run every policy on every ``(map, robots, seed)`` episode (see :func:`evaluate`).

    Args:
        policies: As for :func:`evaluate`.
        episodes: ``(map, robots, seed)`` triples, e.g. :meth:`baselines.suites.Suite.episodes`.
        env_kwargs: As for :func:`evaluate`.
        workers: Processes (1 runs the episodes here, in the order of :func:`evaluate`). Worker processes ignore
            Ctrl-C (the caller's ``KeyboardInterrupt`` stops the pool) and die with this process
            (``PR_SET_PDEATHSIG`` on Linux, a watchdog thread elsewhere).
        progress: Called as ``progress(done, total)`` after each episode.
        on_row: Called with each row as soon as its episode ends (in completion order), e.g. to
            append it to ``episodes.csv``, so an interrupted run keeps the finished episodes.
        skip: ``(policy, map, robots, seed)`` keys (see :func:`row_key`) not to run again.

    Returns:
        The rows of the episodes run (not the skipped ones), in job order.
    """
    if not policies:
        raise ValueError("evaluate needs at least one policy, map, robot count and seed")
    if not episodes:
        raise ValueError("evaluate needs at least one episode")
    if len(policies) * len(episodes) > MAX_EPISODES:
        raise ValueError(f"{len(policies) * len(episodes):,} episodes: at most {MAX_EPISODES:,} per run")
    if any(int(n) < 1 for _, n, _ in episodes):
        raise ValueError(f"robot counts must be positive, got {sorted({int(n) for _, n, _ in episodes})}")
    if int(workers) < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    check_inputs(policies, (map_spec for map_spec, _, _ in episodes))
    done = set(skip)
    jobs: list[Job] = []
    for policy in policies:
        for map_spec, n, seed in episodes:
            key = (_policy_label(policy), _map_kwargs(map_spec)[0], int(n), int(seed))
            if key not in done:
                jobs.append((policy, map_spec, int(n), int(seed), dict(env_kwargs or {})))
    if workers > 1 and any(not isinstance(job[0], str) for job in jobs):
        raise ValueError("workers > 1 needs policies given by name (policy objects are not shipped)")
    rows: list[dict[str, Any] | None] = [None] * len(jobs)
    with contextlib.closing(_run_jobs(_interleaved(jobs), workers)) as finished_jobs:  # closing ends the pool
        for finished, (index, row) in enumerate(finished_jobs, start=1):
            rows[index] = row
            if on_row:
                on_row(row)
            if progress:
                progress(finished, len(jobs))
    return [row for row in rows if row is not None]


def _interleaved(jobs: list[Job]) -> list[tuple[int, Job]]:
    """``(job index, job)`` in playing order: episode by episode, every policy on an episode before
    the next episode, so a change of the machine's load over the run hits every policy alike (the
    times of the rows are compared across policies)."""

    def episode(job: Job) -> tuple[str, int, int]:
        return _map_kwargs(job[1])[0], job[2], job[3]

    first: dict[tuple[str, int, int], int] = {}
    for index, job in enumerate(jobs):
        first.setdefault(episode(job), index)
    return sorted(enumerate(jobs), key=lambda item: (first[episode(item[1])], item[0]))


def _run_jobs(jobs: list[tuple[int, Job]], workers: int) -> Generator[tuple[int, dict[str, Any]], None, None]:
    """``(job index, row)`` of the indexed ``jobs`` as episodes finish (in the given order with one worker)."""
    if workers <= 1 or len(jobs) <= 1:
        for index, job in jobs:
            yield index, _run_job(job)
        return
    for spec in dict.fromkeys(job[0] for _, job in jobs):  # compile once here, not in every worker at once
        if isinstance(spec, str) and not is_model_spec(spec):
            prepare = getattr(make_policy(spec), "prepare", None)
            if callable(prepare):
                prepare()
    context = multiprocessing.get_context()
    with contextlib.ExitStack() as stack:
        with ctrl_c_held_while_starting_workers():
            pool = stack.enter_context(
                context.Pool(min(workers, len(jobs)), initializer=_init_worker, initargs=(os.getpid(),))
            )
        # Leaving the block by an error, Ctrl-C or a SIGTERM handler's exception terminates the pool.
        yield from pool.imap_unordered(_run_indexed_job, jobs)


def _run_indexed_job(item: tuple[int, Job]) -> tuple[int, dict[str, Any]]:
    return item[0], _run_job(item[1])


def _init_worker(parent_pid: int) -> None:
    """Pool worker set-up: Ctrl-C is the parent's to handle, SIGTERM kills, and the worker dies
    with its parent (:func:`~coverage_envs.worker_processes.start_pool_worker`)."""
    global _IN_WORKER
    _IN_WORKER = True
    start_pool_worker(parent_pid)


def decision_ms_per_step(row: dict[str, Any]) -> float:
    """A row's decision time per team step, in milliseconds (``decision_seconds / steps``)."""
    if int(row["steps"]) < 1:
        raise ValueError(f"row of {row['policy']} on {row['map']} has no steps: no time per step")
    return 1000.0 * float(row["decision_seconds"]) / int(row["steps"])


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
        for key in SUMMARY_METRICS:
            entry[key], entry[f"{key}_std"] = stats([float(r[key]) for r in group])
        entry["complete"] = sum(r["coverage_rate"] >= 1.0 for r in group) / len(group)
        entry["unreachable_cells"] = stats([float(r.get("unreachable_cells", 0)) for r in group])[0]
        entry["planning_seconds"] = stats([r["planning_seconds"] for r in group])[0]
        entry["episode_seconds"] = stats([r["episode_seconds"] for r in group])[0]
        stepped = [decision_ms_per_step(r) for r in group if int(r["steps"]) > 0]
        entry["decision_ms_per_step"] = stats(stepped)[0] if stepped else math.nan
        summary.append(entry)
    return summary
