"""``coverage-envs evaluate`` and ``coverage-envs replay``."""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from coverage_envs.cli.args import non_negative_int, output_path, positive_float

if TYPE_CHECKING:
    from coverage_envs.results_folder import ResultsFolder

#: ``--trust-models`` sets this for the loaders (``train.model_files``) and the worker processes.
TRUST_ENV = "COVERAGE_ENVS_TRUST_MODELS"
TRUST_HELP = "unpickle model files the SB3 way (runs code from them): only for models you trust"


def _trust_models(args: argparse.Namespace) -> None:
    if getattr(args, "trust_models", False):  # a Namespace built by hand may not have it
        os.environ[TRUST_ENV] = "1"


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    evaluate = subparsers.add_parser(
        "evaluate",
        help="score policies by full env episodes; writes episodes.csv, summary.md, summary.png "
        "(and leaderboard.md / leaderboard.png for a --suite)",
    )
    evaluate.add_argument(
        "--policies",
        default="expert,greedy,random",
        help="comma list: expert, astar-darp-uf-stc, darp-stc, greedy, greedy-team, random, "
        "boustrophedon, learned, learned-32, ppo:DIR/model.zip, ... (default: %(default)s)",
    )
    where = evaluate.add_mutually_exclusive_group(required=True)
    where.add_argument("--maps", help="comma list of bundled names, map files or gen:SPEC generators")
    where.add_argument(
        "--suite",
        help="a named suite of fixed episodes (maps x robots x seeds): heldout-16, heldout-32, "
        "validation-16, validation-16-large, validation-32, heldout-64, validation-64, heldout-mixed, "
        "validation-mixed, heldout-paper, validation-paper (see docs/evaluation.md); heldout-online-16, "
        "heldout-online-32, validation-online-16, validation-online-32 (maps sensed as the robots go, "
        "docs/online.md)",
    )
    evaluate.add_argument("--robots", default=None, help="comma list of robot counts (default: 4)")
    evaluate.add_argument("--seeds", default=None, help="e.g. 0-9 or 0,3,7 (default: 0-4)")
    evaluate.add_argument("--workers", type=int, default=1, help="processes (default: %(default)s)")
    evaluate.add_argument("--max-cycles", type=int, default=None, help="episode step limit (env default)")
    evaluate.add_argument(
        "--breakdowns",
        type=_breakdowns,
        default=None,
        help="robot breakdowns: a per-robot-step probability (0.001) or robot@step pairs (0@120,2@300)",
    )
    evaluate.add_argument(
        "--slip", type=_probability, default=0.0, help="probability that a move does not happen (default: 0)"
    )
    evaluate.add_argument(
        "--sensing-radius",
        type=non_negative_int,
        default=None,
        help="the map is unknown at first: each robot senses the cells within this Chebyshev distance "
        "(docs/online.md; default: the map is known)",
    )
    evaluate.add_argument(
        "--shared-map",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="with sensing, the team shares what it has sensed (the default) or not (--no-shared-map)",
    )
    evaluate.add_argument("--out", required=True, type=output_path, help="output directory")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.add_argument(
        "--leaderboard",
        action="store_true",
        help="also write leaderboard.md / leaderboard.png for --maps (always written for a --suite)",
    )
    again = evaluate.add_mutually_exclusive_group()
    again.add_argument("--overwrite", action="store_true", help="replace the results of an earlier run in --out")
    again.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out: keep its episodes.csv and play only the episodes not in it",
    )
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
    replay.add_argument("--out", required=True, type=output_path, help="output .gif path")
    replay.add_argument("--overwrite", action="store_true", help="replace the GIF of an earlier run at --out")
    replay.add_argument("--trust-models", action="store_true", help=TRUST_HELP)
    replay.set_defaults(func=run_replay)


#: The files ``evaluate`` writes into ``--out``.
RESULT_FILES = ("episodes.csv", "summary.md", "summary.png", "leaderboard.md", "leaderboard.png")


class Terminated(Exception):
    """Raised in the main thread by the SIGTERM handler of ``evaluate``."""


