"""The default training recipe on 16 x 16 generated maps with 10 % obstacles and 2 robots.

Recipe (about 20 minutes on this 2-core machine, all of it counted):

1. Behaviour cloning of a teacher (``--teacher``, default greedy) on teacher episodes, plus
   DAgger rounds (the student drives, the teacher labels) on the MaskablePPO network.
2. MaskablePPO fine-tuning from those weights, stopped by ``--minutes`` of total wall-clock time.

Then the BC model, the fine-tuned model, the expert, greedy and random are scored by the env on
the same 50 held-out seeds (``EVAL_SEED_OFFSET ...``). ``--ablation scratch`` trains MaskablePPO
from scratch for the same time budget instead (what BC brings); ``--ablation nomask`` uses plain
PPO (what masking brings).

Usage::

    .venv/bin/python benchmarks/train_recipe.py [--out docs/training/recipe] [--minutes 20]

Writes ``OUT/recipe.md``, ``OUT/recipe.json``, ``OUT/recipe.png`` and the models and reports of
each stage under ``OUT/`` (``bc/``, ``bc/finetune/``).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from train.bc import BCConfig, Dataset, collect, fit
from train.ppo import (
    PPOConfig,
    final_evaluation,
    make_model,
    make_venv,
    score_table,
    train_ppo,
    write_report,
)
from train.sb3_policy import SB3Policy
from train.vec_env import MapSource

SOURCE = MapSource("generator", "random-16-16-10")


def recipe_config(out: Path, arch: str, mask: bool, seed: int) -> PPOConfig:
    """The PPO options of the recipe (fine-tuning values: small learning rate and entropy)."""
    return PPOConfig(
        source=SOURCE,
        n_robots=2,
        out=out,
        mask=mask,
        seed=seed,
        n_envs=8,
        arch=arch,
        learning_rate=1e-4,
        ent_coef=0.001,
        eval_freq=100_000,
        eval_episodes=20,
        final_eval_episodes=50,
        progress_bar=False,
    )


def run_bc(args: argparse.Namespace, config: PPOConfig, started: float) -> tuple[Any, list[str]]:
    """Stage 1: BC + DAgger; returns the model and report lines."""
    bc = BCConfig(
        ppo=config,
        teacher=args.teacher,
        episodes=args.episodes,
        dagger_rounds=args.dagger_rounds,
        dagger_episodes=args.dagger_episodes,
        epochs=args.epochs,
    )
    model = make_model(config, make_venv(config))
    seeds = list(range(100_000, 100_000 + bc.episodes))
    data = collect(bc.teacher, SOURCE, 2, seeds, config.env_kwargs)
    print(f"[{(time.perf_counter() - started) / 60:.1f} min] dataset {len(data):,} robot-steps", flush=True)
    history = fit(model, data, epochs=bc.epochs, seed=config.seed)
    next_seed = seeds[-1] + 1
    for round_index in range(bc.dagger_rounds):
        student = SB3Policy(model, deterministic=False)
        round_seeds = list(range(next_seed, next_seed + bc.dagger_episodes))
        next_seed += bc.dagger_episodes
        extra = collect(bc.teacher, SOURCE, 2, round_seeds, config.env_kwargs, student=student)
        data = Dataset.concatenate([data, extra])
        history += fit(model, data, epochs=max(1, bc.epochs // 2), seed=config.seed + round_index + 1)
        print(
            f"[{(time.perf_counter() - started) / 60:.1f} min] DAgger {round_index + 1}: student coverage "
            f"{100 * extra.coverage:.1f} %, dataset {len(data):,}, accuracy {100 * history[-1]['accuracy']:.1f} %",
            flush=True,
        )
    lines = [
        f"- BC of the {bc.teacher} teacher: {bc.episodes} episodes + {bc.dagger_rounds} DAgger rounds of "
        f"{bc.dagger_episodes}, {len(data):,} robot-steps, final accuracy {100 * history[-1]['accuracy']:.1f} %"
    ]
    return model, lines


def summary_figure(scores: dict[str, dict[str, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(scores)
    fig, (ax_cov, ax_time) = plt.subplots(1, 2, figsize=(10, 3.6))
    ax_cov.bar(names, [100 * scores[n]["coverage"] for n in names], color="tab:blue")
    ax_cov.axhline(95, color="grey", linestyle="--", linewidth=1)
    ax_cov.set_ylim(0, 102)
    ax_cov.set_ylabel("coverage within the time limit (%)")
    ax_time.bar(names, [scores[n]["makespan"] for n in names], color="tab:orange")
    ax_time.set_ylabel("makespan (mean over 50 seeds)")
    for ax in (ax_cov, ax_time):
        ax.tick_params(axis="x", rotation=20)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("random-16-16-10, 2 robots, 50 held-out seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("docs/training/recipe"))
    parser.add_argument("--minutes", type=float, default=20.0, help="total training budget")
    parser.add_argument("--teacher", default="greedy", choices=("greedy", "expert"))
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--dagger-rounds", type=int, default=2)
    parser.add_argument("--dagger-episodes", type=int, default=100)
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--arch", default="mlp", choices=("cnn", "mlp"))
    parser.add_argument("--timesteps", type=int, default=5_000_000, help="PPO cap (the time budget usually stops it)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ablation", choices=("none", "scratch", "nomask"), default="none")
    args = parser.parse_args()
    torch.set_num_threads(1)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    config = recipe_config(out / "bc", args.arch, mask=args.ablation != "nomask", seed=args.seed)
    scores: dict[str, dict[str, float]] = {}
    lines: list[str] = []
    bc_seconds = 0.0
    if args.ablation == "scratch":
        config = replace(config, out=out / "scratch", learning_rate=3e-4, ent_coef=0.01)
        result = train_ppo(replace(config, timesteps=args.timesteps, max_minutes=args.minutes))
        label = f"ppo-scratch ({args.arch})"
    else:
        model, lines = run_bc(args, config, started)
        bc_seconds = time.perf_counter() - started
        model.save(config.out / "model.zip")
        bc_final = final_evaluation(model, replace(config, references=()), name="bc")
        scores["bc"] = bc_final["scores"]["bc"]
        bc_only = replace(config, timesteps=0)
        write_report(bc_only, [], bc_final, seconds=bc_seconds, fps=float("nan"), kind="bc", extra=lines)
        remaining = args.minutes - bc_seconds / 60
        finetune = replace(config, out=out / "bc" / "finetune", timesteps=args.timesteps, max_minutes=remaining)
        result = train_ppo(finetune, init_model=model)
        label = "bc+ppo"
    # Training time: BC (data, fitting, DAgger) and PPO learning (its periodic evaluations
    # included); the final 50-seed evaluations of every policy are not training.
    total_minutes = (bc_seconds + result["seconds"]) / 60
    final = result["final"]
    ordered = {label: final.pop("trained"), **scores, **final}
    summary_figure(ordered, out / "recipe.png")
    table = score_table(ordered)
    text = [
        f"# Recipe ({args.ablation}): random-16-16-10, 2 robots, {args.arch}",
        "",
        f"- training wall-clock (BC data, BC, DAgger and PPO with its periodic evaluations): "
        f"{total_minutes:.1f} min; PPO {result['fps']:,.0f} robot-steps/s, "
        f"{int(result['model'].num_timesteps):,} PPO timesteps",
        *lines,
        "",
        *table,
        "",
        "![recipe](recipe.png)",
        "",
    ]
    (out / "recipe.md").write_text("\n".join(text))
    record = {"minutes": total_minutes, "fps": result["fps"], "scores": ordered, "args": vars(args)}
    (out / "recipe.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    print("\n".join(text))


if __name__ == "__main__":
    main()
