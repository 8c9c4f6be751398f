"""Behaviour cloning + DAgger over a mixture of map families and robot counts, on the MAPPO actor.

The dataset holds every robot's observation (with the observation settings of
:attr:`DaggerConfig.observation`, e.g. the ``work_distance`` / ``teammates`` / ``last_blocked``
channels), the teacher's action and the action mask, from episodes that cycle through the
families x robot counts of the config. Round 0 is driven by the teacher; every DAgger round
(Ross et al. 2011) is driven by the student (its sampled actions, with *unstick*) while the
teacher labels each state, and the actor is refitted on the aggregated data. The teacher must
label any state: ``greedy``, ``greedy-team`` or ``replan`` (:mod:`train.teachers`).

The actor is :class:`train.mappo_policy.Actor` (the PPO network's layers) and the result is a
MAPPO model zip (:func:`train.mappo_policy.save_model`): its observation settings are stored in
it, ``mappo:PATH`` loads it as a policy that acts from its observations alone, and
``coverage-envs train mappo --init-from PATH`` fine-tunes it.

After each round the student is scored (most likely actions) on a few episodes per family and
robot count from validation seeds outside the validation suites (:data:`CURVE_SEEDS`), beside
greedy: ``progress.csv`` and ``learning_curve.png``.

A second, costlier teacher (:attr:`DaggerConfig.second_teacher`, e.g. ``greedy-rollout``) can
label episodes in a second process during the run
(:class:`train.background_episodes.BackgroundEpisodes`: its own episodes, or the latest
student's); every refit takes the episodes it finished and weighs its robot-steps by
:attr:`DaggerConfig.second_weight`.

A run can start from a trained actor (:attr:`DaggerConfig.init_from`, a MAPPO zip with the same
observation settings): the 32 x 32 recipe starts from the 16 x 16 model (a curriculum 16 -> 32;
the observation's shape does not depend on the map size). While it drives a DAgger round, the
student acts on the env's own observations (:class:`EnvObservationStudent`: the run's settings,
so the same ones its mirror core would build, at half the cost on 32 x 32 maps).
"""

from __future__ import annotations

import csv
import math
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from baselines.evaluation import evaluate_episodes, sensed_entry, split_sensed
from baselines.seeds import DAGGER_CURVE_SEEDS, DAGGER_SECOND_OFFSET, DAGGER_SEEDS, DAGGER_STRIDE
from coverage_envs.coverage_core import CoverageCore
from coverage_envs.env_config import EnvConfig, same_observations
from coverage_envs.map_generators import generator_from_spec
from train.background_episodes import DRIVERS, BackgroundEpisodes
from train.bc import Dataset, check_max_steps, collect
from train.budget_clock import Budget, budget_clock
from train.mappo_policy import Actor, EnvObservationStudent, MAPPOPolicy, observation_settings, read_model, save_model
from train.teachers import DAGGER_TEACHERS, TEACHERS, check_teacher_options
from train.vec_env import MapSource

#: The observation channels the recipes add to the default observation.
CHANNELS: dict[str, Any] = {"work_distance": True, "teammates": True, "last_blocked": True}

#: The map families of the 16 x 16 suites (new maps from training seeds).
FAMILIES_16: tuple[str, ...] = ("random-16-16-10", "blobs-16-16-12", "rooms-16-16-5", "maze-16-16-2")

#: The map families of the 32 x 32 recipe: the generator families of the 32 x 32 suites, then
#: generators like two of their bundled maps (20 % single-cell obstacles; rooms of side 4).
FAMILIES_32: tuple[str, ...] = (
    "random-32-32-10",
    "blobs-32-32-12",
    "rooms-32-32-7",
    "maze-32-32-2",
    "random-32-32-20",
    "rooms-32-32-4",
)

#: Training episodes use seeds from here on (``+ SEED_STRIDE * seed``):
#: :data:`baselines.seeds.DAGGER_SEEDS`, disjoint from the suites' and the other trainers' ranges.
DAGGER_SEED_OFFSET = DAGGER_SEEDS.start