def _breakdowns(text: str) -> tuple[tuple[int, int], ...] | float:
    """``--breakdowns``: a probability in [0, 1] or robot@step pairs with steps >= 0."""
    from coverage_envs.faults import check_breakdowns, parse_breakdowns

    try:
        value = parse_breakdowns(text)
        pairs = value if isinstance(value, tuple) else ()
        if any(robot < 0 for robot, _ in pairs):
            raise ValueError(f"robot index {min(robot for robot, _ in pairs)} is negative")
        checked = check_breakdowns(value, 1 + max((robot for robot, _ in pairs), default=0))
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    assert checked is not None
    return checked


def _probability(text: str) -> float:
    """A number in [0, 1]."""
    from coverage_envs.faults import check_slip

    try:
        return check_slip(float(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a probability in [0, 1], got {text!r}") from None


def _split(text: str, flag: str) -> list[str]:
    items = [item.strip() for item in text.split(",") if item.strip()]
    if not items:
        raise ValueError(f"{flag} is an empty list ({text!r}); give at least one name")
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


def _episodes(args: argparse.Namespace, maps: list[str]) -> list[tuple[str, int, int]]:
    from baselines.evaluation import MAX_EPISODES, parse_seeds

    try:
        robots = [int(n) for n in _split(args.robots or "4", "--robots")]
    except ValueError:
        raise ValueError(f"--robots must be a comma list of integers, got {args.robots!r}") from None
    seeds = parse_seeds(args.seeds or "0-4")
    if len(maps) * len(robots) * len(seeds) > MAX_EPISODES:
        raise ValueError(
            f"{len(maps)} maps x {len(robots)} robot counts x {len(seeds):,} seeds is more than "
            f"{MAX_EPISODES:,} episodes: use fewer --seeds"
        )
    return [(m, n, seed) for m in maps for n in robots for seed in seeds]


def _map_cells(map_spec: str) -> int:
    """Cells of a map entry: rows x cols of a ``gen:`` spec (before any map is generated), the
    free cells of a map file."""
    from baselines.evaluation import split_sensed
    from coverage_envs.map_io import load_map

    map_spec = split_sensed(map_spec)[1]
    if map_spec.startswith("gen:"):
        _, rows, cols, *_ = map_spec[len("gen:") :].split("-")
        return int(rows) * int(cols)
    return load_map(map_spec).n_free


def _warn_large_maps(policies: list[str], maps: Iterable[str]) -> None:
    """Say on stderr, before the episodes, when the planner will take long on a map."""
    from coverage_envs.cli.plan import LARGE_MAP_CELLS, estimated_plan_seconds, show_planner_progress
    from planners import PRESETS

    if not any(policy in PRESETS for policy in policies):
        return
    for map_spec in maps:
        cells = _map_cells(map_spec)
        if cells > LARGE_MAP_CELLS:
            print(
                f"coverage-envs evaluate: {map_spec} has {cells:,} cells; each planner episode plans for "
                f"about {estimated_plan_seconds(cells):,.0f} s; progress follows",
                file=sys.stderr,
                flush=True,
            )
            show_planner_progress()


def _holds_work(path: Path) -> bool:
    """A non-empty result file; not an ``episodes.csv`` of a run that stopped before its first
    episode (nothing to keep)."""
    if not path.is_file() or path.stat().st_size == 0:
        return False
    if path.name != "episodes.csv":
        return True
    with path.open() as handle:
        return sum(1 for _ in zip(range(2), handle)) > 1


@dataclass(frozen=True)
class _Run:
    """What one ``evaluate`` run plays: the policies (with the reference when added), the
    episodes, the env keywords and how the results are titled."""

    policies: list[str]
    episodes: list[tuple[str, int, int]]
    env_kwargs: dict[str, Any]
    title: str
    families: dict[str, str]
    with_leaderboard: bool
    reference_added: bool


def run_evaluate(args: argparse.Namespace) -> int:
    """``coverage-envs evaluate``: check every input, play the episodes, write the results."""
    from baselines.report import read_episodes_csv
    from coverage_envs import results_folder

    _trust_models(args)
    run = _resolve_run(args)
    _check_before_episodes(args, run)
    with results_folder.open_for_run(
        args.out,
        manifest=_manifest(args, run),
        results=RESULT_FILES,
        overwrite=args.overwrite,
        resume=args.resume,
        appended=("episodes.csv",),
        holds_work=_holds_work,
    ) as folder:
        resumed = args.resume and _holds_work(args.out / "episodes.csv")
        return _evaluate_into(args, run, folder, read_episodes_csv(args.out / "episodes.csv") if resumed else [])


def _evaluate_into(args: argparse.Namespace, run: _Run, folder: ResultsFolder, kept: list[dict[str, Any]]) -> int:
    """Play the episodes not in ``kept`` and write the results into the locked ``folder``."""
    from baselines.evaluation import row_key

    wanted = {
        (policy, label, n, seed)
        for policy in run.policies
        for label, n, seed in ((_map_label(m), n, seed) for m, n, seed in run.episodes)
    }
    others = sum(row_key(row) not in wanted for row in kept)
    kept = [row for row in kept if row_key(row) in wanted]
    new_rows = _play(args, run, kept)
    if isinstance(new_rows, int):  # interrupted: the exit code
        folder.stop("SIGINT" if new_rows == 130 else "SIGTERM")
        return new_rows
    written = _write_results(args, run, _in_job_order([*kept, *new_rows], run.policies, run.episodes), folder)
    if kept:
        print(f"resumed: {len(kept)} episodes from the earlier run, {len(new_rows)} played now")
    if others:
        print(f"resumed: {others} rows of {written[0]} are not episodes of this run (kept in the file, left out here)")
    print(f"wrote {', '.join(str(path) for path in written)}")
    return 0


def _resolve_run(args: argparse.Namespace) -> _Run:
    """The policies, episodes (from --suite or --maps / --robots / --seeds) and env keywords."""
    from baselines.leaderboard import REFERENCE
    from baselines.suites import get_suite

    policies = _split(args.policies, "--policies")
    families: dict[str, str] = {}
    if args.suite is not None:
        if args.robots is not None or args.seeds is not None:
            raise ValueError(f"--suite {args.suite} fixes the maps, robots and seeds: drop --robots / --seeds")
        suite = get_suite(args.suite)
        episodes = suite.episodes()
        families = suite.families()
        title = f"suite {suite.name} ({suite.description})"
    else:
        maps = _split(args.maps, "--maps")
        episodes = _episodes(args, maps)
        title = f"{', '.join(maps)}; robots {args.robots or '4'}; seeds {args.seeds or '0-4'}"
    with_leaderboard = args.suite is not None or args.leaderboard
    reference_added = with_leaderboard and REFERENCE not in policies
    run_policies = [*policies, REFERENCE] if reference_added else policies
    return _Run(run_policies, episodes, _env_kwargs(args, episodes), title, families, with_leaderboard, reference_added)


def _env_kwargs(args: argparse.Namespace, episodes: list[tuple[str, int, int]]) -> dict[str, Any]:
    """The env keywords of --max-cycles, --breakdowns (robot indices checked) and --slip."""
    env_kwargs: dict[str, Any] = {} if args.max_cycles is None else {"max_cycles": args.max_cycles}
    if args.breakdowns is not None:
        too_few = min(n for _, n, _ in episodes)
        robots = [robot for robot, _ in args.breakdowns] if isinstance(args.breakdowns, tuple) else []
        if robots and max(robots) >= too_few:
            raise ValueError(f"--breakdowns: robot index {max(robots)} is out of range for {too_few} robots")
        env_kwargs["breakdowns"] = args.breakdowns
    if args.slip:
        env_kwargs["slip"] = args.slip
    env_kwargs.update(_sensing_kwargs(args, episodes))
    return env_kwargs


def _sensing_kwargs(args: argparse.Namespace, episodes: list[tuple[str, int, int]]) -> dict[str, Any]:
    """The env keywords of --sensing-radius and --shared-map (checked against the episodes)."""
    from baselines.evaluation import SENSED_PREFIX

    radius, shared = getattr(args, "sensing_radius", None), getattr(args, "shared_map", None)
    sensed = any(isinstance(m, str) and m.startswith(SENSED_PREFIX) for m, _, _ in episodes)
    if radius is not None and sensed:
        raise ValueError("--sensing-radius: these episodes fix their sensing radius (sensed-R: maps); drop it")
    if shared is not None and radius is None and not sensed:
        raise ValueError("--shared-map / --no-shared-map need --sensing-radius (or an online suite)")
    kwargs: dict[str, Any] = {} if radius is None else {"sensing_radius": radius}
    if shared is not None:
        kwargs["shared_map"] = shared
    return kwargs


def _manifest(args: argparse.Namespace, run: _Run) -> dict[str, Any]:
    """What this run's results are computed from (see :mod:`coverage_envs.results_folder`): a
    ``sensed-R:MAP`` entry is ``MAP`` under its label (which keeps the radius)."""
    from baselines.evaluation import fault_label, split_sensed
    from baselines.registry import is_model_spec, model_file
    from coverage_envs.results_folder import make_manifest

    return make_manifest(
        "evaluate",
        maps={_map_label(m): split_sensed(m)[1] for m, _, _ in run.episodes},
        models={policy: model_file(policy)[1] for policy in run.policies if is_model_spec(policy)},
        env={"starts": "spread", "max_cycles": args.max_cycles, **_sensing_kwargs(args, run.episodes)},
        faults={"breakdowns": fault_label(args.breakdowns), "slip": float(args.slip)},
        run={
            "policies": run.policies,
            "suite": args.suite,
            "episodes": len(run.episodes),
            "title": run.title,
            "workers": args.workers,
        },
        command_line=getattr(args, "command_line", None),
    )


def _check_before_episodes(args: argparse.Namespace, run: _Run) -> None:
    """Every check before the first episode (--out, policies, maps)."""
    from baselines.evaluation import check_inputs, one_torch_thread
    from baselines.registry import is_model_spec
    from coverage_envs.cli.args import writable_dir

    maps = dict.fromkeys(m for m, _, _ in run.episodes)
    writable_dir(args.out)  # first of all, then the names: before --overwrite removes anything
    check_inputs(run.policies, maps)
    _warn_large_maps(run.policies, maps)
    if any(is_model_spec(p) for p in run.policies):
        import importlib.util

        if importlib.util.find_spec("torch") is not None:
            import torch  # noqa: F401  (one thread per episode process is the fastest here)

            one_torch_thread()


def _play(args: argparse.Namespace, run: _Run, kept: list[dict[str, Any]]) -> list[dict[str, Any]] | int:
    """Play the episodes not in ``kept``, appending each row to episodes.csv as it finishes; the
    new rows, or the exit code after Ctrl-C (130) or SIGTERM (143)."""
    from baselines.evaluation import evaluate_episodes, row_key
    from baselines.report import EpisodeLog

    csv_path = args.out / "episodes.csv"
    progress, bar = _progress_bar(args.quiet)
    previous_term = signal.getsignal(signal.SIGTERM)
    previous_int = signal.getsignal(signal.SIGINT)
    # The stop a signal asked for, kept: Python drops an exception raised while it runs a
    # __del__ or a weakref callback ("Exception ignored in ..."), so a Ctrl-C or SIGTERM landing
    # there would be lost and the run would go on to the end; the next finished episode raises it.
    stops: list[BaseException] = []

    def on_signal(signum: int, frame: Any) -> None:
        stops.append(KeyboardInterrupt() if signum == signal.SIGINT else Terminated())
        raise stops[-1]

    def on_row(row: dict[str, Any]) -> None:
        log.append(row)
        if stops:
            raise stops[0]

    signal.signal(signal.SIGTERM, on_signal)
    if previous_int is signal.default_int_handler:  # not where Ctrl-C is ignored (a background job)
        signal.signal(signal.SIGINT, on_signal)
    log = EpisodeLog(csv_path, append=args.resume)
    try:
        return evaluate_episodes(
            run.policies,
            run.episodes,
            run.env_kwargs,
            workers=args.workers,
            progress=progress,
            on_row=on_row,
            skip={row_key(row) for row in kept},
        )
    except (KeyboardInterrupt, Terminated) as stop:
        if bar is not None:
            bar.close()
        log.close()
        what = "interrupted" if isinstance(stop, KeyboardInterrupt) else "terminated (SIGTERM)"
        print(
            f"coverage-envs evaluate: {what}: kept {log.written} episodes of this run"
            + (f" and {len(kept)} earlier ones" if kept else "")
            + f" in {csv_path}; run the same command with --resume to play the rest",
            file=sys.stderr,
        )
        return 130 if isinstance(stop, KeyboardInterrupt) else 143
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        signal.signal(signal.SIGINT, previous_int)
        if bar is not None:
            bar.close()
        log.close()


def _write_results(
    args: argparse.Namespace, run: _Run, rows: list[dict[str, Any]], folder: ResultsFolder
) -> list[Path]:
    """Print and write summary.md / .png (and leaderboard.md / .png) of ``rows``, each whole or not
    at all; the files of the run."""
    from baselines.evaluation import summarize
    from baselines.inference_cost import inference_cost, inference_cost_markdown
    from baselines.leaderboard import leaderboard, leaderboard_markdown, write_leaderboard_png
    from baselines.report import summary_markdown, write_summary_png

    summary = summarize(rows)
    heading = f"# Evaluation: {', '.join(run.policies)} on {run.title}\n\n"
    tables = summary_markdown(summary) + "\n" + inference_cost_markdown(inference_cost(rows))
    md_path = folder.write_text("summary.md", heading + tables + "\n" + folder.manifest_markdown())
    with folder.atomic("summary.png") as temporary:
        write_summary_png(summary, temporary, rows=rows)
    print(tables)
    written = [args.out / "episodes.csv", md_path, args.out / "summary.png"]
    if run.with_leaderboard:
        entries = leaderboard(rows)
        text = leaderboard_markdown(entries, run.title, reference_added=run.reference_added, families=run.families)
        written.append(folder.write_text("leaderboard.md", text))
        with folder.atomic("leaderboard.png") as temporary:
            write_leaderboard_png(entries, temporary, args.suite or "maps")
        written.append(args.out / "leaderboard.png")
        print(text)
    return written


def _map_label(map_spec: str) -> str:
    from baselines.evaluation import _map_kwargs

    return _map_kwargs(map_spec)[0]


def _in_job_order(
    rows: list[dict[str, Any]], policies: list[str], episodes: list[tuple[str, int, int]]
) -> list[dict[str, Any]]:
    from baselines.evaluation import row_key

    order = {
        (policy, _map_label(m), n, seed): k
        for k, (policy, (m, n, seed)) in enumerate((p, e) for p in policies for e in episodes)
    }
    return sorted(rows, key=lambda row: order[row_key(row)])


def run_replay(args: argparse.Namespace) -> int:
    """``coverage-envs replay``: check the inputs, take the GIF's lock, play the episode, write the GIF."""
    from baselines.evaluation import _map_kwargs
    from baselines.registry import is_model_spec, make_policy, model_file
    from coverage_envs.cli.args import writable_file
    from coverage_envs.grid_coverage_v0 import parallel_env
    from coverage_envs.results_folder import make_manifest, open_for_file

    _trust_models(args)
    if args.max_frames < 2:
        raise ValueError("--max-frames must be at least 2")
    if not (isinstance(args.fps, (int, float)) and math.isfinite(args.fps) and args.fps > 0):
        raise ValueError(f"--fps must be a positive number, got {args.fps}")
    writable_file(args.out, (".gif",))  # before the episode runs
    _, map_kwargs = _map_kwargs(args.map)
    env = parallel_env(**map_kwargs, n_robots=args.robots, starts="spread", render_mode="rgb_array")
    policy = make_policy(args.policy)
    manifest = make_manifest(
        "replay",
        maps={_map_label(args.map): args.map},
        models={args.policy: model_file(args.policy)[1]} if is_model_spec(args.policy) else {},
        env={"starts": "spread", "robots": args.robots, "seed": args.seed},
        run={"policy": args.policy, "max_frames": args.max_frames, "fps": args.fps},
        command_line=getattr(args, "command_line", None),
    )
    with open_for_file(args.out, manifest=manifest, overwrite=args.overwrite) as folder:
        return _replay_into(args, env, policy, folder)


def _replay_into(args: argparse.Namespace, env: Any, policy: Any, folder: ResultsFolder) -> int:
    """Play the episode and write its GIF (whole or not at all) into the locked ``folder``."""
    import numpy as np
    from PIL import Image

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
    images = [Image.fromarray(frame) for frame in frames]
    duration = max(20, int(1000 / args.fps))
    with folder.atomic(args.out.name) as temporary:
        images[0].save(temporary, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)
    metrics = next(info["metrics"] for info in infos.values() if "metrics" in info)
    print(
        f"wrote {args.out} ({len(images)} frames of {step} steps); coverage "
        f"{100 * metrics['coverage_rate']:.1f} %, makespan {metrics['makespan']:.1f}"
    )
    return 0
