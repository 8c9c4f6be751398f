"""Where the expert's certified gap lies: imbalance between robots or work above the bound.

For each bundled map, 4 and 8 robots (spread starts, ``--seeds`` seeds), plans with the
``expert`` preset (``--chains``: with the opt-in chain moves; ``--no-local-search``: without the
local search across robots, ``local_search=False``) and ``certify=True`` and splits

    certified gap = makespan / bound = (makespan / mean time) x (mean time / bound)

into the *balance* factor (how much slower the critical robot is than the mean robot) and the
*work* factor (the robots' mean time over the certified bound, which is the linear relaxation's
optimum over ``n``, rounded up to the time step: the sum of times of the best fractional
coverage, shared equally). It also prints the critical (slowest) robot: its territory's cells,
its moves, revisits (moves beyond ``cells - 1``), turns and kind of walk, and two candidate
tightenings of the bound that hold for every plan (``docs/planner.md``, "Tighter bounds tried";
both rounded up to the time step too, as a ratio to the certified bound). A table of the means
per map family follows the rows (the families whose maps were all run):

* ``reach``: the least ``T`` for which every cell can be given to a robot whose start is within
  ``T`` moves of it with at most ``T + 1`` cells per robot (a robot of time ``T`` makes at most
  ``T / t_s`` moves, so it visits at most ``T / t_s + 1`` cells, all within ``T / t_s`` moves
  of its start); checked by a maximum flow, bisected over ``T``;
* ``cuts``: the relaxation with connectivity cuts: for a set ``S`` of cells that holds no start,
  side uses leaving ``S`` plus path ends in ``S`` are at least 2 (a robot comes in from its start
  outside ``S`` and either leaves again or ends inside); sets from the connected components of
  the solution's used links, cut rounds until none is violated.

The families: corridor maze (maze-32-32-2), rooms (room-32-32-4, room-64-64-8), warehouse
(warehouse-10-20-10-2-1), scattered obstacles (random-32-32-20, random-64-64-10, den312d),
open / paper (the empty and paper maps).

Usage::

    python benchmarks/planner_gap_sources.py --seeds 1 --maps maze-32-32-2 room-32-32-4
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from planner_tables import T_S, T_T, spread
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, csr_matrix, vstack
from scipy.sparse.csgraph import connected_components, maximum_flow

from coverage_envs.lower_bounds import _SLACK, relaxation_program, turn_lower_bound
from coverage_envs.map_io import bundled_map_names, load_map
from planners import plan
from planners.paper.distances import set_distance
from planners.pipeline import on_time_steps, reachable_space

#: Map families of the summary table: name, the bundled maps' name prefixes (or names).
FAMILIES = [
    ("corridor maze", ("maze-32-32-2",)),
    ("rooms", ("room-32-32-4", "room-64-64-8")),
    ("warehouse", ("warehouse-10-20-10-2-1",)),
    ("scattered obstacles", ("random-32-32-20", "random-64-64-10", "den312d")),
    ("open / paper", ("empty-", "paper-")),
]


def family_of(name: str) -> str | None:
    """The family of a bundled map (:data:`FAMILIES`), ``None`` for a map in none."""
    for family, prefixes in FAMILIES:
        if any(name == p or (p.endswith("-") and name.startswith(p)) for p in prefixes):
            return family
    return None


def family_table(rows: dict[tuple[str, int], list[tuple[float, float, float]]], names: list[str]) -> list[str]:
    """Means of (certified gap, balance, work) per family and robot count, for the families
    whose bundled maps are all in ``names``."""
    every = bundled_map_names()
    lines = ["| family | robots | certified gap | balance | work |", "|---|---|---|---|---|"]
    for family, _ in FAMILIES:
        members = [m for m in every if family_of(m) == family]
        if not members or any(m not in names for m in members):
            continue
        for n in (4, 8):
            gap, balance, work = np.mean(np.array(rows[(family, n)]), axis=0)
            lines.append(f"| {family} | {n} | {gap:.3f} | {balance:.3f} | {work:.3f} |")
    return lines


def reach_bound(cells: np.ndarray, starts: list[tuple[int, int]], t_s: float = 1.0) -> float:
    """The least ``T`` (moves) with a cell-to-robot assignment of reach ``T`` and ``T + 1`` cells
    per robot, times ``t_s`` (module docstring)."""
    n, count = len(starts), int(cells.sum())
    reach = []
    for s in starts:
        one = np.zeros_like(cells)
        one[s] = True
        reach.append(set_distance(cells, one)[cells])
    distance = np.array(reach)
    sink = n + count + 1

    def feasible(moves: int) -> bool:
        robot, cell = np.nonzero(distance <= moves)
        tail = np.concatenate([np.zeros(n, int), 1 + robot, 1 + n + np.arange(count)])
        head = np.concatenate([1 + np.arange(n), 1 + n + cell, np.full(count, sink)])
        capacity = np.concatenate([np.full(n, moves + 1), np.ones(robot.size + count)]).astype(np.int32)
        graph = csr_matrix((capacity, (tail, head)), shape=(sink + 1, sink + 1))
        return int(maximum_flow(graph, 0, sink).flow_value) == count

    low, high = 0, count
    while low < high:
        middle = (low + high) // 2
        if feasible(middle):
            high = middle
        else:
            low = middle + 1
    return low * t_s


def cut_bound(
    cells: np.ndarray, starts: list[tuple[int, int]], t_s: float = 1.0, t_t: float = 1.5, rounds: int = 30
) -> float:
    """:func:`coverage_envs.lower_bounds.relaxation_lower_bound` with connectivity cuts (module docstring)."""
    n_robots = len(starts)
    relaxation = relaxation_program(cells, starts, t_s, t_t)
    program, cost, end_weight = relaxation.program, relaxation.cost, relaxation.end_weight
    base, lower, upper = relaxation.matrix, relaxation.lower, relaxation.upper
    vc, vk = program.var_cell, program.var_kind
    n = program.where.size
    has_start = np.zeros(n, dtype=bool)
    has_start[relaxation.start_cells] = True
    # Every side use: its variable, the neighbour cell it leads to, how often.
    offsets = np.array([-program.width, -1, program.width, 1])
    use_var, use_cell, use_count = [], [], []
    for side in range(4):
        var = np.flatnonzero(program.uses[vk, side] > 0)
        use_var.append(var)
        use_cell.append(program.position[program.where[vc[var]] + offsets[side]])
        use_count.append(program.uses[vk[var], side])
    uv, uc, ucount = (np.concatenate(a) for a in (use_var, use_cell, use_count))
    cuts: list[tuple[np.ndarray, np.ndarray]] = []
    seen: set[bytes] = set()
    value = 0.0
    for _ in range(rounds):
        if cuts:
            entries = coo_matrix(
                (
                    np.concatenate([w for _, w in cuts]),
                    (
                        np.concatenate([np.full(v.size, k) for k, (v, _) in enumerate(cuts)]),
                        np.concatenate([v for v, _ in cuts]),
                    ),
                ),
                shape=(len(cuts), vc.size),
            )
            matrix = vstack([base, entries]).tocsr()
            low = np.concatenate([lower, np.full(len(cuts), 2.0)])
            high = np.concatenate([upper, np.full(len(cuts), np.inf)])
        else:
            matrix, low, high = base, lower, upper
        result = milp(cost, constraints=LinearConstraint(matrix, low, high), bounds=Bounds(0, np.inf))
        if result.status != 0 or result.fun is None:
            raise RuntimeError(f"the relaxation was not solved: {result.message}")
        value = float(result.fun) * (1.0 - _SLACK) / n_robots
        x = result.x
        flow = coo_matrix((x[uv] * ucount, (vc[uv], uc)), shape=(n, n)).tocsr()
        flow = flow + flow.T
        added = 0
        for threshold in (1e-6, 0.5, 0.99):
            graph = flow.copy()
            graph.data[graph.data < threshold] = 0
            graph.eliminate_zeros()
            parts, label = connected_components(graph, directed=False)
            startless = np.bincount(label, weights=has_start, minlength=parts) == 0
            for part in np.flatnonzero(startless):
                inside = label == part
                leaving = inside[vc[uv]] & ~inside[uc]
                ends = inside[vc] & (end_weight > 0)
                variables = np.concatenate([uv[leaving], np.flatnonzero(ends)])
                weights = np.concatenate([ucount[leaving], end_weight[ends]])
                key = inside.tobytes()
                if float(weights @ x[variables]) < 2.0 - 1e-6 and key not in seen:
                    seen.add(key)
                    cuts.append((variables, weights))
                    added += 1
        if not added:
            break
    return max(turn_lower_bound(cells, n_robots, t_s, t_t), value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=1, help="start seeds per map and robot count")
    parser.add_argument("--maps", nargs="*", help="bundled maps (default all)")
    parser.add_argument("--chains", action="store_true", help="plan with chains=True")
    parser.add_argument("--no-local-search", action="store_true", help="plan with local_search=False")
    parser.add_argument("--no-bounds", action="store_true", help="skip the reach and cut bounds")
    args = parser.parse_args()
    extra = {"chains": True} if args.chains else {}
    if args.no_local_search:
        extra["local_search"] = False
    names = args.maps or bundled_map_names()
    rows: dict[tuple[str, int], list[tuple[float, float, float]]] = {}
    print(
        "| map | robots | seed | makespan | bound | gap | balance | work | critical: cells | moves | "
        "revisits | turns | walk | reach / bound | cuts / bound | plan s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    began = time.perf_counter()
    for name in names:
        grid = load_map(name)
        for n in (4, 8):
            for seed in range(args.seeds):
                starts = spread(grid, n, seed)
                result = plan(grid, starts, method="expert", seed=seed, certify=True, **extra)  # type: ignore[arg-type]
                m = result.metrics
                times = np.array([r.time for r in result.robots])
                critical = int(np.argmax(times))
                robot = result.robots[critical]
                bound = m["relaxation_lower_bound"]
                reachable = reachable_space(grid, starts, None).reachable
                tighter = ["-", "-"]
                if not args.no_bounds:
                    tighter = [
                        f"{on_time_steps(reach_bound(reachable, starts), T_S, T_T) / bound:.3f}",
                        f"{on_time_steps(cut_bound(reachable, starts), T_S, T_T) / bound:.4f}",
                    ]
                family = family_of(name)
                if family is not None:
                    balance, work = m["makespan"] / times.mean(), times.mean() / bound
                    rows.setdefault((family, n), []).append((m["relaxation_gap"], balance, work))
                print(
                    f"| {name} | {n} | {seed} | {m['makespan']:.1f} | {bound:.1f} | {m['relaxation_gap']:.3f} "
                    f"| {m['makespan'] / times.mean():.3f} | {times.mean() / bound:.3f} "
                    f"| {robot.territory_cells} | {robot.moves} | {robot.moves - robot.territory_cells + 1} "
                    f"| {robot.turns} | {result.diagnostics['walks'][critical]} | {tighter[0]} | {tighter[1]} "
                    f"| {result.planning_time:.2f} |",
                    flush=True,
                )
    summary = family_table(rows, names)
    if len(summary) > 2:
        print("\nMeans per family:\n")
        print("\n".join(summary))
    print(f"\n_({time.perf_counter() - began:.0f} s to build)_")


if __name__ == "__main__":
    main()
