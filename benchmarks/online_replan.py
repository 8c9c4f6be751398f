"""Issue 31's planning-time goals of ``expert-online`` on an online suite (prints, writes nothing).

Per sensing radius: the replans per episode, the seconds of one replan (median and 90th
percentile over every replan of the episodes played) against the goal of 50 ms on 32 x 32
(median), and the episode's whole planning time (the first plan and every replan) over the
oracle ``expert``'s one plan of the true map (goal: under 5 x), and the mean per-episode makespan
over the oracle's, with the machine's load. ``--horizon`` sets ``ExpertOnlinePolicy``'s lazy-replan
horizon (``inf``: replan on every cut); a comma list compares several on the same episodes (the
oracle plays each episode once).

Usage::

    python benchmarks/online_replan.py                               # heldout-online-32, 2 episodes a row
    python benchmarks/online_replan.py --suite heldout-online-16 --per-row 8
    python benchmarks/online_replan.py --suite validation-online-32 --horizon inf,16,8,4
"""

from __future__ import annotations

import argparse
import os
from collections import defaultdict

import numpy as np

from baselines.evaluation import episode_env, run_episode
from baselines.expert import ExpertPolicy
from baselines.expert_online import DEFAULT_HORIZON, ExpertOnlinePolicy
from baselines.suites import SUITES, get_suite

#: A table row: (horizon, sensing radius).
Key = tuple[int | None, int]


def horizons(text: str) -> list[int | None]:
    """``--horizon``'s comma list: ints >= 1, ``inf`` for ``None`` (replan on every cut)."""
    values: list[int | None] = []
    for part in text.split(","):
        part = part.strip().lower()
        if part in ("inf", "none"):
            values.append(None)
        elif part.isdigit() and int(part) >= 1:
            values.append(int(part))
        else:
            raise argparse.ArgumentTypeError(f"a horizon is an int >= 1 or inf, got {part!r}")
    return values


def label(horizon: int | None) -> str:
    return "inf" if horizon is None else str(horizon)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="heldout-online-32", choices=[s for s in SUITES if "online" in s])
    parser.add_argument("--per-row", type=int, default=2, help="episodes per family x radius (default: 2)")
    parser.add_argument(
        "--horizon",
        type=horizons,
        default=[DEFAULT_HORIZON],
        help=f"lazy-replan horizon(s), comma list, inf = every cut (default: {label(DEFAULT_HORIZON)})",
    )
    args = parser.parse_args()
    suite = get_suite(args.suite)
    radius_of = {e.map: e.sensing_radius for e in suite.entries}
    oracle = ExpertPolicy()
    onlines = {h: ExpertOnlinePolicy(horizon=h) for h in args.horizon}
    oracle.prepare()
    replans: dict[Key, list[float]] = defaultdict(list)
    counts: dict[Key, list[int]] = defaultdict(list)
    ratios: dict[Key, list[float]] = defaultdict(list)
    makespans: dict[Key, list[float]] = defaultdict(list)
    for map_spec, n_robots, seed in suite.row_episodes(args.per_row):
        radius = radius_of[map_spec]
        assert radius is not None
        map_label, env = episode_env(map_spec, n_robots)
        oracle_row = run_episode(oracle, env, seed, map_label=map_label)
        for horizon, online in onlines.items():
            online_row = run_episode(online, env, seed, map_label=map_label)
            assert online_row["coverage_rate"] == 1.0, online_row
            key = (horizon, radius)
            replans[key].extend(online.replan_seconds)
            counts[key].append(len(online.replan_seconds))
            ratios[key].append(online_row["planning_seconds"] / oracle_row["planning_seconds"])
            makespans[key].append(online_row["makespan"] / oracle_row["makespan"])
    print(f"# expert-online planning on {suite.name}, {args.per_row} episodes per row")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores\n")
    print(
        "| horizon | sensing radius | episodes | replans / episode | replan ms, median | replan ms, p90 "
        "| planning / oracle plan, median | makespan / oracle, mean |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for horizon, radius in sorted(replans, key=lambda key: (key[1], key[0] is None, key[0] or 0)):
        key = (horizon, radius)
        ms = 1000 * np.asarray(replans[key] or [np.nan])
        print(
            f"| {label(horizon)} | {radius} | {len(counts[key])} | {np.mean(counts[key]):.1f} | {np.median(ms):.1f} | "
            f"{np.percentile(ms, 90):.1f} | {np.median(ratios[key]):.1f} x | {np.mean(makespans[key]):.3f} x |"
        )


if __name__ == "__main__":
    main()
