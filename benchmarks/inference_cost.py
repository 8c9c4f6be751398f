"""What the shipped ``learned`` policy costs per team step, part by part, against greedy.

Per map size (``gen:random-S-S-10``, default 16, 32 and 64, 8 robots, spread starts, seed 0):

* ``greedy`` and ``learned`` (``make_policy("learned")``, one torch thread) each play the
  episode, at most ``--max-steps`` team steps; their decision time per team step is all of the
  policy's ``act`` calls over the steps (as ``evaluate``'s ``decision_seconds``, here CPU time);
* the learned episode's actions are replayed in a :class:`~coverage_envs.coverage_core.CoverageCore`
  per observation set: the base channels of the model's ``view_radius`` (obstacles, coverage,
  robots, heading); the base with one channel group of the model's observation settings
  (``global_context``, ``work_distance``, ``work_relative``, ``region_distance``, ``teammates``,
  ``last_blocked``, as the model has them), each group's cost its increment over the base; and
  the model's whole observation; the time of ``observations()`` per team step is a set's cost;
* the network forward: the actor on the team's batch of observations (all robots at once, the
  action masks applied, softmax included), per team step; the rest of the learned decision (its
  mirror core's step, the deadlock breaking, the collision-free resolution when the model's
  ``acting`` has it, as the shipped one does); and that resolution of the team's most likely
  actions alone (:mod:`train.collision_free`).

Every time is the process's CPU time (``time.process_time``: other processes on a shared machine
slow it less than the wall clock). Each figure is the best of ``--rounds`` rounds (the parts
interleaved in every round, so the machine's load hits them alike) as milliseconds per team
step and as a multiple of greedy's decision time per team step on the same map, measured in the
same run. The table and the machine's load average (``os.getloadavg``, as ``uptime`` prints it) go to ``--out`` (default
``benchmarks/results/inference_cost.md``, with its manifest beside it; an earlier file is kept
unless ``--overwrite``).

Usage::

    python benchmarks/inference_cost.py                       # 16, 32, 64; about 3 CPU minutes
    python benchmarks/inference_cost.py --sizes 16 --rounds 1 --max-steps 50 --out /tmp/cost.md
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.evaluation import one_torch_thread, run_episode
from baselines.registry import LEARNED_MODELS, make_policy
from coverage_envs.coverage_core import CoverageCore
from coverage_envs.env_config import OBSERVATION_KEYWORDS, EnvConfig
from coverage_envs.grid_coverage_v0 import parallel_env
from coverage_envs.results_folder import (
    FolderHoldsWork,
    FolderInUse,
    make_manifest,
    open_for_file,
    write_atomically,
)
from train.collision_free import collision_free_actions, preferences

RESULTS = Path(__file__).resolve().parent / "results"
MODEL = "learned"
#: The optional channel groups (the observation keywords other than the window's radius and the
#: layout), in :data:`~coverage_envs.env_config.OBSERVATION_KEYWORDS` order; those the model does
#: not use are left out.
GROUPS = tuple(k for k in OBSERVATION_KEYWORDS if k not in ("view_radius", "obs_layout"))
#: Keyword values that turn a group off.
_OFF: dict[str, Any] = {"pooled_scales": (), "sensing_radius": None}


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, as ``uptime`` prints them."""
    return ", ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"


#: Label of the observation set of every channel group of the model.
ALL = "all channels of the model"
#: Label of the network forward.
FORWARD = "network forward (all robots batched)"
#: Label of the collision-free resolution alone (``acting``'s ``collision_free``, part of the rest when on).
RESOLVE = "of which: collision-free resolution (measured alone)"
#: Label of the rest of the learned policy's act: its decision less the time its own calls spent in
#: the observation and the network.
REST = "rest of act (mirror step, deadlock breaking, collision-free resolution, formats)"