#: The seeds of one run (``DaggerConfig.seed``) are a block of this many: a run's episodes never
#: reach the next seed's (the config refuses more rounds than fit, the second teacher stops at its end).
SEED_STRIDE = DAGGER_STRIDE

#: The second teacher's episodes use seeds from ``DAGGER_SEED_OFFSET + SEED_STRIDE * seed`` plus this
#: (past the DAgger teacher's: 240 + 12 x 96 episodes at the recipe's most), up to the block's end.
SECOND_SEED_OFFSET = DAGGER_SECOND_OFFSET

#: Seeds of the per-round learning-curve episodes from here on (:data:`baselines.seeds.DAGGER_CURVE_SEEDS`):
#: validation seeds past the ones the validation suites use.
CURVE_SEEDS = DAGGER_CURVE_SEEDS.start


@dataclass
class DaggerConfig:
    """Options of :func:`train_dagger`.

    Attributes:
        out: Output directory (``model.zip``, ``progress.csv``, ``learning_curve.png``).
        families: Generator specs the episodes cycle through.
        robot_counts: Robot counts the episodes cycle through.
        teacher: ``"greedy"``, ``"greedy-team"`` or ``"replan"``.
        observation: Observation keywords of the env (stored in the model).
        episodes: Teacher-driven episodes (round 0).
        dagger_rounds: Student-driven rounds at most (the budget may stop them first).
        dagger_episodes: Episodes per DAgger round.
        n_epochs: Passes over the round-0 data; ``dagger_n_epochs`` over the aggregated data
            after each round.
        batch_size, learning_rate: Adam on the masked cross-entropy.
        arch: ``"cnn"`` or ``"mlp"`` actor.
        seed: Seeds the episodes (``DAGGER_SEED_OFFSET + SEED_STRIDE * seed + i``) and the network.
        max_minutes: Budget on :attr:`budget_clock`: no DAgger round starts when the last one would
            not fit.
        budget_clock: ``"wall"`` (wall-clock minutes) or ``"cpu"`` (this process's CPU minutes,
            :func:`train.budget_clock.budget_clock`: the same work on a shared machine as on a
            dedicated core); the progress rows record the wall-clock minutes beside it.
        max_samples: Robot-steps kept at most (beyond, a uniform random subset of the aggregated
            data is kept, so every round stays represented).
        max_replans: Plans per episode of the ``replan`` teacher at most (a student-driven
            episode ends when it would need more; ``None``: no bound).
        curve_episodes: Learning-curve episodes per family x robot count after each round (0: none).
        keep_rounds: Also save the actor after each round (``OUT/round-K.zip``, for ablations).
        init_from: A MAPPO model zip whose actor the run starts from (its observation settings
            must be the run's; ``None``: a fresh actor of ``arch``).
        second_teacher: A second teacher whose own episodes are played in a second process
            during the run (:class:`train.background_episodes.BackgroundEpisodes`, seeds from
            ``DAGGER_SEED_OFFSET + SEED_STRIDE * seed + SECOND_SEED_OFFSET``, at most
            ``SEED_STRIDE - SECOND_SEED_OFFSET`` of them): a better, costlier one
            (``greedy-rollout``) than :attr:`teacher`; every refit takes the episodes it finished
            so far, and the run stops it when the budget is spent (``None``: none). Its shards
            are kept in ``OUT/second-teacher/``.
        second_weight: Weight of a second-teacher robot-step in the cross-entropy (the
            :attr:`teacher`'s weigh 1).
        second_driver: Who drives the second teacher's episodes
            (:data:`train.background_episodes.DRIVERS`): ``"teacher"`` (its own episodes),
            ``"student"`` (the student of the last refit, published to the process after each
            one: DAgger with the second teacher's labels) or ``"alternate"`` (every other one).
        second_options: Keywords of the second teacher (:func:`train.teachers.make_teacher`),
            e.g. ``{"min_gain": 2.0}`` for ``greedy-rollout``.
        second_steps: The second teacher labels only the first this many team steps of each of
            its episodes (``None``: whole episodes): the rollout's largest gains are the first
            moves, which way each robot sets off, and a first step costs a few base episodes.
        final_n_epochs: Passes over all the data (both teachers') after the second teacher
            stopped (0: no final fit); the budget keeps room for them, and when the second
            teacher has finished no episode yet, the final fit waits for its first.
        env_kwargs: Further env keywords (``max_cycles`` ...; not observation ones).
        sensing_radii: Sensing radii (each ``>= 1``) the episodes cycle through, on maps the
            robots sense as they go with a shared known map (``sensing_radius``,
            docs/online.md); empty (the default): known maps. The model stores the first (it
            plays at any radius).
    """

    out: Path
    families: tuple[str, ...] = FAMILIES_16
    robot_counts: tuple[int, ...] = (2, 3, 4)
    teacher: str = "greedy"
    observation: dict[str, Any] = field(default_factory=lambda: dict(CHANNELS))
    episodes: int = 240
    dagger_rounds: int = 4
    dagger_episodes: int = 96
    n_epochs: int = 8
    dagger_n_epochs: int = 3
    batch_size: int = 256
    learning_rate: float = 1e-3
    arch: str = "cnn"
    seed: int = 0
    max_minutes: float | None = None
    budget_clock: str = "wall"
    max_samples: int = 400_000
    max_replans: int | None = 20
    curve_episodes: int = 1
    keep_rounds: bool = False
    init_from: Path | None = None
    second_teacher: str | None = None
    second_weight: float = 1.0
    second_driver: str = "teacher"
    second_options: dict[str, Any] = field(default_factory=dict)
    second_steps: int | None = None
    final_n_epochs: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    sensing_radii: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        self._check_sensing()
        if self.teacher not in DAGGER_TEACHERS:
            raise ValueError(f"teacher must label any state: one of {', '.join(DAGGER_TEACHERS)}, got {self.teacher!r}")
        if self.second_teacher is not None and self.second_teacher not in TEACHERS:
            raise ValueError(f"second_teacher must be one of {', '.join(TEACHERS)}, got {self.second_teacher!r}")
        if not (math.isfinite(self.second_weight) and self.second_weight > 0):
            raise ValueError(f"second_weight must be a positive number, got {self.second_weight!r}")
        if self.second_driver not in DRIVERS:
            raise ValueError(f"second_driver must be one of {', '.join(DRIVERS)}, got {self.second_driver!r}")
        check_max_steps(self.second_steps, "second_steps")
        if self.second_teacher is None and (self.second_options or self.second_steps is not None):
            raise ValueError("second_options / second_steps need a second_teacher")
        if self.second_teacher is not None and self.second_options:
            check_teacher_options(self.second_teacher, self.second_options, "second_teacher")
        if self.final_n_epochs < 0:
            raise ValueError(f"final_n_epochs must be 0 or more, got {self.final_n_epochs!r}")
        blocks = len(DAGGER_SEEDS) // SEED_STRIDE
        if isinstance(self.seed, bool) or not (isinstance(self.seed, int) and 0 <= self.seed < blocks):
            raise ValueError(f"seed must be 0..{blocks - 1} (a block of the DAgger seeds each), got {self.seed!r}")
        seeds = SECOND_SEED_OFFSET if self.second_teacher is not None else SEED_STRIDE
        planned = self.episodes + self.dagger_rounds * self.dagger_episodes
        if planned > seeds:
            raise ValueError(
                f"episodes + dagger_rounds x dagger_episodes = {planned:,} "
                f"is more than the {seeds:,} seeds a run has"
                + (" before its second teacher's" if self.second_teacher is not None else "")
                + " (their seeds would reach another run's or the second teacher's)"
            )
        if not self.families or not self.robot_counts:
            raise ValueError("families and robot_counts must not be empty")
        observation = EnvConfig(n_robots=max(self.robot_counts), **self.observation)  # bad keywords fail here
        for spec in self.families:
            MapSource("generator", spec)  # a bad spec fails here
            grid = generator_from_spec(spec)(np.random.default_rng(0))  # a window or team too large fails here
            observation.check_fits(grid.free.shape, int(grid.free.sum()))
        budget_clock(self.budget_clock)  # an unknown clock fails here
        if self.init_from is not None:
            self.initial_actor()  # a missing or mismatched model fails here, before any episode

    def _check_sensing(self) -> None:
        """The sensing radii are ints >= 1 given outside the observation keywords, without a second teacher."""
        for radius in self.sensing_radii:
            if isinstance(radius, bool) or not isinstance(radius, int) or radius < 1:
                raise ValueError(f"sensing_radii must be integers >= 1 (the teachers need to sense), got {radius!r}")
        for name in ("sensing_radius", "shared_map"):
            if name in self.observation or name in self.env_kwargs:
                raise ValueError(f"give the sensing radii as sensing_radii, not as the {name} keyword")
        if self.sensing_radii and self.second_teacher is not None:
            raise ValueError("a second teacher is not available on sensed maps (sensing_radii)")

    def run_observation(self) -> dict[str, Any]:
        """The observation keywords of the run's env: :attr:`observation`, with the first sensing radius."""
        return {**self.observation, **({"sensing_radius": self.sensing_radii[0]} if self.sensing_radii else {})}

    def observation_settings(self) -> dict[str, Any]:
        """Every observation keyword of the run's env (as stored in its model)."""
        return observation_settings(EnvConfig(**self.run_observation()))

    def initial_actor(self) -> Actor:
        """The actor the run starts from: :attr:`init_from`'s, or a fresh one of :attr:`arch`."""
        if self.init_from is None:
            settings = EnvConfig(generator=self.families[0], n_robots=self.robot_counts[0], **self.run_observation())
            core = CoverageCore(settings)
            return Actor((core.n_channels, core.window, core.window), self.arch)
        meta, actor, _ = read_model(self.init_from)
        if not same_observations(meta["observation"], self.observation_settings()):  # later keywords filled in
            raise ValueError(
                f"init_from {str(self.init_from)!r} was trained with the observation {meta['observation']}, "
                f"not this run's {self.observation_settings()}"
            )
        return actor

    def episode_list(self, count: int, first: int) -> list[tuple[str, int, int]]:
        """``count`` ``(family, robots, seed)`` episodes cycling through the mixture, seeds from
        ``first``; with :attr:`sensing_radii` the families are ``sensed-R:FAMILY``, every family
        and robot count at each radius in turn."""
        combos = [
            (sensed_entry(family, radius), n)
            for radius in (self.sensing_radii or (None,))
            for family in self.families
            for n in self.robot_counts
        ]
        return [(*combos[i % len(combos)], first + i) for i in range(count)]


