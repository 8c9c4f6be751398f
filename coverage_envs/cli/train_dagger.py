"""``coverage-envs train dagger``: behaviour cloning + DAgger of a named teacher on the MAPPO actor
(:func:`train.dagger.train_dagger`), over the suites' map families and 2-4 robots, within a budget
on the CPU or the wall clock.

The defaults rebuild the shipped ``learned`` model (``--size 16``) or ``learned-32``
(``--size 32``): :data:`train.dagger_recipe.SIZES`. Writes ``OUT/model.zip`` (a MAPPO zip that
carries its observation settings: ``mappo:OUT/model.zip`` is a policy of ``coverage-envs
evaluate``, and ``--init-from`` of ``train mappo``), ``OUT/progress.csv``,
``OUT/learning_curve.png``, ``OUT/recipe.md`` and ``OUT/recipe.json``. Heavy imports (torch)
happen when the command runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from coverage_envs.cli.args import non_negative_float, non_negative_int, positive_float, positive_int, positive_int_list

#: The teachers that label any state (``train.teachers.DAGGER_TEACHERS``; a test checks the match),
#: and who may drive a second teacher's episodes (``train.background_episodes.DRIVERS``): listed
#: here so that ``coverage-envs --help`` needs no torch.
DAGGER_TEACHERS = (
    "greedy",
    "greedy-team",
    "greedy-sweep",
    "greedy-corridor",
    "greedy-rollout",
    "greedy-rollout-start",
    "replan",
)
DRIVERS = ("teacher", "student", "alternate")


def add_dagger_parser(commands: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``train dagger`` to the ``train`` sub-commands."""
    parser = commands.add_parser(
        "dagger",
        help="BC + DAgger of a named teacher on the MAPPO actor; the defaults rebuild the shipped `learned` model",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_dagger_arguments(parser)
    parser.set_defaults(func=run_dagger)


def add_dagger_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of ``train dagger`` (the size-dependent defaults are filled in by :func:`resolve`)."""
    parser.add_argument("--out", type=Path, required=True, help="output directory (model.zip, recipe.md, ...)")
    parser.add_argument(
        "--overwrite", action="store_true", help="replace the model and record of an earlier run in --out"
    )
    parser.add_argument(
        "--size", type=int, choices=(16, 32), default=16, help="map side: 16 (learned), 32 (learned-32)"
    )
    parser.add_argument("--minutes", type=positive_float, help="training budget (default: 30; --size 32: 50)")
    parser.add_argument(
        "--budget-clock",
        choices=("cpu", "wall"),
        help="count --minutes on this process's CPU time or on the wall clock (default: cpu)",
    )
    parser.add_argument(
        "--teacher",
        choices=DAGGER_TEACHERS,
        help="the DAgger teacher (default: greedy-corridor; --size 32: greedy-sweep)",
    )
    parser.add_argument(
        "--families",
        help="comma-separated generator specs the episodes cycle through; a spec given twice gets twice the episodes "
        "(default: the four 16 x 16 suite families; --size 32: the 32 x 32 ones, the mazes twice)",
    )
    parser.add_argument("--no-channels", action="store_true", help="the default observation (ablation)")
    parser.add_argument(
        "--work-relative",
        action=argparse.BooleanOptionalAction,
        help="add the work_relative channel (the distance to work relative to the robot's own cell; default: on)",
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
    parser.add_argument(
        "--sensing-radius",
        type=positive_int_list,
        metavar="R[,R...]",
        help="train on maps the robots sense as they go (docs/online.md), the episodes cycling through these "
        "radii with a shared known map; the model plays sensed maps at any radius (default: known maps)",
    )
    parser.add_argument("--episodes", type=positive_int, help="teacher-driven episodes (default: 240; --size 32: 84)")
    parser.add_argument(
        "--rounds",
        "--dagger-rounds",
        dest="dagger_rounds",
        metavar="N",
        type=non_negative_int,
        help="DAgger rounds at most, the budget may stop them first (default: 8; --size 32: 5)",
    )
    parser.add_argument("--dagger-episodes", type=positive_int, help="episodes per round (default: 64; --size 32: 28)")
    parser.add_argument("--epochs", type=positive_int, help="on the teacher's data (default: 4; --size 32: 6)")
    parser.add_argument("--dagger-epochs", type=positive_int, help="after each round (default: 2)")
    parser.add_argument("--init-from", help="a MAPPO model zip to start from, or 'none' (default: none, a fresh actor)")
    parser.add_argument(
        "--max-samples", type=positive_int, default=400_000, help="robot-steps kept at most (default: %(default)s)"
    )
    parser.add_argument("--arch", choices=("cnn", "mlp"), default="cnn", help="actor (default: %(default)s)")
    parser.add_argument("--keep-rounds", action="store_true", help="also save OUT/round-K.zip after each round")
    parser.add_argument(
        "--max-replans", type=positive_int, default=20, help="replan teacher: plans per episode at most"
    )
    parser.add_argument("--seed", type=non_negative_int, default=0, help="seed (default: %(default)s)")
    parser.add_argument(
        "--second-teacher",
        choices=(*DAGGER_TEACHERS, "expert"),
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
        help="the second teacher labels only the first N team steps of each of its episodes (default: whole episodes)",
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
    parser.add_argument(
        "--smoke", action="store_true", help="tiny settings on 8 x 8 / 12 x 12 maps (tests: about a minute)"
    )


def resolve(args: argparse.Namespace) -> argparse.Namespace:
    """Check the flags that go together and fill in the size's defaults (``ValueError`` naming
    the flag on bad input)."""
    from train.dagger_recipe import SIZES

    if args.second_teacher is None and (args.second_steps is not None or args.second_min_gain is not None):
        raise ValueError("--second-steps / --second-min-gain need --second-teacher")
    if args.second_min_gain is not None and args.second_teacher != "greedy-rollout":
        raise ValueError("--second-min-gain is an option of --second-teacher greedy-rollout")
    for name, value in SIZES[args.size]["defaults"].items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    if isinstance(args.init_from, Path):
        args.init_from = str(args.init_from)
    if args.init_from is not None and args.init_from.lower() == "none":
        args.init_from = None
    if args.init_from is not None and not Path(args.init_from).is_file():
        raise ValueError(f"--init-from: no model file {args.init_from!r}")
    return args


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The resolved flags of ``coverage-envs train dagger ARGV``."""
    from coverage_envs.cli import build_parser

    return resolve(build_parser().parse_args(["train", "dagger", *argv]))


