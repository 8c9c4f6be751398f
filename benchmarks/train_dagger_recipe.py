"""The DAgger recipe on 16 x 16 maps of the four suite families, 2-4 robots (``--size 32``: 32 x 32
maps, 4 robots), within a budget on the wall clock or on the CPU clock (``--budget-clock``).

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

``--size 32`` (the 32 x 32 recipe, ``docs/training-32.md``): the defaults are the flags of the
shipped ``learned-32`` (``docs/training/dagger-32-relative/``): the ``greedy-sweep`` teacher, the
``work_relative`` channel, the families of :data:`RECIPE_FAMILIES_32` (the 32 x 32 suites'
generators and two like their bundled maps, the corridor mazes twice), 4 robots, a fresh actor;
84 teacher-driven episodes (6 epochs), then DAgger rounds of 28 episodes (2 epochs each) within
50 CPU minutes. That run was stopped by hand after DAgger round 5: ``--dagger-rounds 5`` reruns it.
``--init-from PATH`` starts the actor from a 16 x 16 model with the same observation settings
(a curriculum 16 -> 32).

Variants for the ablations: ``--teacher greedy-team``, ``--teacher replan``, ``--no-channels`` (the default
observation),
``--dagger-rounds 0`` (BC only). Choose among them on the validation suite only::

    coverage-envs evaluate --suite validation-16 --policies expert,greedy,mappo:OUT/model.zip --out ...

Usage::

    python benchmarks/train_dagger_recipe.py --out runs/dagger [--minutes 25] [--budget-clock wall|cpu]
        [--teacher greedy|greedy-team|greedy-sweep|greedy-corridor|greedy-rollout|replan]
        [--no-channels] [--work-relative] [--teammates-ahead] [--view-radius R]
        [--dagger-rounds N] [--seed 0]
    python benchmarks/train_dagger_recipe.py --size 32 --dagger-rounds 5 --out runs/dagger-32 [--minutes 50]
        [--init-from PATH|none]

Writes ``OUT/model.zip``, ``OUT/progress.csv``, ``OUT/learning_curve.png``, ``OUT/recipe.md`` and
``OUT/recipe.json`` (the arguments, the minutes on the budget clock and on the wall clock, and the
progress rows). On a shared machine count the budget on the CPU clock (``--budget-clock cpu``:
this process's CPU time, the same work as the same minutes on a dedicated core; the trainer is
single-threaded); the wall-clock minutes are recorded beside it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import torch

from coverage_envs.cli.args import non_negative_float, non_negative_int, positive_float, positive_int
from train.background_episodes import DRIVERS
from train.budget_clock import BUDGET_CLOCKS
from train.dagger import CHANNELS, FAMILIES_16, FAMILIES_32, DaggerConfig, train_dagger
from train.teachers import DAGGER_TEACHERS, TEACHERS, teacher_channels

#: The source checkout (the shipped models live under its ``docs/training/``).
REPO_ROOT = Path(__file__).resolve().parents[1]

#: The model a 32 x 32 run starts from by default: none, a fresh actor (the shipped ``learned-32``,
#: ``docs/training/dagger-32-relative/``, was trained from scratch: ``--init-from none``). A 16 x 16
#: model with the same observation settings can start one (``--init-from PATH``, a curriculum 16 -> 32).
INIT_32: Path | None = None

#: The families of the 32 x 32 recipe: :data:`train.dagger.FAMILIES_32` with the corridor mazes
#: twice (the shipped ``learned-32``'s ``--families``).
RECIPE_FAMILIES_32: tuple[str, ...] = (*FAMILIES_32, "maze-32-32-2")

#: Per map size: the families, robot counts and the defaults of the size-dependent options. The
#: ``--size 32`` defaults are the flags of the shipped ``learned-32`` (``docs/training/dagger-32-relative/
#: recipe.json``, ``docs/training-32.md``), whose run was stopped by hand after DAgger round 5
#: (``--dagger-rounds 5`` reruns that).
SIZES: dict[int, dict[str, Any]] = {
    16: {
        "families": FAMILIES_16,
        "robots": (2, 3, 4),
        "defaults": {"minutes": 25.0, "episodes": 240, "dagger_rounds": 12, "dagger_episodes": 96, "epochs": 8,
                     "dagger_epochs": 3, "init_from": None, "teacher": "greedy", "work_relative": False,
                     "budget_clock": "wall"},
    },
    32: {
        "families": RECIPE_FAMILIES_32,
        "robots": (4,),
        "defaults": {"minutes": 50.0, "episodes": 84, "dagger_rounds": 30, "dagger_episodes": 28, "epochs": 6,
                     "dagger_epochs": 2, "init_from": INIT_32, "teacher": "greedy-sweep", "work_relative": True,
                     "budget_clock": "cpu"},
    },
}  # fmt: skip


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("runs/dagger"))
    parser.add_argument("--size", type=int, choices=sorted(SIZES), default=16, help="map side (default: %(default)s)")
    parser.add_argument("--minutes", type=float, help="training budget (default: 25; --size 32: 50)")
    parser.add_argument(
        "--budget-clock",
        choices=sorted(BUDGET_CLOCKS),
        help="count --minutes on the wall clock or on this process's CPU time (default: wall; --size 32: cpu)",
    )
    parser.add_argument(
        "--teacher", choices=DAGGER_TEACHERS, help="the DAgger teacher (default: greedy; --size 32: greedy-sweep)"
    )
    parser.add_argument(
        "--families",
        help="comma-separated generator specs the episodes cycle through; a spec given twice gets twice the episodes "
        "(default: the four 16 x 16 suite families; --size 32: RECIPE_FAMILIES_32, the mazes twice)",
    )
    parser.add_argument(
        "--second-teacher",
        choices=TEACHERS,
        help="a second, costlier teacher (greedy-rollout) whose own episodes a second process plays during the run; "
        "every refit takes those finished so far (default: none)",
    )
    parser.add_argument(
        "--second-weight",
        type=positive_float,
        default=1.0,
        help="weight of a second-teacher robot-step (default: %(default)s)",
    )
    parser.add_argument(
        "--second-driver",
        choices=DRIVERS,
        default="teacher",
        help="who drives the second teacher's episodes: the teacher, the student of the last refit (DAgger), "
        "or every other one (default: %(default)s)",
    )
    parser.add_argument(
        "--second-steps",
        type=positive_int,
        help="the second teacher labels only the first N team steps of each of its episodes (which way each "
        "robot sets off: the rollout's largest gains; default: whole episodes)",
    )
    parser.add_argument(
        "--second-min-gain",
        type=non_negative_float,
        help="greedy-rollout as second teacher: leave the base's move only for a rollout at least this much "
        "shorter (makespan; default: 0, any gain)",
    )
    parser.add_argument(
        "--final-epochs",
        type=non_negative_int,
        default=0,
        help="passes over all the data after the second teacher stopped (default: %(default)s, no final fit)",
    )
    parser.add_argument("--no-channels", action="store_true", help="the default observation (ablation)")
    parser.add_argument(
        "--work-relative",
        action=argparse.BooleanOptionalAction,
        help="add the work_relative channel (the distance to work relative to the robot's own cell; "
        "default: off; --size 32: on)",
    )
    parser.add_argument(
        "--teammates-ahead",
        action="store_true",
        help="add the teammates_ahead channel (the teammates of a lower index, whose moves the team teachers "
        "settle first in a step; default: off)",
    )
    parser.add_argument(
        "--view-radius",
        type=positive_int,
        help="the observation window's radius r (a (2r + 1)-cell square; default: the env's, 5); at most the map "
        "side (a larger window needs a fresh actor: --init-from none)",
    )
    parser.add_argument("--episodes", type=int, help="teacher-driven episodes (default: 240; --size 32: 84)")
    parser.add_argument("--dagger-rounds", type=int, help="at most, the budget stops them first (default: 12; 32: 30)")
    parser.add_argument("--dagger-episodes", type=int, help="per round (default: 96; --size 32: 28)")
    parser.add_argument("--epochs", type=int, help="on the teacher's data (default: 8; --size 32: 6)")
    parser.add_argument("--dagger-epochs", type=int, help="after each round (default: 3; --size 32: 2)")
    parser.add_argument("--init-from", help="a MAPPO model zip to start from, or 'none' (default: none, a fresh actor)")
    parser.add_argument("--max-samples", type=int, default=400_000, help="robot-steps kept at most")
    parser.add_argument("--arch", choices=("cnn", "mlp"), default="cnn")
    parser.add_argument("--keep-rounds", action="store_true", help="also save OUT/round-K.zip after each round")
    parser.add_argument("--max-replans", type=int, default=20, help="replan teacher: plans per episode at most")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--smoke", action="store_true", help="tiny settings on 8 x 8 / 12 x 12 maps (tests: about a minute)"
    )
    args = parser.parse_args(argv)
    if args.second_teacher is None and (args.second_steps is not None or args.second_min_gain is not None):
        parser.error("--second-steps / --second-min-gain need --second-teacher")
    if args.second_min_gain is not None and args.second_teacher != "greedy-rollout":
        parser.error("--second-min-gain is an option of --second-teacher greedy-rollout")
    for name, value in SIZES[args.size]["defaults"].items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    if isinstance(args.init_from, Path):
        args.init_from = str(args.init_from)
    if args.init_from is not None and args.init_from.lower() == "none":
        args.init_from = None
    if args.init_from is not None and not Path(args.init_from).is_file():
        parser.error(f"--init-from: no model file {args.init_from!r}")
    return args


def observation_keywords(args: argparse.Namespace) -> dict[str, Any]:
    """The observation keywords of the run: the recipe's channels and the teacher's, or none."""
    teachers = [args.teacher] + ([args.second_teacher] if getattr(args, "second_teacher", None) else [])
    observation: dict[str, Any] = {}
    if not args.no_channels:
        observation.update(CHANNELS)
        for teacher in teachers:
            observation.update(teacher_channels(teacher))
    if args.work_relative:
        observation["work_relative"] = True
    if getattr(args, "teammates_ahead", False):
        observation["teammates_ahead"] = True
    if getattr(args, "view_radius", None) is not None:
        observation["view_radius"] = args.view_radius
    return observation


def recipe_config(args: argparse.Namespace) -> DaggerConfig:
    """The :class:`DaggerConfig` the arguments describe."""
    options: dict[str, Any] = {
        "out": args.out,
        "families": tuple(args.families.split(",")) if args.families else SIZES[args.size]["families"],
        "robots": SIZES[args.size]["robots"],
        "teacher": args.teacher,
        "observation": observation_keywords(args),
        "episodes": args.episodes,
        "dagger_rounds": args.dagger_rounds,
        "dagger_episodes": args.dagger_episodes,
        "epochs": args.epochs,
        "dagger_epochs": args.dagger_epochs,
        "arch": args.arch,
        "seed": args.seed,
        "minutes": args.minutes,
        "budget_clock": args.budget_clock,
        "max_replans": args.max_replans,
        "keep_rounds": args.keep_rounds,
        "max_samples": args.max_samples,
        "init_from": None if args.init_from is None else Path(args.init_from),
        "second_teacher": args.second_teacher,
        "second_weight": args.second_weight,
        "second_driver": args.second_driver,
        "second_options": {} if args.second_min_gain is None else {"min_gain": args.second_min_gain},
        "second_steps": args.second_steps,
        "final_epochs": args.final_epochs,
    }
    if args.smoke:
        options.update(
            families=("random-8-8-10", "rooms-12-12-4"),
            robots=(2, 3) if args.size == 16 else (4,),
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
    last, clock = rows[-1], config.budget_clock
    dagger_rounds = len(rows) - 1 - sum(int(row.get("final", 0)) for row in rows)
    lines = [
        f"# DAgger recipe ({args.size} x {args.size}): {config.teacher} teacher, "
        f"{'default observation' if args.no_channels else 'channels on'}",
        "",
        f"- families {', '.join(config.families)}; robots {', '.join(map(str, config.robots))}; "
        f"observation keywords {config.observation or 'none (defaults)'}",
        f"- actor initialised from {config.init_from}" if config.init_from else "- a fresh actor",
        f"- {dagger_rounds} DAgger rounds after {config.episodes} teacher episodes; {result['samples']:,} robot-steps; "
        f"final teacher-action accuracy {100 * last['accuracy']:.1f} %",
        *(
            [
                f"- second teacher {config.second_teacher}"
                + (f" {config.second_options}" if config.second_options else "")
                + f": {result['second_samples']:,} robot-steps it labelled in "
                + (f"the first {config.second_steps} team steps of " if config.second_steps else "")
                + f"{config.second_driver}-driven episodes of a second process, weight {config.second_weight}; "
                + (
                    f"a final fit of {config.final_epochs} epochs on all the data (the last row)"
                    if config.final_epochs
                    else "no final fit"
                )
            ]
            if config.second_teacher
            else []
        ),
        f"- {result['minutes']:.1f} {clock}-clock min (budget {config.minutes} {clock} min), "
        f"{result['wall_minutes']:.1f} min of wall-clock (data, fitting and the per-round curve episodes)",
        "",
        f"| round | {clock} minutes | wall minutes | robot-steps | driver coverage % | accuracy % | "
        "curve complete % | curve x greedy |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        lines.append(
            f"| {int(row['round'])} | {row['minutes_with_curve']:.1f} | {row['wall_minutes_with_curve']:.1f} | "
            f"{int(row['samples']):,} | "
            f"{100 * row['driver_coverage']:.1f} | {100 * row['accuracy']:.1f} | "
            f"{100 * row.get('curve_complete', float('nan')):.0f} | {row.get('curve_over_greedy', float('nan')):.2f} |"
        )
    lines += ["", "![learning curve](learning_curve.png)", ""]
    (config.out / "recipe.md").write_text("\n".join(lines))
    record = {
        "args": vars(args),
        "budget_clock": config.budget_clock,
        "minutes": result["minutes"],
        "wall_minutes": result["wall_minutes"],
        "samples": result["samples"],
        "second_samples": result["second_samples"],
        "progress": rows,
    }
    (config.out / "recipe.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    print("\n".join(lines))
    return result


if __name__ == "__main__":
    main()