def round_model_path(out: Path, index: int) -> Path:
    """Where :attr:`DaggerConfig.keep_rounds` saves the actor after round ``index``."""
    return Path(out) / f"round-{index}.zip"


def collect_mixture(
    config: DaggerConfig, episodes: Sequence[tuple[str, int, int]], student: Any | None = None
) -> Dataset:
    """The teacher-labelled robot-steps of ``episodes`` (student-driven when ``student`` is given)."""
    groups: dict[tuple[str, int], list[int]] = {}
    for family, n, seed in episodes:
        groups.setdefault((family, n), []).append(seed)
    options = {"max_replans": config.max_replans} if config.teacher == "replan" else {}
    parts = []
    for (entry, n), seeds in groups.items():
        radius, family = split_sensed(entry)
        sensing = {} if radius is None else {"sensing_radius": radius}
        kwargs = {**config.env_kwargs, **config.observation, **sensing}
        source = MapSource("generator", family)
        parts.append(collect(config.teacher, source, n, seeds, kwargs, student=student, teacher_options=options))
    return Dataset.concatenate(parts)


def fit_actor(
    actor: Actor,
    data: Dataset,
    epochs: int,
    *,
    batch_size: int,
    learning_rate: float,
    seed: int,
    weights: np.ndarray | None = None,
) -> list[dict[str, float]]:
    """Masked cross-entropy of the teacher's actions; per epoch mean ``loss`` and ``accuracy``.

    ``weights`` (one per robot-step, ``None``: all 1) weigh each robot-step's cross-entropy: a
    batch's loss is their weighted mean.
    """
    if weights is not None:
        weights = np.asarray(weights, dtype=np.float32)
        if weights.shape != (len(data),) or not np.all(np.isfinite(weights)) or np.any(weights < 0):
            raise ValueError(f"weights must be {len(data)} finite non-negative numbers, one per robot-step")
    optimizer = torch.optim.Adam(actor.parameters(), lr=learning_rate)
    rng = np.random.default_rng(seed)
    actor.train()
    history = []
    for _ in range(epochs):
        order = rng.permutation(len(data))
        loss_sum = correct = 0.0
        for start in range(0, len(order), batch_size):
            idx = np.sort(order[start : start + batch_size])
            obs = torch.as_tensor(data.observations[idx].astype(np.float32))
            masks = torch.as_tensor(data.masks[idx])
            actions = torch.as_tensor(data.actions[idx])
            logits = actor(obs, masks)
            if weights is None:
                loss = torch.nn.functional.cross_entropy(logits, actions)
            else:
                batch_weights = torch.as_tensor(weights[idx])
                losses = torch.nn.functional.cross_entropy(logits, actions, reduction="none")
                loss = (losses * batch_weights).sum() / batch_weights.sum().clamp_min(1e-12)
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(actor.parameters(), 1.0)
            optimizer.step()
            loss_sum += loss.item() * len(idx)
            correct += float((logits.argmax(dim=1) == actions).sum())
        history.append({"loss": loss_sum / len(order), "accuracy": correct / len(order)})
    actor.eval()
    return history


