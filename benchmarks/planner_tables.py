"""Evidence for the coverage planner: the paper's Tables 3 and 4, optimality gaps, robustness, timing.

Huang, Li and Zhao, "A Multi-robot Coverage Path Planning Algorithm Based on Improved DARP
Algorithm", Section 4. Writes one Markdown file per table to ``benchmarks/results/`` and prints
them. Usage::

    python benchmarks/planner_tables.py            # everything
    python benchmarks/planner_tables.py --only table3 timing --seeds 3
"""

from __future__ import annotations

import argparse
import itertools
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from coverage_envs.grid_map import GridMap
from coverage_envs.map_generators import generator_from_spec
from coverage_envs.map_io import bundled_map_names, load_map
from coverage_envs.starts import resolve_starts
from planners import plan

RESULTS = Path(__file__).resolve().parent / "results"
T_S, T_T = 1.0, 1.5


def spread(grid: GridMap, n: int, seed: int) -> list[tuple[int, int]]:
    return resolve_starts(grid, "spread", n, np.random.default_rng(seed))


def table3(seeds: int) -> str:
    """Paper Table 3: DARP+STC vs A*-DARP+STC on paper-a/b/c, 3-5 robots (times averaged over seeds)."""
    variants = {
        "DARP+STC": {"method": "darp-stc"},
        "A*-DARP+STC": {"method": "darp-stc", "division": "geodesic"},
        "expert": {"method": "expert"},
    }
    lines = [
        f"Max / Min / Ave / Ratio of the robots' times T_i (t_s = {T_S}, t_t = {T_T}), mean over "
        f"{seeds} spread-start seeds; paths are plain STC (no UF) for the two paper columns, "
        "`expert` adds UF, turn-aware trees, the path portfolio and cell-moving rebalancing. `conv` = "
        "share of runs where DARP met its threshold.",
        "",
        "| map | robots | " + " | ".join(f"{v} Max | Min | Ave | Ratio | conv" for v in variants) + " |",
        "|---|---|" + "---|---|---|---|---|" * len(variants),
    ]
    for name in ("paper-a", "paper-b", "paper-c"):
        grid = load_map(name)
        for n in (3, 4, 5):
            cells = [name, str(n)]
            for kwargs in variants.values():
                rows = []
                for seed in range(seeds):
                    result = plan(grid, spread(grid, n, seed), seed=seed, **kwargs)  # type: ignore[arg-type]
                    m = result.metrics
                    rows.append(
                        (m["makespan"], m["min_time"], m["mean_time"], m["time_ratio"],
                         float(result.diagnostics["converged"]))
                    )
                mean = np.mean(np.array(rows, dtype=float), axis=0)
                cells += [f"{mean[0]:.1f}", f"{mean[1]:.1f}", f"{mean[2]:.1f}", f"{mean[3]:.2f}", f"{mean[4]:.0%}"]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table4(seeds: int) -> str:
    """Paper Table 4: coverage of STC vs UF-STC with 3 robots."""
    lines = [
        f"Coverage rate of the reachable free cells, 3 robots, mean (min) over {seeds} spread-start seeds. "
        "STC = `darp-stc`; UF-STC = `astar-darp-uf-stc`.",
        "",
        "| map | small cells | STC coverage | UF-STC coverage (min) | UF-STC makespan |",
        "|---|---|---|---|---|",
    ]
    for name in ("paper-d", "paper-e", "random-32-32-20", "room-32-32-4", "warehouse-10-20-10-2-1"):
        grid = load_map(name)
        stc, uf, spans = [], [], []
        small = 0
        for seed in range(seeds):
            starts = spread(grid, 3, seed)
            stc.append(plan(grid, starts, method="darp-stc", seed=seed).metrics["coverage_rate"])
            result = plan(grid, starts, method="astar-darp-uf-stc", seed=seed)
            uf.append(result.metrics["coverage_rate"])
            spans.append(result.metrics["makespan"])
            small = int(result.small_cells.sum())
        lines.append(
            f"| {name} | {small} | {np.mean(stc) * 100:.1f}% | {np.mean(uf) * 100:.1f}% ({min(uf) * 100:.1f}%) "
            f"| {np.mean(spans):.1f} |"
        )
    return "\n".join(lines)