def recipe_config(args: argparse.Namespace) -> Any:
    """The :class:`train.dagger.DaggerConfig` the resolved flags describe."""
    from train.dagger import DaggerConfig
    from train.dagger_recipe import SIZES, observation_keywords

    teachers = [args.teacher] + ([args.second_teacher] if args.second_teacher else [])
    options: dict[str, Any] = {
        "out": args.out,
        "families": tuple(args.families.split(",")) if args.families else SIZES[args.size]["families"],
        "robot_counts": SIZES[args.size]["robots"],
        "teacher": args.teacher,
        "observation": observation_keywords(
            teachers,
            channels=not args.no_channels,
            work_relative=bool(args.work_relative),
            teammates_ahead=args.teammates_ahead,
            view_radius=args.view_radius,
        ),
        "episodes": args.episodes,
        "dagger_rounds": args.dagger_rounds,
        "dagger_episodes": args.dagger_episodes,
        "n_epochs": args.epochs,
        "dagger_n_epochs": args.dagger_epochs,
        "arch": args.arch,
        "seed": args.seed,
        "max_minutes": args.minutes,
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
        "final_n_epochs": args.final_epochs,
        "sensing_radii": tuple(args.sensing_radius or ()),
    }
    if args.smoke:
        options.update(
            families=("random-8-8-10", "rooms-12-12-4"),
            robot_counts=(2, 3) if args.size == 16 else (4,),
            episodes=6,
            dagger_rounds=1,
            dagger_episodes=2,
            n_epochs=1,
            dagger_n_epochs=1,
            env_kwargs={"max_cycles": 60},
        )
    return DaggerConfig(**options)


def _record_arguments(args: argparse.Namespace) -> dict[str, Any]:
    """The flags as ``recipe.json`` records them (by option name; the parser's own entries left out)."""
    return {name: value for name, value in vars(args).items() if name not in ("func", "command", "train_command")}


def train_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Train as the parsed flags say, write the record, print its table; the
    :func:`train.dagger.train_dagger` result."""
    import torch

    from train.dagger import train_dagger
    from train.dagger_recipe import write_record

    resolve(args)
    config = recipe_config(args)
    torch.set_num_threads(1)  # the recipe's budget is one core's work
    with _open_out(args, config):
        result = train_dagger(config)
        print(write_record(config, result, _record_arguments(args), args.size, not args.no_channels))
    return result


def _open_out(args: argparse.Namespace, config: Any) -> Any:
    """``--out`` locked for the run (see :mod:`coverage_envs.results_folder`): an earlier run's
    model and record are replaced only with ``--overwrite``; ``manifest.json`` records the map
    families, the model the run starts from, the observation and env settings and every flag."""
    from coverage_envs.cli.train_options import TRAIN_RESULTS
    from coverage_envs.results_folder import make_manifest, open_for_run

    manifest = make_manifest(
        "train dagger",
        maps={f"gen:{family}": f"gen:{family}" for family in config.families},
        models={} if config.init_from is None else {str(config.init_from): config.init_from},
        env={
            **config.observation,
            **config.env_kwargs,
            "robots": list(config.robot_counts),
            **({"sensing_radii": list(config.sensing_radii)} if config.sensing_radii else {}),
        },
        run=_record_arguments(args),
        command_line=getattr(args, "command_line", None),
    )
    results = (*TRAIN_RESULTS, "recipe.md", "recipe.json")
    return open_for_run(args.out, manifest=manifest, results=results, overwrite=args.overwrite)


def run_dagger(args: argparse.Namespace) -> int:
    """``coverage-envs train dagger``."""
    result = train_from_args(args)
    print(f"model {result['model']}; record {args.out / 'recipe.md'}")
    return 0


def main(argv: list[str]) -> dict[str, Any]:
    """Run ``coverage-envs train dagger ARGV`` and return :func:`train.dagger.train_dagger`'s result."""
    from coverage_envs.cli import build_parser

    return train_from_args(build_parser().parse_args(["train", "dagger", *argv]))