def _subsample(data: Dataset, limit: int, rng: np.random.Generator) -> Dataset:
    if len(data) <= limit:
        return data
    keep = np.sort(rng.choice(len(data), limit, replace=False))
    return Dataset(
        data.observations[keep], data.actions[keep], data.masks[keep], data.returns[keep], data.episodes, data.coverage
    )


def curve_point(config: DaggerConfig, policy: MAPPOPolicy) -> dict[str, float]:
    """The student (most likely actions) and greedy on the learning-curve episodes: the student's
    completion share, mean coverage and mean makespan over greedy's (per episode)."""
    episodes = [
        (sensed_entry(f"gen:{family}", radius), n, CURVE_SEEDS + i)
        for radius in (config.sensing_radii or (None,))
        for family in config.families
        for n in config.robot_counts
        for i in range(config.curve_episodes)
    ]
    rows = evaluate_episodes([policy, "greedy"], episodes, {**config.env_kwargs})
    greedy = {(r["map"], r["robots"], r["seed"]): r for r in rows if r["policy"] == "greedy"}
    mine = [r for r in rows if r["policy"] != "greedy"]
    ratios = [r["makespan"] / greedy[(r["map"], r["robots"], r["seed"])]["makespan"] for r in mine]
    return {
        "complete": float(np.mean([r["coverage_rate"] >= 1.0 for r in mine])),
        "coverage": float(np.mean([r["coverage_rate"] for r in mine])),
        "over_greedy": float(np.mean(ratios)),
    }


