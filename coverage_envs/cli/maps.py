"""``coverage-envs maps``: list the bundled maps with their size and obstacle ratio."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser("maps", help="list the bundled maps (size, obstacle ratio)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from coverage_envs.map_io import bundled_map_names, load_map

    rows: list[dict[str, Any]] = []
    for name in bundled_map_names():
        grid = load_map(name)
        rows.append(
            {
                "name": name,
                "rows": grid.rows,
                "cols": grid.cols,
                "obstacle_ratio": round(grid.obstacle_ratio, 4),
                "free_cells": grid.n_free,
                "components": grid.n_components,
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'map':<26} {'rows x cols':>11} {'obstacles':>9} {'free':>6} {'comp.':>5}")
    for row in rows:
        size = f"{row['rows']} x {row['cols']}"
        print(
            f"{row['name']:<26} {size:>11} {row['obstacle_ratio'] * 100:8.1f}% "
            f"{row['free_cells']:>6} {row['components']:>5}"
        )
    return 0
