"""The DAgger recipe on 16 x 16 maps of the four suite families, 2-4 robots, within a wall-clock budget.

Recipe (``train.dagger``): the observation gains the ``work_distance``, ``teammates`` and
``last_blocked`` channels; 240 teacher-driven episodes cycling through the families
(single-cell obstacles, rectangles, rooms, corridor mazes; new maps from training seeds) and
2, 3, 4 robots; then DAgger rounds of 96 student-driven, teacher-labelled episodes, each followed
by 3 epochs on the aggregated data, until the ``--minutes`` budget (no round starts that would
not fit). The teacher labels any state: ``greedy`` (nearest uncovered cell), ``greedy-team`` (nearest
uncovered cell of the robot's own Voronoi region) or ``replan``
(the expert replanned whenever the state leaves its plan). The model is a MAPPO zip (the
observation settings stored in it), so ``mappo:OUT/model.zip`` is a policy for
``coverage-envs evaluate`` and ``--init-from`` for MAPPO fine-tuning.

Variants for the ablations: ``--teacher greedy-team``, ``--teacher replan``, ``--no-channels`` (the default
observation),
``--dagger-rounds 0`` (BC only). Choose among them on the validation suite only::

    coverage-envs evaluate --suite validation-16 --policies expert,greedy,mappo:OUT/model.zip --out ...

Usage::

    python benchmarks/train_dagger_recipe.py --out runs/dagger [--minutes 25] [--teacher greedy|greedy-team|replan]
        [--no-channels] [--dagger-rounds N] [--seed 0]

Writes ``OUT/model.zip``, ``OUT/progress.csv``, ``OUT/learning_curve.png``, ``OUT/recipe.md`` and
``OUT/recipe.json`` (the arguments, the wall-clock minutes and the progress rows).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import torch

from train.dagger import CHANNELS, DaggerConfig, train_dagger
from train.teachers import DAGGER_TEACHERS, teacher_channels


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("runs/dagger"))
    parser.add_argument("--minutes", type=float, default=25.0, help="training budget (default: %(default)s)")
    parser.add_argument("--teacher", choices=DAGGER_TEACHERS, default="greedy")
    parser.add_argument("--no-channels", action="store_true", help="the default observation (ablation)")
    parser.add_argument("--episodes", type=int, default=240, help="teacher-driven episodes")
    parser.add_argument("--dagger-rounds", type=int, default=12, help="at most (the budget stops them first)")
    parser.add_argument("--dagger-episodes", type=int, default=96)
    parser.add_argument("--epochs", type=int, default=8)
    parser.add_argument("--dagger-epochs", type=int, default=3)
    parser.add_argument("--arch", choices=("cnn", "mlp"), default="cnn")
    parser.add_argument("--keep-rounds", action="store_true", help="also save OUT/round-K.zip after each round")
    parser.add_argument("--max-replans", type=int, default=20, help="replan teacher: plans per episode at most")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--smoke", action="store_true", help="tiny settings on 8 x 8 / 12 x 12 maps (tests: about a minute)"
    )
    return parser.parse_args(argv)


def recipe_config(args: argparse.Namespace) -> DaggerConfig:
    """The :class:`DaggerConfig` the arguments describe."""
    options: dict[str, Any] = {
        "out": args.out,
        "teacher": args.teacher,
        "observation": {} if args.no_channels else {**CHANNELS, **teacher_channels(args.teacher)},
        "episodes": args.episodes,
        "dagger_rounds": args.dagger_rounds,
        "dagger_episodes": args.dagger_episodes,
        "epochs": args.epochs,
        "dagger_epochs": args.dagger_epochs,
        "arch": args.arch,
        "seed": args.seed,
        "minutes": args.minutes,
        "max_replans": args.max_replans,
        "keep_rounds": args.keep_rounds,
    }
    if args.smoke:
        options.update(
            families=("random-8-8-10", "rooms-12-12-4"),
            robots=(2, 3),
            episodes=6,
            dagger_rounds=1,
            dagger_episodes=2,
            epochs=1,
            dagger_epochs=1,
            env_kwargs={"max_cycles": 60},
        )
    return DaggerConfig(**options)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    torch.set_num_threads(1)
    config = recipe_config(args)
    result = train_dagger(config)
    rows = result["rows"]
    last = rows[-1]
    lines = [
        f"# DAgger recipe: {config.teacher} teacher, {'default observation' if args.no_channels else 'channels on'}",
        "",
        f"- families {', '.join(config.families)}; robots {', '.join(map(str, config.robots))}; "
        f"observation keywords {config.observation or 'none (defaults)'}",
        f"- {len(rows) - 1} DAgger rounds after {config.episodes} teacher episodes; {result['samples']:,} robot-steps; "
        f"final teacher-action accuracy {100 * last['accuracy']:.1f} %",
        f"- wall-clock {result['minutes']:.1f} min (budget {config.minutes} min; data, fitting and the "
        "per-round curve episodes)",
        "",
        "| round | minutes | robot-steps | driver coverage % | accuracy % | curve complete % | curve x greedy |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        lines.append(
            f"| {int(row['round'])} | {row['minutes_with_curve']:.1f} | {int(row['samples']):,} | "
            f"{100 * row['driver_coverage']:.1f} | {100 * row['accuracy']:.1f} | "
            f"{100 * row.get('curve_complete', float('nan')):.0f} | {row.get('curve_over_greedy', float('nan')):.2f} |"
        )
    lines += ["", "![learning curve](learning_curve.png)", ""]
    (config.out / "recipe.md").write_text("\n".join(lines))
    record = {"args": vars(args), "minutes": result["minutes"], "samples": result["samples"], "progress": rows}
    (config.out / "recipe.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    print("\n".join(lines))
    return result


if __name__ == "__main__":
    main()