@dataclass
class _Run:
    """The state of one :func:`train_dagger` run between its stages."""

    config: DaggerConfig
    actor: Actor
    observation: dict[str, Any]
    data: Dataset | None = None
    second: Dataset | None = None
    background: BackgroundEpisodes | None = None
    next_seed: int = 0
    rows: list[dict[str, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._budget = Budget(self.config.budget_clock, None)  # the rounds' own rule checks the minutes
        self._fit_speed = 0.0

    def minutes(self) -> float:
        """Minutes since the start on the run's budget clock."""
        return self._budget.seconds() / 60

    def wall_minutes(self) -> float:
        """Wall-clock minutes since the start (recorded beside the budget clock's)."""
        return self._budget.wall_minutes()

    def next_round_minutes(self) -> float:
        """The expected duration of the next DAgger round: the last round's, grown by as much as
        the last DAgger round grew over the one before (the aggregated data, and with it the
        fitting, grows every round); round 0 alone before the first DAgger round."""
        ends = [0.0] + [row["minutes_with_curve"] for row in self.rows]
        durations = np.diff(ends)
        if len(durations) < 3:
            return float(durations[-1])
        return float(durations[-1] + max(0.0, durations[-1] - durations[-2]))

    def policy(self) -> MAPPOPolicy:
        """The student as it is scored: most likely actions, its own observations."""
        return MAPPOPolicy(self.actor, self.observation, name="student")

    def driver(self) -> EnvObservationStudent:
        """The student as it drives a DAgger round: sampled actions, the env's observations."""
        return EnvObservationStudent(self.actor, self.observation, name="student", deterministic=False)

    def round(self, index: int, student: MAPPOPolicy | None, count: int, epochs: int) -> None:
        """Collect ``count`` episodes, aggregate, refit, record a progress row."""
        config = self.config
        fresh = collect_mixture(config, config.episode_list(count, self.next_seed), student)
        self.next_seed += count
        data = fresh if self.data is None else Dataset.concatenate([self.data, fresh])
        self.data = _subsample(data, config.max_samples, np.random.default_rng(config.seed + index))
        if self.background is not None:
            self.add_second(self.background.take())
        self.fit_and_record(index, epochs, fresh.coverage)

    def add_second(self, part: Dataset | None) -> None:
        """Add the second teacher's finished episodes (kept whole: not subsampled)."""
        if part is not None:
            self.second = part if self.second is None else Dataset.concatenate([self.second, part])

    def final_round(self, index: int) -> None:
        """Stop the second teacher, take its last episodes, refit on all the data for
        ``final_n_epochs`` (a progress row like a round's, its driver coverage the second
        teacher's episodes', NaN when it finished none)."""
        if self.background is not None:  # a final fit waits for the second teacher's first episode if need be
            self.add_second(self.background.stop(wait_for_one=self.config.final_n_epochs > 0))
            self.background = None
        if self.config.final_n_epochs:
            coverage = self.second.coverage if self.second is not None else float("nan")
            self.fit_and_record(index, self.config.final_n_epochs, coverage, final=True)

    def training_data(self) -> tuple[Dataset, np.ndarray | None]:
        """The data the actor is fitted on and the robot-steps' weights (``None``: all 1)."""
        assert self.data is not None
        if self.second is None:
            return self.data, None
        weights = np.concatenate(
            [np.ones(len(self.data), np.float32), np.full(len(self.second), self.config.second_weight, np.float32)]
        )
        return Dataset.concatenate([self.data, self.second]), weights

    def fit_seconds(self, epochs: int) -> float:
        """The expected seconds of ``epochs`` passes over today's data (both teachers'), at the
        last fit's speed per robot-step and pass (0 before any fit)."""
        samples = (0 if self.data is None else len(self.data)) + (0 if self.second is None else len(self.second))
        return epochs * samples * self._fit_speed

    def fit_and_record(self, index: int, epochs: int, driver_coverage: float, final: bool = False) -> None:
        """Refit the actor on the training data, score it on the curve episodes, record a row."""
        config = self.config
        data, weights = self.training_data()
        start = self._budget.seconds()
        fits = fit_actor(
            self.actor,
            data,
            epochs,
            batch_size=config.batch_size,
            learning_rate=config.learning_rate,
            seed=config.seed + index,
            weights=weights,
        )
        self._fit_speed = (self._budget.seconds() - start) / max(1, epochs * len(data))
        if self.background is not None and config.second_driver != "teacher":
            self.background.publish(self.actor, self.observation)
        row = {
            "round": float(index),
            "minutes": self.minutes(),
            "samples": float(len(data)),
            "driver_coverage": driver_coverage,
            "loss": fits[-1]["loss"],
            "accuracy": fits[-1]["accuracy"],
        }
        if config.second_teacher is not None:
            row["second_samples"] = float(0 if self.second is None else len(self.second))
            row["final"] = float(final)
        if config.curve_episodes:
            row.update({f"curve_{k}": v for k, v in curve_point(config, self.policy()).items()})
        row["minutes_with_curve"] = self.minutes()
        row["wall_minutes_with_curve"] = self.wall_minutes()
        self.rows.append(row)
        if config.keep_rounds:
            save_model(round_model_path(config.out, index), self.actor, self.observation, info={"round": index})
        print(", ".join(f"{k} {v:.3f}" for k, v in row.items()), flush=True)


def _write_progress(rows: list[dict[str, float]], out: Path) -> Path:
    path = out / "progress.csv"
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def plot_curve(rows: list[dict[str, float]], path: Path, title: str) -> Path | None:
    """The student's completion and makespan over greedy's on the curve episodes, per round."""
    if not rows or "curve_complete" not in rows[0]:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rounds = [int(r["round"]) for r in rows]
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.4))
    left.plot(rounds, [100 * r["curve_complete"] for r in rows], marker="o")
    left.set_ylabel("complete % (curve episodes)")
    left.set_ylim(0, 102)
    right.plot(rounds, [r["curve_over_greedy"] for r in rows], marker="o", color="tab:orange")
    right.axhline(1.0, color="grey", linestyle="--", linewidth=1)
    right.set_ylabel("makespan / greedy's (mean)")
    for ax in (left, right):
        ax.set_xlabel("round (0: teacher data; then DAgger)")
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def train_dagger(config: DaggerConfig) -> dict[str, Any]:
    """Teacher data, then DAgger rounds while the budget lasts; save the actor as a MAPPO zip.

    Returns:
        ``model`` (the zip's path), ``rows`` (one progress row per round), ``minutes`` (on the
        budget clock), ``wall_minutes``, ``samples``.
    """
    torch.manual_seed(config.seed)
    config.out.mkdir(parents=True, exist_ok=True)
    actor = config.initial_actor()
    run = _Run(config, actor, config.observation_settings())
    run.next_seed = DAGGER_SEED_OFFSET + SEED_STRIDE * config.seed
    if config.second_teacher is not None:
        run.background = BackgroundEpisodes(
            config.second_teacher,
            [(family, n) for family in config.families for n in config.robot_counts],
            run.next_seed + SECOND_SEED_OFFSET,
            {**config.env_kwargs, **config.observation},
            config.out / "second-teacher" / f"run-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}",
            driver=config.second_driver,
            teacher_options=config.second_options,
            max_steps=config.second_steps,
            max_episodes=SEED_STRIDE - SECOND_SEED_OFFSET,
        )
    try:
        run.round(0, None, config.episodes, config.n_epochs)
        budget = None if config.max_minutes is None else config.max_minutes * 60
        index = 1
        while index <= config.dagger_rounds:
            needed = run.next_round_minutes() * 60 + run.fit_seconds(config.final_n_epochs)
            if budget is not None and run.minutes() * 60 + needed > budget:
                used = f"{run.minutes():.1f} {config.budget_clock} min used"
                print(f"budget: stopping before DAgger round {index} ({used})")
                break
            run.round(index, run.driver(), config.dagger_episodes, config.dagger_n_epochs)
            index += 1
        run.final_round(index)
    finally:
        if run.background is not None:  # only after an error: final_round stopped it otherwise
            run.background.close()
    info = {"recipe": "dagger", "config": {k: str(v) for k, v in asdict(config).items()}, "progress": run.rows}
    model = save_model(config.out / "model.zip", actor, run.observation, info=info)
    _write_progress(run.rows, config.out)
    plot_curve(run.rows, config.out / "learning_curve.png", f"BC + DAgger ({config.teacher} teacher)")
    assert run.data is not None
    return {
        "model": model,
        "rows": run.rows,
        "minutes": run.minutes(),
        "wall_minutes": run.wall_minutes(),
        "samples": len(run.data),
        "second_samples": 0 if run.second is None else len(run.second),
    }
