"""Env-steps and agent-steps per second through the PettingZoo parallel API.

Runs, in one process and one after the other: ``grid_coverage_v0`` on the bundled
``random-64-64-10`` map with 4 and with 32 robots (random valid actions drawn from each
agent's ``info["action_mask"]``, observations built every step, resets included), Farama's
Minigrid ``MiniGrid-Empty-16x16-v0`` through ``gym.make`` (random actions) and PettingZoo's
``pursuit`` (random actions; ``pursuit_v5`` or ``pursuit_v6``, whichever the installed
PettingZoo has: 1.28 renamed it), then prints the ratios against Minigrid.

Usage: ``python benchmarks/env_throughput.py [--seconds 6] [--cpu-time] [--json out.json]``
(``make bench``; Minigrid and pursuit come with the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import pkgutil
import re
import time
from collections.abc import Callable
from typing import Any

import numpy as np

#: Targets on the reference 2-core machine (issue 2).
TARGETS = {"coverage_4": 25_000.0, "coverage_32": 11_000.0, "minigrid_ratio": 2.5}


#: The clock rates are measured with: wall time, or this process's CPU time (``--cpu-time``,
#: which a busy machine disturbs less; both figures come from the same kind of run).
CLOCK: list[Callable[[], float]] = [time.perf_counter]


def _timed(step: Callable[[], int], seconds: float, block: int = 256, repeats: int = 3) -> tuple[float, float]:
    """Best of ``repeats`` runs of ``seconds / repeats`` each (as ``timeit`` does, so that other
    processes on the machine disturb the figures less); return env-steps/s and agent-steps/s."""
    runs = [_run(step, seconds / repeats, block) for _ in range(repeats)]
    return max(runs)


def _run(step: Callable[[], int], seconds: float, block: int) -> tuple[float, float]:
    """Call ``step`` (which returns the agents it stepped) for about ``seconds``, checking the
    clock every ``block`` calls."""
    steps = agent_steps = 0
    deadline = time.perf_counter() + seconds
    start = CLOCK[0]()
    while True:
        for _ in range(block):
            agent_steps += step()
        steps += block
        if time.perf_counter() >= deadline:
            elapsed = CLOCK[0]() - start
            return steps / elapsed, agent_steps / elapsed


def bench_coverage(n_robots: int, seconds: float, map_name: str = "random-64-64-10") -> tuple[float, float]:
    """Rates of ``grid_coverage_v0`` with ``n_robots`` robots on ``map_name``."""
    from coverage_envs import grid_coverage_v0

    env = grid_coverage_v0.parallel_env(map=map_name, n_robots=n_robots)
    _, infos = env.reset(seed=0)
    rng = np.random.default_rng(0)
    noise = rng.random((4096, n_robots, 5))
    state = {"infos": infos, "k": 0}

    def step() -> int:
        agents = env.agents
        infos = state["infos"]
        masks = np.array([infos[agent]["action_mask"] for agent in agents])
        k = state["k"] = (state["k"] + 1) % len(noise)
        choice = (noise[k] * masks).argmax(axis=1)  # uniform over the valid actions
        _, _, _, _, infos = env.step(dict(zip(agents, choice.tolist())))
        if not env.agents:
            _, infos = env.reset()
        state["infos"] = infos
        return len(agents)

    step()  # warm-up
    return _timed(step, seconds)


def bench_minigrid(seconds: float) -> tuple[float, float]:
    """Rates of ``MiniGrid-Empty-16x16-v0`` through ``gym.make`` with random actions."""
    import gymnasium as gym
    import minigrid  # noqa: F401  (registers the MiniGrid ids)

    env = gym.make("MiniGrid-Empty-16x16-v0")
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 3, 4096).tolist()
    state = {"k": 0}

    def step() -> int:
        k = state["k"] = (state["k"] + 1) % len(actions)
        _, _, terminated, truncated, _ = env.step(actions[k])
        if terminated or truncated:
            env.reset()
        return 1

    return _timed(step, seconds)


def pursuit_module() -> Any:
    """The newest ``pettingzoo.sisl.pursuit_vN`` the installed PettingZoo has (by name)."""
    import pettingzoo.sisl

    versions = {
        int(match.group(1)): info.name
        for info in pkgutil.iter_modules(pettingzoo.sisl.__path__)
        if (match := re.fullmatch(r"pursuit_v(\d+)", info.name))
    }
    if not versions:
        raise ImportError(f"pettingzoo {pettingzoo.__version__} has no pettingzoo.sisl.pursuit_vN module")
    return importlib.import_module(f"pettingzoo.sisl.{versions[max(versions)]}")


def bench_pursuit(seconds: float) -> tuple[float, float]:
    """Rates of PettingZoo's ``pursuit`` parallel env (see :func:`pursuit_module`) with random actions."""
    env = pursuit_module().parallel_env()
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def step() -> int:
        agents = env.agents
        env.step(dict(zip(agents, rng.integers(0, 5, len(agents)).tolist())))
        if not env.agents:
            env.reset()
        return len(agents)

    return _timed(step, min(seconds, 3.0), block=8)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=6.0, help="time per environment (best of 3 thirds)")
    parser.add_argument("--json", default=None, help="also write the figures to this JSON file")
    parser.add_argument(
        "--cpu-time", action="store_true", help="rates per second of this process's CPU time, not wall time"
    )
    args = parser.parse_args(argv)
    CLOCK[0] = time.process_time if args.cpu_time else time.perf_counter
    results: dict[str, float] = {}
    for n in (4, 32):
        rate, agent_rate = bench_coverage(n, args.seconds)
        results[f"coverage_{n}"] = rate
        results[f"coverage_{n}_agent_steps"] = agent_rate
    results["minigrid"], _ = bench_minigrid(args.seconds)
    results["pursuit"], results["pursuit_agent_steps"] = bench_pursuit(args.seconds)
    results["minigrid_ratio"] = results["coverage_4"] / results["minigrid"]
    results["minigrid_ratio_32"] = results["coverage_32"] / results["minigrid"]
    results["pursuit_ratio"] = results["coverage_4"] / results["pursuit"]

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    clock = "CPU time" if args.cpu_time else "wall time"
    print(f"{os.cpu_count()} CPUs, load average {load:.2f} (other processes slow every figure); rates per {clock}")
    print(f"{'environment':42s} {'env-steps/s':>12s} {'agent-steps/s':>14s}")
    rows = [
        ("grid_coverage_v0 random-64-64-10, 4 robots", "coverage_4", "coverage_4_agent_steps"),
        ("grid_coverage_v0 random-64-64-10, 32 robots", "coverage_32", "coverage_32_agent_steps"),
        ("MiniGrid-Empty-16x16-v0 (gym.make)", "minigrid", "minigrid"),
        (f"{pursuit_module().__name__.rsplit('.', 1)[-1]} (8 pursuers)", "pursuit", "pursuit_agent_steps"),
    ]
    for label, key, agent_key in rows:
        print(f"{label:42s} {results[key]:12,.0f} {results[agent_key]:14,.0f}")
    print(
        f"ratios: 4 robots / minigrid = {results['minigrid_ratio']:.2f}x, "
        f"32 robots / minigrid = {results['minigrid_ratio_32']:.2f}x, "
        f"4 robots / pursuit = {results['pursuit_ratio']:.1f}x"
    )
    for key, target in TARGETS.items():
        verdict = "ok" if results[key] >= target else "BELOW TARGET"
        print(f"target {key} >= {target:,.1f}: {results[key]:,.2f} {verdict}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
    return results


if __name__ == "__main__":
    main()
