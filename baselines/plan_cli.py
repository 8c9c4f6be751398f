"""``coverage-envs plan``: run the coverage planner on a map and write ``plan.json`` and ``plan.png``."""

from __future__ import annotations

import argparse

from coverage_envs.cli import non_negative_int


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    from planners import DEFAULT_METHOD, PRESETS

    parser = subparsers.add_parser(
        "plan", help="plan multi-robot coverage paths (A*-DARP + UF-STC) and draw them"
    )
    parser.add_argument("--map", required=True, help="bundled map name or path to a map file")
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--robots", type=int, help="number of robots, spread over the map")
    group.add_argument("--starts", help='explicit starts "r,c;r,c;..."')
    parser.add_argument("--method", default=DEFAULT_METHOD, choices=sorted(PRESETS), help="planner preset")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="seed for spread starts and the planner")
    parser.add_argument("--return-to-start", action="store_true", help="end every path at its start")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--no-figure", action="store_true", help="skip plan.png")
    parser.add_argument(
        "--certify",
        action="store_true",
        help="also solve the coverage relaxation: a makespan lower bound no plan can beat (certified gap)",
    )
    parser.add_argument(
        "--second-round",
        action="store_true",
        help="run the planner's second round on any map size (by default only on maps of up to 2,500 "
        "reachable cells): lower makespans on large maps for about twice the planning time",
    )
    parser.set_defaults(func=run)


def parse_starts(text: str) -> list[tuple[int, int]]:
    """``"r,c;r,c"`` -> ``[(r, c), (r, c)]``."""
    starts = []
    for k, item in enumerate(part for part in text.split(";") if part.strip()):
        pieces = item.split(",")
        if len(pieces) != 2:
            raise ValueError(f"start {k} {item!r}: expected 'row,col'")
        try:
            starts.append((int(pieces[0]), int(pieces[1])))
        except ValueError:
            raise ValueError(f"start {k} {item!r}: row and col must be integers") from None
    if not starts:
        raise ValueError("--starts is empty")
    return starts


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from coverage_envs.map_io import load_map
    from coverage_envs.starts import resolve_starts
    from planners import plan

    grid = load_map(args.map)
    if args.starts is not None:
        starts = resolve_starts(grid, parse_starts(args.starts), None, np.random.default_rng(args.seed))
    else:
        starts = resolve_starts(grid, "spread", args.robots, np.random.default_rng(args.seed))
    result = plan(
        grid,
        starts,
        method=args.method,
        seed=args.seed,
        return_to_start=args.return_to_start,
        certify=args.certify,
        second_round=True if args.second_round else None,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    payload = result.to_dict()
    payload["map"] = {"name": grid.name, "rows": grid.rows, "cols": grid.cols}
    (out / "plan.json").write_text(json.dumps(payload, indent=1))
    if not args.no_figure:
        from baselines.plan_figure import draw_plan

        draw_plan(grid, result, out / "plan.png")
    m = result.metrics
    certified = (
        f"; certified bound {m['relaxation_lower_bound']:.1f}, gap {m['relaxation_gap']:.3f}" if args.certify else ""
    )
    print(
        f"{grid.name}: {len(starts)} robots, {args.method}: coverage {m['coverage_rate'] * 100:.1f}%, "
        f"makespan {m['makespan']:.1f} (lower bound {m['lower_bound']:.0f}, gap {m['optimality_gap']:.3f}"
        f"{certified}), planned in {result.planning_time:.2f} s -> {out}"
    )
    return 0
