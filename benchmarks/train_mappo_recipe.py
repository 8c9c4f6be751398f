"""MAPPO recipes on 16 x 16 generated maps with 10 % obstacles (random-16-16-10) and 2 robots.

Variants (``--variant``), each within ``--minutes`` of wall-clock time, everything counted
(teacher episodes, BC, DAgger, MAPPO and its periodic validations) but the final scoring of the
model and the references (as in ``train_recipe.py``):

* ``bc-mappo`` (default): behaviour cloning of the greedy teacher plus DAgger rounds
  (:func:`train.bc.train_bc`, the CNN MaskablePPO network of the default recipe), then MAPPO
  (:func:`train.mappo.train_mappo`) from the cloned actor for the rest of the budget: the
  critic first learns alone (``--critic-warmup`` iterations, the cloned actor frozen), then
  both networks with a low learning rate and entropy bonus.
* ``finetune``: MAPPO from the actor of a MAPPO model zip (``--init-from``, for example the
  DAgger recipe's model, with its observation settings), critic warm-up first as ``bc-mappo``.
* ``scratch``: MAPPO without any teacher, MLP actor (in an unscripted check on this machine
  about ten times cheaper per sample than the CNN, so it sees more experience in the budget), with
  ``--curriculum`` (default: 8 x 8, then 12 x 12, then 16 x 16 maps).

Hyper-parameters were chosen on validation seeds only (``2,000,000-2,000,999``, the seeds of
:data:`train.mappo.VALIDATION_SEED_OFFSET`); training maps come from the env copies' own seeded
streams. The held-out suites are never used here.

Usage::

    python benchmarks/train_mappo_recipe.py [--variant bc-mappo|scratch] [--minutes 30] [--out DIR]
    python benchmarks/train_mappo_recipe.py --variant finetune --init-from runs/dagger/model.zip [--robots 3]

Writes ``OUT/recipe.md``, ``OUT/recipe.json``, ``OUT/recipe.png`` and the MAPPO run's files
(``OUT/model.zip``, ``OUT/best_model.zip``, ``report.md``, ``learning_curve.png``,
``progress.csv``); ``bc-mappo`` also writes the cloned model under ``OUT/bc/``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import torch
from train_recipe import summary_figure

from train.mappo import MAPPOConfig, plot_progress, train_mappo
from train.ppo import parse_curriculum, score_table
from train.vec_env import MapSource


def clone_greedy(args: argparse.Namespace) -> tuple[object, float, list[str]]:
    """BC + DAgger of the greedy teacher: the MAPPO actor converted from it, minutes, report lines."""
    from train.bc import BCConfig, train_bc
    from train.mappo_policy import actor_from_sb3_state
    from train.ppo import PPOConfig

    ppo = PPOConfig(
        source=MapSource("generator", args.generator),
        n_robots=args.robots,
        out=args.out / "bc",
        mask=True,
        seed=args.seed,
        arch="cnn",
        env_kwargs=_env_kwargs(args),
        final_eval_episodes=1,  # a smoke figure only: MAPPO validates the cloned actor at step 0
        references=(),
        progress_bar=False,
    )
    config = BCConfig(
        ppo=ppo,
        teacher="greedy",
        episodes=args.episodes,
        dagger_rounds=args.dagger_rounds,
        dagger_episodes=args.dagger_episodes,
        epochs=args.epochs,
    )
    result = train_bc(config)
    model = result["model"]
    shape = tuple(int(s) for s in model.observation_space.shape)
    actor = actor_from_sb3_state(model.policy.state_dict(), "cnn", shape)  # type: ignore[arg-type]
    lines = [
        f"- BC of the greedy teacher + {args.dagger_rounds} DAgger rounds: {result['dataset']:,} robot-steps, "
        f"teacher-action accuracy {100 * result['history'][-1]['accuracy']:.1f} %, {result['seconds'] / 60:.1f} min",
    ]
    return actor, result["seconds"] / 60, lines


def _env_kwargs(args: argparse.Namespace) -> dict[str, object]:
    return {"max_cycles": args.max_cycles} if args.max_cycles else {}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variant", choices=VARIANTS, default="bc-mappo")
    parser.add_argument("--out", type=Path, default=Path("runs/mappo-recipe"))
    parser.add_argument("--minutes", type=float, default=30.0, help="total wall-clock budget (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timesteps", type=int, default=50_000_000, help="MAPPO cap (the budget stops it first)")
    parser.add_argument("--episodes", type=int, default=200, help="greedy teacher episodes (bc-mappo)")
    parser.add_argument("--dagger-rounds", type=int, default=2, help="(bc-mappo)")
    parser.add_argument("--dagger-episodes", type=int, default=100, help="(bc-mappo)")
    parser.add_argument("--epochs", type=int, default=10, help="BC epochs (bc-mappo)")
    parser.add_argument("--init-from", type=Path, default=None, help="the MAPPO zip to fine-tune (finetune)")
    parser.add_argument("--robots", type=int, default=2, help="robots per episode (default: %(default)s)")
    parser.add_argument("--lr", type=float, default=None, help="actor learning rate (default: per variant)")
    parser.add_argument("--ent-coef", type=float, default=None, help="entropy bonus (default: per variant)")
    parser.add_argument("--critic-warmup", type=int, default=None, help="critic-only iterations (default: per variant)")
    parser.add_argument(
        "--curriculum",
        default="random-8-8-10:250000,random-12-12-10:600000,random-16-16-10",
        help="map stages of the scratch variant ('none': 16 x 16 only)",
    )
    parser.add_argument("--eval-freq", type=int, default=None, help="timesteps between validations")
    parser.add_argument("--generator", default="random-16-16-10", help="training and validation maps")
    parser.add_argument("--eval-episodes", type=int, default=20, help="validation episodes per periodic evaluation")
    parser.add_argument("--final-episodes", type=int, default=50, help="validation episodes of the final scores")
    parser.add_argument("--references", default="expert,greedy,random", help="policies scored beside the model")
    parser.add_argument("--n-envs", type=int, default=16, help="env copies of MAPPO")
    parser.add_argument("--n-steps", type=int, default=128, help="MAPPO rollout length per copy")
    parser.add_argument("--max-cycles", type=int, default=None, help="episode step limit (env default)")
    parser.add_argument(
        "--replot", action="store_true", help="only redraw OUT/recipe.png and OUT/training_curve.png from OUT/"
    )
    args = parser.parse_args(argv)
    if (args.variant == "finetune") != (args.init_from is not None):
        parser.error("--init-from PATH goes with --variant finetune (and only with it)")
    return args


#: The recipe variants (``--variant``).
VARIANTS = ("bc-mappo", "scratch", "finetune")

#: Per variant: actor learning rate, entropy bonus, critic warm-up, actor, validation interval.
DEFAULTS: dict[str, dict[str, Any]] = {
    "bc-mappo": {"lr": 1e-4, "ent_coef": 0.001, "critic_warmup": 10, "arch": "cnn", "eval_freq": 50_000},
    "scratch": {"lr": 5e-4, "ent_coef": 0.01, "critic_warmup": 0, "arch": "mlp", "eval_freq": 300_000},
    "finetune": {"lr": 1e-4, "ent_coef": 0.001, "critic_warmup": 10, "arch": "cnn", "eval_freq": 50_000},
}


def _chosen(args: argparse.Namespace, name: str) -> Any:
    value = getattr(args, name)
    return DEFAULTS[args.variant][name] if value is None else value


def mappo_config(args: argparse.Namespace, elapsed: float) -> MAPPOConfig:
    """The MAPPO run of the variant, with the budget left after ``elapsed`` minutes."""
    env_kwargs = _env_kwargs(args)
    arch = str(DEFAULTS[args.variant]["arch"])
    if args.variant == "finetune":
        from train.mappo_policy import read_model

        meta, actor, _ = read_model(args.init_from)
        env_kwargs = {**env_kwargs, **meta["observation"]}  # the actor's own observation settings
        arch = actor.arch
    curriculum = None
    if args.variant == "scratch" and args.curriculum != "none":
        curriculum = parse_curriculum(args.curriculum)
    return MAPPOConfig(
        source=MapSource("generator", args.generator),
        n_robots=args.robots,
        timesteps=args.timesteps,
        out=args.out,
        seed=args.seed,
        arch=arch,
        curriculum=curriculum,
        learning_rate=float(_chosen(args, "lr")),
        ent_coef=float(_chosen(args, "ent_coef")),
        critic_warmup=int(_chosen(args, "critic_warmup")),
        eval_freq=int(_chosen(args, "eval_freq")),
        env_kwargs=env_kwargs,
        n_envs=args.n_envs,
        n_steps=args.n_steps,
        eval_episodes=args.eval_episodes,
        final_eval_episodes=args.final_episodes,
        references=tuple(name for name in args.references.split(",") if name),
        progress=True,
        max_minutes=max(0.1, args.minutes - elapsed),
        init_from=args.init_from,
    )


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    title = f"{args.generator}, {args.robots} robots, {args.final_episodes} validation seeds"
    if args.replot:
        record = json.loads((args.out / "recipe.json").read_text())
        summary_figure(record["scores"], args.out / "recipe.png", title)
        plot_progress(args.out / "progress.csv", args.out / "training_curve.png")
        return
    started = time.perf_counter()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    lines: list[str] = []
    init_actor, bc_minutes = None, 0.0
    if args.variant == "bc-mappo":
        init_actor, bc_minutes, lines = clone_greedy(args)
    elapsed = (time.perf_counter() - started) / 60
    config = mappo_config(args, elapsed)
    result = train_mappo(config, init_actor=init_actor)  # type: ignore[arg-type]
    write_outputs(args, config, result, lines, elapsed, bc_minutes, started, title)


def write_outputs(
    args: argparse.Namespace,
    config: MAPPOConfig,
    result: dict[str, Any],
    lines: list[str],
    elapsed: float,
    bc_minutes: float,
    started: float,
    title: str,
) -> None:
    """``OUT/recipe.md``, ``OUT/recipe.json`` and ``OUT/recipe.png`` of a finished run."""
    minutes = elapsed + result["minutes"]
    trainer = result["trainer"]
    lines = [
        *lines,
        f"- MAPPO ({config.arch} actor): {trainer.timesteps:,} robot-steps in {result['seconds'] / 60:.1f} min "
        f"of training ({result['fps']:,.0f} fps), lr {config.learning_rate:g}, entropy {config.ent_coef:g}, "
        f"critic warm-up {config.critic_warmup} iterations"
        + (f", curriculum {args.curriculum}" if config.curriculum else "")
        + (f", from `{args.init_from}`" if args.init_from else ""),
    ]
    scores = dict(result["final"])
    label = {
        "bc-mappo": "BC greedy + DAgger + MAPPO",
        "scratch": "MAPPO from scratch",
        "finetune": "MAPPO fine-tuning",
    }[args.variant]
    scores = {f"{label} ({config.arch})": scores.pop("trained"), **scores}
    history = result["history"]
    if args.variant != "scratch":
        lines.append(
            f"- the initial actor before MAPPO, on the first {config.eval_episodes} validation seeds: complete "
            f"{100 * history[0]['complete']:.0f} %, makespan {history[0]['makespan']:.1f}"
        )
    summary_figure(scores, args.out / "recipe.png", title)
    text = [
        f"# MAPPO recipe ({args.variant}): {title}",
        "",
        f"- wall-clock: {minutes:.1f} min of training in all (BC {bc_minutes:.1f} min), budget {args.minutes:g} min; "
        f"the final scoring took {(time.perf_counter() - started) / 60 - minutes:.1f} min more",
        *lines,
        "- best periodic validation checkpoint: `best_model.zip`; final weights: `model.zip` (scored below)",
        "",
        *score_table(scores),
        "",
        "![recipe](recipe.png)",
        "",
        "![learning curve](learning_curve.png)",
        "",
        "![training curve](training_curve.png)",
        "",
    ]
    (args.out / "recipe.md").write_text("\n".join(text))
    record = {"minutes": minutes, "bc_minutes": bc_minutes, "scores": scores, "history": history, "args": vars(args)}
    (args.out / "recipe.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    print("\n".join(text))


if __name__ == "__main__":
    main()
