"""A costly teacher's own episodes, played in a second process while the main process trains.

A teacher that plays far better than the DAgger teacher but costs far more per label (the
rollout teacher ``greedy-rollout``: about 0.1-0.2 CPU s a team step on 16 x 16 maps, 50 x
``greedy-corridor``) cannot label the whole data set within a recipe's budget. On a machine with
two cores it can still play its own episodes on the core the (single-threaded) trainer leaves
idle: :class:`BackgroundEpisodes` starts one process that plays the teacher-driven episodes of
a mixture (cycling through families x robot counts, seeds from ``first_seed``) and writes each
finished episode's labelled robot-steps as a shard (``shard-NNNNN.npz``, written to a temporary
name and renamed, so a shard on disk is always whole). The trainer takes the shards finished so
far whenever it refits (:meth:`BackgroundEpisodes.take`) and stops the process when its budget
is spent (:meth:`BackgroundEpisodes.stop`: the episode in play is dropped).

The process ignores Ctrl-C (the trainer's to handle: it stops the process) and dies with the
trainer; an error in it is raised in the trainer at the next :meth:`~BackgroundEpisodes.take`,
with the process's traceback. The shards stay in their directory (a finished episode is kept);
a new :class:`BackgroundEpisodes` refuses a directory that already holds shards, so two runs'
episodes are never mixed.
"""

from __future__ import annotations

import multiprocessing
import os
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from train.bc import Dataset, check_max_steps

#: Seconds :meth:`BackgroundEpisodes.stop` waits at most for a first episode when asked to.
FIRST_EPISODE_SECONDS = 600.0

#: Seconds :meth:`BackgroundEpisodes.stop` waits for the process to end after it was told to,
#: before it terminates it.
STOP_SECONDS = 2.0

_FIELDS = ("observations", "actions", "masks", "returns")

#: Who drives the background episodes: the teacher; the trainer's latest student (labelled by
#: the teacher, DAgger; the teacher until the first student is published); every other episode.
DRIVERS = ("teacher", "student", "alternate")

#: The file the trainer publishes its student in (in the shards' directory).
STUDENT_FILE = "student.zip"

#: The file the process writes when it has played its ``max_episodes`` and ended.
DONE_FILE = "done.txt"


def write_shard(data: Dataset, path: Path) -> Path:
    """``data`` as one ``.npz`` shard at ``path`` (a temporary name first, then renamed)."""
    temporary = path.with_name(path.name + ".part")
    with temporary.open("wb") as handle:
        np.savez(handle, **{name: getattr(data, name) for name in _FIELDS}, coverage=np.float64(data.coverage))
    os.replace(temporary, path)
    return path


def read_shard(path: Path) -> Dataset:
    """One shard of :func:`write_shard` (one episode)."""
    with np.load(path) as shard:
        return Dataset(
            shard["observations"], shard["actions"], shard["masks"], shard["returns"], 1, float(shard["coverage"])
        )


