"""``coverage-envs train ppo``, ``train bc``, ``train mappo`` and ``train rllib``.

Heavy imports (torch, SB3) happen inside the run functions, so ``coverage-envs --help`` stays
fast and works without the ``train`` extra.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from coverage_envs.cli import non_negative_int, positive_float, positive_int, unit_interval


def _add_common(parser: argparse.ArgumentParser) -> None:
    _add_run_flags(parser)
    parser.add_argument("--mask", action="store_true", help="MaskablePPO: mask moves into obstacles/walls")
    parser.add_argument("--batch-size", type=positive_int, default=512, help="PPO minibatch size")
    parser.add_argument(
        "--checkpoint-freq", type=non_negative_int, default=100_000, help="checkpoint every N timesteps (0: none)"
    )


def _add_run_flags(parser: argparse.ArgumentParser) -> None:
    """Flags of the SB3 and MAPPO trainers: the shared ones plus vector env, network and rollout."""
    add_shared_options(parser)
    parser.add_argument(
        "--n-envs", type=positive_int, default=8, help="env copies stepped together (default: %(default)s)"
    )
    parser.add_argument("--arch", choices=("cnn", "mlp"), default="cnn", help="network (default: %(default)s)")
    parser.add_argument(
        "--curriculum",
        help="map sources used in turn, e.g. random-8-8-10:100000,random-12-12-10:250000,random-16-16-10 "
        "(gen:SPEC or map:NAME items; each but the last ends with the timestep at which the next starts)",
    )
    parser.add_argument("--eval-freq", type=non_negative_int, default=50_000, help="timesteps between evaluations")
    parser.add_argument("--threads", type=non_negative_int, default=1, help="torch threads (default: %(default)s)")
    parser.add_argument("--n-steps", type=positive_int, default=128, help="PPO rollout length per sub-env")


def add_shared_options(parser: argparse.ArgumentParser) -> None:
    """The flags of every ``train`` command (``train rllib`` too): map source, robots, output, seed,
    env options, held-out evaluation, references and the PPO terms all of them have."""
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--map", help="train on one map: a bundled name or a map file")
    where.add_argument("--generator", help="a new map per episode, e.g. random-16-16-10")
    parser.add_argument("--robots", type=positive_int, default=2, help="robots per episode (default: %(default)s)")
    parser.add_argument("--out", type=Path, required=True, help="output directory (model, report.md, curve)")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="seed (default: %(default)s)")
    parser.add_argument("--starts", default="spread", choices=("spread", "random"), help="start positions")
    parser.add_argument("--max-cycles", type=positive_int, default=None, help="episode step limit (env default)")
    parser.add_argument(
        "--reward",
        action="append",
        default=[],
        metavar="NAME=W",
        help="reward weight, e.g. time_reward=-0.1 (repeatable; names as in EnvConfig)",
    )
    parser.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="another env keyword, e.g. view_radius=4 or global_context=false (repeatable; JSON values; "
        "observation keywords are stored with the model)",
    )
    parser.add_argument("--eval-episodes", type=positive_int, default=20, help="held-out episodes per evaluation")
    parser.add_argument("--final-episodes", type=positive_int, default=50, help="held-out episodes of the final report")
    parser.add_argument(
        "--references",
        default="expert,greedy,random",
        help="policies scored beside the model on the held-out seeds (default: %(default)s)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--lr", type=positive_float, default=3e-4, help="PPO learning rate (default: %(default)s)")
    parser.add_argument("--ent-coef", type=float, default=0.01, help="PPO entropy bonus (default: %(default)s)")
    parser.add_argument("--n-epochs", type=positive_int, default=4, help="PPO epochs per rollout")
    parser.add_argument("--gamma", type=unit_interval, default=0.99, help="discount (default: %(default)s)")
    parser.add_argument(
        "--max-minutes", type=positive_float, default=None, help="stop training after this wall-clock time"
    )


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``train ppo``, ``train bc``, ``train mappo`` and ``train rllib``."""
    train = subparsers.add_parser("train", help="train PPO / behaviour-cloning policies (needs the train extra)")
    commands = train.add_subparsers(dest="train_command", metavar="ALGORITHM", required=True)
    ppo = commands.add_parser("ppo", help="PPO / MaskablePPO with shared parameters over robots")
    _add_common(ppo)
    ppo.add_argument("--timesteps", type=positive_int, required=True, help="total robot-steps")
    ppo.add_argument("--init", type=Path, default=None, help="start from the weights of this model zip")
    ppo.set_defaults(func=run_ppo)

    bc = commands.add_parser("bc", help="behaviour cloning of the expert (or greedy), then optional PPO")
    _add_common(bc)
    bc.add_argument("--teacher", choices=("expert", "greedy"), default="expert", help="(default: %(default)s)")
    bc.add_argument("--episodes", type=positive_int, default=200, help="teacher episodes (default: %(default)s)")
    bc.add_argument("--epochs", type=positive_int, default=10, help="passes over the dataset (default: %(default)s)")
    bc.add_argument("--bc-lr", type=positive_float, default=1e-3, help="BC learning rate (default: %(default)s)")
    bc.add_argument("--bc-batch-size", type=positive_int, default=256, help="BC minibatch (default: %(default)s)")
    bc.add_argument("--dagger-rounds", type=non_negative_int, default=0, help="DAgger rounds (greedy teacher only)")
    bc.add_argument("--dagger-episodes", type=positive_int, default=100, help="episodes per DAgger round")
    bc.add_argument(
        "--finetune-timesteps", type=non_negative_int, default=0, help="PPO fine-tuning timesteps (0: none)"
    )
    bc.add_argument("--finetune-lr", type=positive_float, default=1e-4, help="fine-tuning learning rate")
    bc.add_argument("--finetune-ent-coef", type=float, default=0.001, help="fine-tuning entropy bonus")
    bc.set_defaults(func=run_bc)

    mappo = commands.add_parser(
        "mappo", help="MAPPO: one shared masked actor, a centralised critic on the env state (Yu et al. 2022)"
    )
    _add_run_flags(mappo)
    mappo.add_argument("--timesteps", type=positive_int, required=True, help="total robot-steps")
    mappo.add_argument(
        "--init-from", type=Path, default=None, help="start the actor from a BC / PPO / MAPPO model zip (fine-tuning)"
    )
    mappo.add_argument("--critic-lr", type=positive_float, default=5e-4, help="critic learning rate")
    mappo.add_argument("--n-minibatches", type=positive_int, default=2, help="minibatches per epoch")
    mappo.add_argument("--gae-lambda", type=unit_interval, default=0.95, help="GAE lambda (default: %(default)s)")
    mappo.add_argument("--clip-range", type=positive_float, default=0.2, help="PPO clip (default: %(default)s)")
    mappo.add_argument(
        "--critic-warmup", type=non_negative_int, default=0, help="first iterations train only the critic"
    )
    mappo.add_argument(
        "--individual-reward", action="store_true", help="each robot's own reward instead of the team reward"
    )
    mappo.set_defaults(func=run_mappo, n_envs=16, lr=5e-4, n_epochs=4, eval_freq=100_000)

    from train.rllib.cli import add_rllib_parser

    add_rllib_parser(commands)


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"starts": args.starts}
    if args.max_cycles is not None:
        kwargs["max_cycles"] = args.max_cycles
    for item in args.reward:
        name, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--reward {item!r}: use NAME=WEIGHT, e.g. time_reward=-0.1")
        try:
            kwargs[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--reward {item!r}: {value!r} is not a number") from None
    for item in args.env:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--env {item!r}: use NAME=VALUE, e.g. view_radius=4")
        try:
            kwargs[name.strip()] = json.loads(value)
        except json.JSONDecodeError:
            kwargs[name.strip()] = {"true": True, "false": False}.get(value.strip().lower(), value.strip())
    from coverage_envs.env_config import EnvConfig

    try:
        EnvConfig.from_kwargs(**kwargs)  # names an unknown keyword or a bad value before any work
    except TypeError as error:
        raise ValueError(f"--env / --reward: {error}") from None
    return kwargs


def _run_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options every trainer's config shares, from the flags of :func:`_add_run_flags`."""
    from train.ppo import parse_curriculum
    from train.vec_env import MapSource

    return {
        "source": MapSource("map", args.map) if args.map else MapSource("generator", args.generator),
        "n_robots": args.robots,
        "out": args.out,
        "seed": args.seed,
        "n_envs": args.n_envs,
        "arch": args.arch,
        "curriculum": parse_curriculum(args.curriculum) if args.curriculum else None,
        "env_kwargs": _env_kwargs(args),
        "n_steps": args.n_steps,
        "n_epochs": args.n_epochs,
        "learning_rate": args.lr,
        "ent_coef": args.ent_coef,
        "gamma": args.gamma,
        "eval_freq": args.eval_freq,
        "eval_episodes": args.eval_episodes,
        "final_eval_episodes": args.final_episodes,
        "threads": args.threads,
        "max_minutes": args.max_minutes,
        "references": tuple(r.strip() for r in args.references.split(",") if r.strip()),
    }


def _ppo_config(args: argparse.Namespace, timesteps: int) -> Any:
    from train.ppo import PPOConfig

    return PPOConfig(
        **_run_options(args),
        timesteps=timesteps,
        mask=args.mask,
        batch_size=args.batch_size,
        checkpoint_freq=args.checkpoint_freq,
        init_weights=getattr(args, "init", None),
        progress_bar=not args.quiet,
    )


def _print_scores(scores: dict[str, dict[str, float]]) -> None:
    print(f"{'policy':<16} {'coverage %':>10} {'complete %':>10} {'makespan':>9}")
    for name, s in scores.items():
        print(f"{name:<16} {100 * s['coverage']:10.1f} {100 * s['complete']:10.0f} {s['makespan']:9.1f}")


def run_ppo(args: argparse.Namespace) -> int:
    """``coverage-envs train ppo``."""
    from train.ppo import train_ppo

    result = train_ppo(_ppo_config(args, args.timesteps))
    _print_scores(result["final"])
    print(f"{result['fps']:,.0f} fps; model {args.out / 'model.zip'}; report {result['report']}")
    return 0


def run_bc(args: argparse.Namespace) -> int:
    """``coverage-envs train bc``."""
    from train.bc import BCConfig, train_bc

    config = BCConfig(
        ppo=_ppo_config(args, args.finetune_timesteps),
        teacher=args.teacher,
        episodes=args.episodes,
        dagger_rounds=args.dagger_rounds,
        dagger_episodes=args.dagger_episodes,
        epochs=args.epochs,
        batch_size=args.bc_batch_size,
        learning_rate=args.bc_lr,
        finetune_timesteps=args.finetune_timesteps,
        finetune={"learning_rate": args.finetune_lr, "ent_coef": args.finetune_ent_coef},
    )
    result = train_bc(config)
    print("behaviour cloning:")
    _print_scores(result["final"])
    print(f"model {args.out / 'model.zip'}; report {result['report']}")
    if "finetune" in result:
        print("after PPO fine-tuning:")
        _print_scores(result["finetune"]["final"])
        print(f"model {args.out / 'finetune' / 'model.zip'}; report {result['finetune']['report']}")
    return 0


def run_mappo(args: argparse.Namespace) -> int:
    """``coverage-envs train mappo``."""
    from train.mappo import MAPPOConfig, train_mappo

    config = MAPPOConfig(
        **_run_options(args),
        timesteps=args.timesteps,
        team_reward=not args.individual_reward,
        n_minibatches=args.n_minibatches,
        critic_lr=args.critic_lr,
        gae_lambda=args.gae_lambda,
        clip_range=args.clip_range,
        critic_warmup=args.critic_warmup,
        init_from=args.init_from,
        progress=not args.quiet,
    )
    result = train_mappo(config)
    _print_scores(result["final"])
    print(f"{result['fps']:,.0f} fps; model {args.out / 'model.zip'}; report {result['report']}")
    return 0
