"""``coverage-envs evaluate`` and ``coverage-envs replay``."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any

from coverage_envs.cli import non_negative_int, positive_float

#: ``--trust-models`` sets this for the loaders (``train.model_files``) and the worker processes.
TRUST_ENV = "COVERAGE_ENVS_TRUST_MODELS"
TRUST_HELP = "unpickle model files the SB3 way (runs code from them): only for models you trust"


def _trust_models(args: argparse.Namespace) -> None:
    if getattr(args, "trust_models", False):  # a Namespace built by hand may not have it
        os.environ[TRUST_ENV] = "1"


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    evaluate = subparsers.add_parser(
        "evaluate",
        help="score policies by full env episodes; writes episodes.csv, summary.md, summary.png",
    )
    evaluate.add_argument(
        "--policies",
        default="expert,greedy,random",
        help="comma list: expert, astar-darp-uf-stc, darp-stc, greedy, random, "
        "boustrophedon, ppo:DIR/model.zip, ... (default: %(default)s)",
    )
    evaluate.add_argument(
        "--maps", required=True, help="comma list of bundled names, map files or gen:SPEC generators"
    )
    evaluate.add_argument("--robots", default="4", help="comma list of robot counts (default: %(default)s)")
    evaluate.add_argument("--seeds", default="0-4", help="e.g. 0-9 or 0,3,7 (default: %(default)s)")
    evaluate.add_argument("--workers", type=int, default=1, help="processes (default: %(default)s)")
    evaluate.add_argument("--max-cycles", type=int, default=None, help="episode step limit (env default)")
    evaluate.add_argument("--out", required=True, type=Path, help="output directory")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.add_argument("--trust-models", action="store_true", help=TRUST_HELP)
    evaluate.set_defaults(func=run_evaluate)

    replay = subparsers.add_parser("replay", help="animate one episode of a policy as a GIF")
    replay.add_argument("--policy", default="expert", help="a policy name (default: %(default)s)")
    replay.add_argument("--map", required=True, help="bundled name, map file or gen:SPEC")
    replay.add_argument("--robots", type=int, default=4, help="number of robots (default: %(default)s)")
    replay.add_argument("--seed", type=non_negative_int, default=0, help="episode seed (default: %(default)s)")
    replay.add_argument(
        "--max-frames",
        type=int,
        default=300,
        help="keep at most this many frames, evenly spaced (default: %(default)s)",
    )
    replay.add_argument("--fps", type=positive_float, default=20.0, help="frames per second (default: %(default)s)")
    replay.add_argument("--out", required=True, type=Path, help="output .gif path")
    replay.add_argument("--trust-models", action="store_true", help=TRUST_HELP)
    replay.set_defaults(func=run_replay)


def _split(text: str) -> list[str]:
    items = [item.strip() for item in text.split(",") if item.strip()]
    if not items:
        raise ValueError(f"empty list {text!r}")
    return items


def _progress_bar(quiet: bool) -> tuple[Any, Any]:
    if quiet:
        return None, None
    try:
        from tqdm import tqdm
    except ImportError:

        def report(done: int, total: int) -> None:
            print(f"\r{done}/{total} episodes", end="" if done < total else "\n", file=sys.stderr)

        return report, None
    # Created at the first finished episode, so a bad-input error is not preceded by an empty bar.
    bars: list[Any] = []

    def update(done: int, total: int) -> None:
        if not bars:
            bars.append(tqdm(unit="episode", desc="evaluate", total=total))
        bar = bars[0]
        bar.total = total
        bar.update(done - bar.n)

    class _Closer:
        def close(self) -> None:
            for bar in bars:
                bar.close()

    return update, _Closer()


def run_evaluate(args: argparse.Namespace) -> int:
    from baselines.evaluation import evaluate, parse_seeds, summarize
    from baselines.report import summary_markdown, write_episodes_csv, write_summary_png

    _trust_models(args)
    policies = _split(args.policies)
    maps = _split(args.maps)
    try:
        robots = [int(n) for n in _split(args.robots)]
    except ValueError:
        raise ValueError(f"--robots must be a comma list of integers, got {args.robots!r}") from None
    seeds = parse_seeds(args.seeds)
    env_kwargs = {} if args.max_cycles is None else {"max_cycles": args.max_cycles}
    args.out.mkdir(parents=True, exist_ok=True)
    progress, bar = _progress_bar(args.quiet)
    try:
        rows = evaluate(policies, maps, robots, seeds, env_kwargs, workers=args.workers, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    summary = summarize(rows)
    csv_path = write_episodes_csv(rows, args.out / "episodes.csv")
    md_path = args.out / "summary.md"
    md_path.write_text(
        f"# Evaluation: {', '.join(policies)} on {', '.join(maps)}; robots {args.robots}; "
        f"seeds {args.seeds}\n\n" + summary_markdown(summary)
    )
    png_path = write_summary_png(summary, args.out / "summary.png")
    print(summary_markdown(summary))
    print(f"wrote {csv_path}, {md_path}, {png_path}")
    return 0


def run_replay(args: argparse.Namespace) -> int:
    import numpy as np
    from PIL import Image

    from baselines.evaluation import _map_kwargs
    from baselines.registry import make_policy
    from coverage_envs.grid_coverage_v0 import parallel_env

    _trust_models(args)
    if args.max_frames < 2:
        raise ValueError("--max-frames must be at least 2")
    if not (isinstance(args.fps, (int, float)) and math.isfinite(args.fps) and args.fps > 0):
        raise ValueError(f"--fps must be a positive number, got {args.fps}")
    _, map_kwargs = _map_kwargs(args.map)
    env = parallel_env(**map_kwargs, n_robots=args.robots, starts="spread", render_mode="rgb_array")
    policy = make_policy(args.policy)
    observations, infos = env.reset(seed=args.seed)
    policy.reset(env, seed=args.seed)
    frames: list[np.ndarray] = [np.asarray(env.render())]
    every, step = 1, 0
    while env.agents:
        observations, _, _, _, infos = env.step(policy.act(observations, infos))
        step += 1
        if step % every == 0 or not env.agents:
            frames.append(np.asarray(env.render()))
        if len(frames) > args.max_frames:  # thin out: keep every other frame, sample half as often
            frames = frames[::2]
            every *= 2
    env.close()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(frame) for frame in frames]
    duration = max(20, int(1000 / args.fps))
    images[0].save(args.out, save_all=True, append_images=images[1:], duration=duration, loop=0)
    metrics = next(info["metrics"] for info in infos.values() if "metrics" in info)
    print(
        f"wrote {args.out} ({len(images)} frames of {step} steps); coverage "
        f"{100 * metrics['coverage_rate']:.1f} %, makespan {metrics['makespan']:.1f}"
    )
    return 0