class _LatestStudent:
    """The student the trainer last published (:meth:`BackgroundEpisodes.publish`), reloaded
    when its file changes; ``None`` before the first."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._stamp: int | None = None
        self._student: Any = None

    def get(self) -> Any:
        try:
            stamp = self.path.stat().st_mtime_ns
        except FileNotFoundError:
            return None
        if stamp != self._stamp:
            from train.mappo_policy import EnvObservationStudent, read_model

            meta, actor, _ = read_model(self.path)
            self._student = EnvObservationStudent(actor, meta["observation"], name="student", deterministic=False)
            self._stamp = stamp
        return self._student


def _play(
    teacher: str,
    mixture: Sequence[tuple[str, int]],
    first_seed: int,
    env_kwargs: dict[str, Any],
    directory: str,
    stop: Any,
    parent_pid: int,
    driver: str,
    teacher_options: dict[str, Any],
    max_steps: int | None,
    max_episodes: int | None,
) -> None:
    """The process: play the mixture's episodes, labelled by the teacher, until told to stop
    (or ``max_episodes`` are done: it writes ``DONE_FILE`` and ends)."""
    from coverage_envs.worker_processes import start_pool_worker

    start_pool_worker(parent_pid)
    import torch

    torch.set_num_threads(1)
    from train.bc import collect
    from train.vec_env import MapSource

    latest = _LatestStudent(Path(directory) / STUDENT_FILE)
    try:
        index = 0
        while not stop.is_set():
            if max_episodes is not None and index >= max_episodes:
                (Path(directory) / DONE_FILE).write_text(f"{index} episodes: the most this run's seeds allow\n")
                return
            family, n = mixture[index % len(mixture)]
            wants_student = driver == "student" or (driver == "alternate" and index % 2 == 1)
            student = latest.get() if wants_student else None
            source = MapSource("generator", family)
            data = collect(
                teacher,
                source,
                n,
                [first_seed + index],
                env_kwargs,
                student=student,
                teacher_options=teacher_options,
                max_steps=max_steps,
            )
            write_shard(data, Path(directory) / f"shard-{index:05d}.npz")
            index += 1
    except BaseException:
        (Path(directory) / "error.txt").write_text(traceback.format_exc())
        raise


class BackgroundEpisodes:
    """Teacher-driven episodes of ``teacher`` played in a second process (module docstring).

    Args:
        teacher: A name of :data:`train.teachers.TEACHERS`.
        mixture: ``(generator spec, robots)`` pairs the episodes cycle through.
        first_seed: Seed of the first episode (then one more per episode).
        env_kwargs: Env keywords of the episodes (the run's observation settings among them).
        directory: Where the shards go (created; must hold no shards yet).
        driver: One of :data:`DRIVERS`: who chooses the executed actions while the teacher labels.
        teacher_options: Keywords of the teacher (:func:`train.teachers.make_teacher`), e.g.
            ``{"min_gain": 2.0}`` for ``greedy-rollout``.
        max_steps: Label only the first this many team steps of each episode, which then ends
            (``None``: whole episodes). The rollout teacher's largest gains are its first moves.
        max_episodes: Play at most this many episodes (seeds ``first_seed`` to
            ``first_seed + max_episodes - 1``), then end (``None``: until :meth:`stop`).

    Attributes:
        episodes: Episodes taken so far; ``samples`` their robot-steps.
    """

    def __init__(
        self,
        teacher: str,
        mixture: Sequence[tuple[str, int]],
        first_seed: int,
        env_kwargs: dict[str, Any],
        directory: Path,
        driver: str = "teacher",
        teacher_options: dict[str, Any] | None = None,
        max_steps: int | None = None,
        max_episodes: int | None = None,
    ) -> None:
        from train.teachers import DAGGER_TEACHERS, TEACHERS, check_teacher_options

        if teacher not in TEACHERS:
            raise ValueError(f"unknown teacher {teacher!r}; choose from {', '.join(TEACHERS)}")
        if driver not in DRIVERS:
            raise ValueError(f"driver must be one of {', '.join(DRIVERS)}, got {driver!r}")
        if driver != "teacher" and teacher not in DAGGER_TEACHERS:
            raise ValueError(f"teacher {teacher!r} cannot label a student's states (driver {driver!r})")
        if not mixture:
            raise ValueError("the mixture of (family, robots) must not be empty")
        check_max_steps(max_steps)
        check_max_steps(max_episodes, "max_episodes", "episodes")
        teacher_options = dict(teacher_options or {})
        check_teacher_options(teacher, teacher_options)  # a bad keyword fails here, not in the process
        from coverage_envs.env_config import EnvConfig
        from train.vec_env import MapSource

        for family, n in mixture:  # a bad spec, robot count or env keyword fails here, not in the process
            source = MapSource("generator", family).env_kwargs()
            EnvConfig(**{"starts": "spread", **env_kwargs, **source, "n_robots": n})
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        if any(self.directory.glob("shard-*.npz")):
            raise FileExistsError(
                f"{self.directory} already holds episode shards of an earlier run: choose another directory "
                "(the shards of two runs are not mixed)"
            )
        pid = os.getpid()
        context = multiprocessing.get_context("spawn")  # the trainer holds torch's threads: no fork
        self._stop = context.Event()
        self._process = context.Process(
            target=_play,
            args=(
                teacher,
                list(mixture),
                int(first_seed),
                dict(env_kwargs),
                str(self.directory),
                self._stop,
                pid,
                driver,
                teacher_options,
                max_steps,
                max_episodes,
            ),
            name=f"background-{teacher}",
            daemon=True,
        )
        self._taken: set[str] = set()
        self.episodes = 0
        self.samples = 0
        self._process.start()

    def take(self) -> Dataset | None:
        """The robot-steps of the episodes finished since the last call (``None``: none yet).

        Raises:
            RuntimeError: The process failed (its traceback in the message) or ended before it
                was told to stop (killed: its exit code in the message).
        """
        error = self.directory / "error.txt"
        if error.exists():
            raise RuntimeError(f"the background teacher's process failed:\n{error.read_text()}")
        if self._ended_unexpectedly():
            raise RuntimeError(
                f"the background teacher's process ended unexpectedly (exit code {self._process.exitcode}); "
                f"the episodes it finished are in {self.directory}"
            )
        names = self._finished_names()
        if not names:
            return None
        parts = [read_shard(self.directory / name) for name in names]
        self._taken.update(names)
        data = Dataset.concatenate(parts)
        self.episodes += data.episodes
        self.samples += len(data)
        return data

    def _ended_unexpectedly(self) -> bool:
        """The process is gone though it was not told to stop and did not end at its ``max_episodes``."""
        return not self._stop.is_set() and not self._process.is_alive() and not (self.directory / DONE_FILE).exists()

    def _finished_names(self) -> list[str]:
        """The names of the shards on disk not taken yet, in episode order."""
        return sorted(p.name for p in self.directory.glob("shard-*.npz") if p.name not in self._taken)

    def publish(self, actor: Any, observation: dict[str, Any]) -> Path:
        """Make ``actor`` the student that drives the next student-driven episodes (a MAPPO zip
        written to a temporary name and renamed, so the process never reads half a file)."""
        from train.mappo_policy import save_model

        path = self.directory / STUDENT_FILE
        temporary = save_model(path.with_name(path.name + ".part"), actor, observation)
        os.replace(temporary, path)
        return path

    def stop(self, wait_for_one: bool = False) -> Dataset | None:
        """Stop the process (the episode in play is dropped) and take the episodes it finished.

        With ``wait_for_one``, when it has finished none yet, first wait (at most
        :data:`FIRST_EPISODE_SECONDS`) for its first episode, so that a fit on its data has some.
        """
        if self._ended_unexpectedly():
            self.take()  # raises: the process failed or ended before it was told to stop
        deadline = time.monotonic() + FIRST_EPISODE_SECONDS
        while wait_for_one and self.episodes == 0 and not self._finished_names() and time.monotonic() < deadline:
            if not self._process.is_alive():
                self.take()  # raises
            time.sleep(0.1)
        self._stop.set()
        self._process.join(STOP_SECONDS)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        for part in self.directory.glob("shard-*.npz.part"):
            part.unlink()
        return self.take()

    def __enter__(self) -> BackgroundEpisodes:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """End the process at once (the episode in play is dropped), taking nothing and raising
        nothing: the clean-up after an error, where :meth:`stop` would raise again."""
        if self._process.is_alive():
            self._stop.set()
            self._process.terminate()
            self._process.join()