def observation_sets(settings: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """``(label, observation keywords)``: the base set, the base with each group of ``settings``
    on its own, and :data:`ALL`, ``settings`` themselves."""
    base = {**settings, **{group: _OFF.get(group, False) for group in GROUPS if group in settings}}
    sets = [(f"base (view_radius {settings['view_radius']}: obstacles, coverage, robots, heading)", base)]
    sets += [(f"+ {group}", {**base, group: settings[group]}) for group in GROUPS if settings.get(group)]
    return [*sets, (ALL, dict(settings))]


class _Recorder:
    """A policy that plays ``policy``, keeps the team's actions of every step and the CPU time of
    its ``act`` calls; of a learned policy also the CPU time its ``act`` calls spend in its mirror
    core's ``observations()`` and in the network (``probabilities``), so the rest of its decision
    is a difference of times measured in the same calls."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.name = policy.name
        self.actions: list[np.ndarray] = []
        self.agents: list[str] = []
        self.seconds = 0.0
        self.inner = {"observations": 0.0, "forward": 0.0}
        if hasattr(policy, "probabilities"):
            policy.probabilities = self._timed("forward", policy.probabilities)

    def _timed(self, part: str, function: Any) -> Any:
        def timed(*args: Any) -> Any:
            started = time.process_time()
            result = function(*args)
            self.inner[part] += time.process_time() - started
            return result

        return timed

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.policy.reset(env, seed=seed)
        mirror = getattr(self.policy, "mirror", None)
        if mirror is not None and "observations" not in vars(mirror):  # the mirror is kept between episodes
            mirror.observations = self._timed("observations", mirror.observations)
        self.agents = list(env.possible_agents)
        self.actions = []
        self.seconds = 0.0
        self.inner = {"observations": 0.0, "forward": 0.0}

    def act(self, observations: Any, infos: Any) -> Any:
        started = time.process_time()
        actions = self.policy.act(observations, infos)
        self.seconds += time.process_time() - started
        self.actions.append(np.array([actions[agent] for agent in self.agents], dtype=np.int64))
        return actions


def _episode_env(size: int, robots: int, max_steps: int) -> Any:
    return parallel_env(generator=f"random-{size}-{size}-10", n_robots=robots, starts="spread", max_cycles=max_steps)


def decision_ms(recorder: _Recorder, size: int, robots: int, seed: int, max_steps: int) -> tuple[float, dict[str, Any]]:
    """``(CPU ms per team step of the recorded policy's act calls, the episode's row)``."""
    env = _episode_env(size, robots, max_steps)
    try:
        row = run_episode(recorder, env, seed)
    finally:
        env.close()
    return 1000.0 * recorder.seconds / row["steps"], row


def replay_ms(settings: dict[str, Any], grid_map: Any, starts: list[Any], actions: list[np.ndarray]) -> float:
    """CPU ms per team step of ``observations()`` of a core with ``settings``, replaying ``actions``."""
    core = CoverageCore(EnvConfig(n_robots=len(starts), max_cycles=len(actions) + 1, **settings))
    core.reset(grid_map, starts)
    spent = 0.0
    for action in actions:
        started = time.process_time()
        core.observations()
        spent += time.process_time() - started
        core.step(action)
    return 1000.0 * spent / len(actions)


def forward_ms(
    policy: Any, settings: dict[str, Any], grid_map: Any, starts: list[Any], actions: list[np.ndarray]
) -> tuple[float, float]:
    """CPU ms per team step of the actor on the team's observation batch (masks applied), and of
    the collision-free resolution of the team's most likely actions."""
    core = CoverageCore(EnvConfig(n_robots=len(starts), max_cycles=len(actions) + 1, **settings))
    core.reset(grid_map, starts)
    forward = resolve = 0.0
    for action in actions:
        batch, masks = core.observations(), core.action_masks().astype(bool)
        started = time.process_time()
        probs = policy.probabilities(batch, masks)
        forward += time.process_time() - started
        started = time.process_time()
        collision_free_actions(preferences(probs, probs.argmax(axis=1)), core.positions, masks)
        resolve += time.process_time() - started
        core.step(action)
    return 1000.0 * forward / len(actions), 1000.0 * resolve / len(actions)


def measure(size: int, robots: int, seed: int, max_steps: int, rounds: int) -> dict[str, Any]:
    """The best-of-``rounds`` figures of one map size: ``{label: ms per team step}`` and the episode."""
    greedy, learned = make_policy("greedy"), make_policy(MODEL)
    one_torch_thread()
    settings = dict(learned.observation)
    sets = observation_sets(settings)
    best: dict[str, float] = {}
    recorder, greedy_recorder = _Recorder(learned), _Recorder(greedy)
    row: dict[str, Any] = {}
    actions: list[np.ndarray] = []
    grid_map: Any = None
    starts: list[Any] = []
    for round_index in range(rounds):
        figures = {"greedy: decision": decision_ms(greedy_recorder, size, robots, seed, max_steps)[0]}
        figures[f"{MODEL}: decision (all of act)"], row = decision_ms(recorder, size, robots, seed, max_steps)
        inner = 1000.0 * (recorder.inner["observations"] + recorder.inner["forward"]) / row["steps"]
        figures[REST] = figures[f"{MODEL}: decision (all of act)"] - inner
        if round_index == 0:
            actions = list(recorder.actions)
            env = _episode_env(size, robots, max_steps)
            env.reset(seed=seed)
            grid_map, starts = env.unwrapped.grid_map, [list(s) for s in env.unwrapped.starts]
            env.close()
        for label, keywords in sets:
            figures[label] = replay_ms(keywords, grid_map, starts, actions)
        figures[FORWARD], figures[RESOLVE] = forward_ms(learned, settings, grid_map, starts, actions)
        for label, value in figures.items():
            best[label] = min(best.get(label, np.inf), value)
    return {"ms": best, "sets": [label for label, _ in sets], "steps": len(actions), "row": row}


def table(results: dict[int, dict[str, Any]], robots: int) -> str:
    """The Markdown table: ms per team step and x greedy per size, observation groups as increments."""
    sizes = sorted(results)
    head = "| part | " + " | ".join(f"{s} x {s}: ms / step | x greedy" for s in sizes) + " |"
    rule = "|---|" + "---:|---:|" * len(sizes)
    lines = [head, rule]
    first = results[sizes[0]]
    labels = [
        "greedy: decision",
        f"{MODEL}: decision (all of act)",
        *first["sets"],
        FORWARD,
        REST,
        RESOLVE,
    ]
    for label in labels:
        cells = []
        for size in sizes:
            ms = results[size]["ms"]
            value = ms[label]
            sets = results[size]["sets"]
            if label.startswith("+ "):  # a group: its increment over the base set
                value = ms[label] - ms[sets[0]]
            cells.append(f"{value:.3f} | {value / ms['greedy: decision']:.2f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    steps = ", ".join(f"{results[s]['steps']} team steps on {s} x {s}" for s in sizes)
    return "\n".join(lines) + (
        f"\n\n{robots} robots; {steps} (the learned episode, replayed). A `+ group` row is the group's "
        "increment over the base set alone (groups that share work, such as work_distance and "
        f"work_relative, cost less together); `{ALL}` is the whole observation.\n"
    )


def _run(args: argparse.Namespace, sizes: list[int]) -> None:
    """Measure every size and write the table to ``args.out``."""
    load_before = load_average()
    started = time.process_time()
    results = {size: measure(size, args.robots, args.seed, args.max_steps, args.rounds) for size in sizes}
    text = (
        f"# Inference cost of `{MODEL}` per team step, against greedy\n\n"
        + table(results, args.robots)
        + f"\nBest of {args.rounds} rounds; {time.process_time() - started:.0f} CPU s in all; load average "
        f"{load_before} before, {load_average()} after.\n"
    )
    write_atomically(args.out, text)
    print(text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="16,32,64", help="comma list of map sides (default: 16,32,64)")
    parser.add_argument("--robots", type=int, default=8, help="robots (default: 8)")
    parser.add_argument("--seed", type=int, default=0, help="episode seed: the map and the starts (default: 0)")
    parser.add_argument("--max-steps", type=int, default=400, help="team steps per episode at most (default: 400)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds; the best counts (default: 3)")
    parser.add_argument("--out", type=Path, default=RESULTS / "inference_cost.md", help="the Markdown file written")
    parser.add_argument("--overwrite", action="store_true", help="replace --out of an earlier run")
    args = parser.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
    except ValueError:
        parser.error(f"--sizes: expected a comma list of integers, got {args.sizes!r}")
    if any(s < 4 for s in sizes):
        parser.error(f"--sizes: every side must be at least 4, got {args.sizes!r}")
    for flag, value in (("--robots", args.robots), ("--max-steps", args.max_steps), ("--rounds", args.rounds)):
        if value < 1:
            parser.error(f"{flag}: must be at least 1, got {value}")
    if args.seed < 0:
        parser.error(f"--seed: must be at least 0, got {args.seed}")
    model = LEARNED_MODELS[MODEL].path
    manifest = make_manifest(
        "benchmarks/inference_cost.py",
        maps={f"gen:random-{s}-{s}-10": f"gen:random-{s}-{s}-10" for s in sizes},
        models={MODEL: model},
        run=vars(args),
    )
    try:
        with open_for_file(args.out, manifest=manifest, overwrite=args.overwrite):
            _run(args, sizes)
    except (FolderHoldsWork, FolderInUse) as error:  # raised on entry, before any measurement
        parser.error(str(error))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