#: Extra :func:`planners.plan` options for the ``gaps`` and ``timing`` tables (``--cover``,
#: ``--second-round``, ``--chains``, ``--no-local-search``).
PLAN_OPTIONS: dict[str, bool] = {}
#: Map sizes of the ``timing`` table (``--sizes``).
SIZES = [32, 64, 128, 256]
#: Preset of the ``gaps`` and ``timing`` tables (``--method``).
METHOD = ["expert"]


def gaps(seeds: int) -> str:
    """Expert preset (or ``--method``) on every bundled map: makespan over the lower bounds."""
    extra = "".join(f", {k}={v}" for k, v in PLAN_OPTIONS.items())
    method = METHOD[0]
    lines = [
        f"`{method}` preset{extra}, spread starts, mean (worst) over {seeds} seeds. Gap = makespan / "
        "(ceil(reachable / n) - 1). Goals: <= 1.10 at ~10 % obstacles, <= 1.25 at >= 40 %. "
        "Certified = `relaxation_lower_bound` (the linear relaxation of the coverage problem: no plan "
        "of these robots has a lower makespan); bound / LB = how far above ceil(reachable / n) - 1 "
        "every plan must be (so a gap goal below it cannot be met); certified gap = makespan / "
        "certified bound.",
        "",
        "| map | obstacles | small cells | robots | gap mean | gap worst | bound / LB | certified gap mean "
        "| certified gap worst | Ratio | coverage | plan s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in bundled_map_names():
        grid = load_map(name)
        for n in (4, 8):
            g, lift, cg, ratio, cov, secs = [], [], [], [], [], []
            small = 0
            for seed in range(seeds):
                result = plan(grid, spread(grid, n, seed), method=method, seed=seed, certify=True, **PLAN_OPTIONS)
                m = result.metrics
                g.append(m["optimality_gap"])
                lift.append(m["relaxation_lower_bound"] / m["lower_bound"] if m["lower_bound"] > 0 else 1.0)
                cg.append(m["relaxation_gap"])
                ratio.append(m["time_ratio"])
                cov.append(m["coverage_rate"])
                secs.append(result.planning_time)
                small = int(result.small_cells.sum())
            lines.append(
                f"| {name} | {grid.obstacle_ratio * 100:.1f}% | {small} | {n} | {np.mean(g):.3f} | {max(g):.3f} "
                f"| {min(lift):.3f} | {np.mean(cg):.3f} | {max(cg):.3f} | {np.mean(ratio):.2f} "
                f"| {min(cov) * 100:.1f}% | {np.mean(secs):.2f} |"
            )
    return "\n".join(lines)


def robustness(seeds: int) -> str:
    """Generated maps: share of valid connected balanced divisions and the largest discrepancy."""
    lines = [
        f"Generated maps (`random-S-S-P`: single-cell obstacles, so few free mega cells at 30-43 %; "
        f"`blobs-S-S-P`: rectangles, the case DARP has to work for), one free component, robots 3-5, "
        f"{seeds} map seeds each (start seed = map seed). valid = every territory 4-connected, holds its "
        "start, all reachable cells covered. conv = DARP met its threshold (else the connected fallback "
        "was used). Discrepancy = max_i |k_i - f_i| / f_i of the DARP mega-cell weights; time spread = "
        "makespan / mean time.",
        "",
        "| maps | method | runs | valid | DARP conv | discrepancy mean | discrepancy max | time spread max "
        "| gap mean | plan s max |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for size in (32, 64):
        for ratio, kind in itertools.product((10, 30, 43), ("random", "blobs")):
            spec = f"{kind}-{size}-{size}-{ratio}"
            make = generator_from_spec(spec)
            for method in ("astar-darp-uf-stc", "expert"):
                valid, conv, disc, spread_t, gap, secs = [], [], [], [], [], []
                for seed in range(seeds):
                    grid = make(np.random.default_rng(seed))
                    for n in (3, 4, 5):
                        result = plan(grid, spread(grid, n, seed), method=method, seed=seed)
                        d, m = result.diagnostics, result.metrics
                        valid.append(d["valid_territories"] and m["coverage_rate"] == 1.0)
                        conv.append(d["converged"])
                        disc.append(d["max_share_discrepancy"])
                        spread_t.append(m["makespan"] / max(m["mean_time"], 1e-9))
                        gap.append(m["optimality_gap"])
                        secs.append(result.planning_time)
                lines.append(
                    f"| {spec} | {method} | {len(valid)} | {np.mean(valid):.0%} | {np.mean(conv):.0%} "
                    f"| {np.mean(disc):.3f} | {max(disc):.3f} | {max(spread_t):.2f} | {np.mean(gap):.3f} "
                    f"| {max(secs):.2f} |"
                )
    return "\n".join(lines)




def machine_reference() -> float:
    """Seconds for a fixed pure-Python and numpy workload (independent of this project's code),
    so timing tables made in slow and quiet phases of a shared machine can be told apart."""
    began = time.perf_counter()
    total = 0
    for i in range(3_000_000):
        total += i * i % 7
    np.sort(np.random.default_rng(0).random(3_000_000))
    return time.perf_counter() - began


def timing(seeds: int) -> str:
    """Planning time vs map size (expert preset, or ``--method``)."""
    method = METHOD[0]
    extra = "".join(f", {k}={v}" for k, v in PLAN_OPTIONS.items())
    reference_before = machine_reference()
    lines = [
        f"`{method}` preset{extra} planning time in seconds on this machine, mean / worst over {seeds} seeds "
        "x maps `random-S-S-10`, `random-S-S-30`, `blobs-S-S-30`. Targets: 64 x 64 with 5 robots < 1 s "
        "worst case; 256 x 256 with 8 robots < 30 s.",
        "",
        "| size | robots | mean s | worst s | gap mean |",
        "|---|---|---|---|---|",
    ]
    for size in SIZES:
        specs = [f"random-{size}-{size}-10", f"random-{size}-{size}-30", f"blobs-{size}-{size}-30"]
        for n in (4, 5, 8):
            if n == 5 and size != 64:
                continue
            secs, gap = [], []
            for spec in specs:
                make = generator_from_spec(spec)
                for seed in range(seeds):
                    grid = make(np.random.default_rng(seed))
                    starts = spread(grid, n, seed)
                    began = time.perf_counter()
                    result = plan(grid, starts, method=method, seed=seed, **PLAN_OPTIONS)
                    secs.append(time.perf_counter() - began)
                    gap.append(result.metrics["optimality_gap"])
            lines.append(f"| {size} x {size} | {n} | {np.mean(secs):.2f} | {max(secs):.2f} | {np.mean(gap):.3f} |")
    lines += [
        "",
        f"Machine reference (`machine_reference()`, a fixed Python + numpy workload): "
        f"{reference_before:.2f} s before the table, {machine_reference():.2f} s after.",
    ]
    return "\n".join(lines)


TABLES: dict[str, tuple[str, Callable[[int], str]]] = {
    "table3": ("Paper Table 3: DARP+STC vs A*-DARP+STC", table3),
    "table4": ("Paper Table 4: coverage of STC vs UF-STC", table4),
    "gaps": ("Expert makespan over the lower bound, every bundled map", gaps),
    "robustness": ("Robustness of the division on generated maps", robustness),
    "timing": ("Planning time vs map size", timing),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(TABLES), help="tables to build (default all)")
    parser.add_argument("--seeds", type=int, default=5, help="start / map seeds per cell")
    parser.add_argument("--cover", action="store_true", help="gaps and timing tables with plan(cover=True)")
    parser.add_argument(
        "--second-round", action="store_true", help="gaps and timing tables with plan(second_round=True)"
    )
    parser.add_argument(
        "--chains", action="store_true", help="gaps and timing tables with plan(chains=True)"
    )
    parser.add_argument(
        "--no-local-search", action="store_true", help="gaps and timing tables with plan(local_search=False)"
    )
    parser.add_argument("--method", default="expert", help="preset of the gaps and timing tables")
    parser.add_argument("--sizes", type=int, nargs="*", help="map sizes of the timing table (default 32 64 128 256)")
    args = parser.parse_args()
    if args.sizes:
        SIZES[:] = args.sizes
    METHOD[0] = args.method
    if args.cover:
        PLAN_OPTIONS["cover"] = True
    if args.second_round:
        PLAN_OPTIONS["second_round"] = True
    if args.chains:
        PLAN_OPTIONS["chains"] = True
    if args.no_local_search:
        PLAN_OPTIONS["local_search"] = False
    RESULTS.mkdir(parents=True, exist_ok=True)
    for key in args.only or list(TABLES):
        title, build = TABLES[key]
        began = time.perf_counter()
        body = build(args.seeds)
        text = f"### {title}\n\n{body}\n\n_({time.perf_counter() - began:.0f} s to build)_\n"
        (RESULTS / f"planner_{key}.md").write_text(text)
        print(text, flush=True)


if __name__ == "__main__":
    main()
