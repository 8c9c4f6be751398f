"""Every robot's walk of its territory at once; on large maps the deterministic walks in a process pool.

The walks of different territories are independent, except that the STC walks draw from the
plan's one random generator in robot order. :func:`walk_territories` therefore runs the random
walks in this process, in that order, while worker processes run the deterministic ones (the
greedy, lookahead, segment, corridor and tree walks); it then keeps each robot's fastest walk
as :func:`planners.walks.portfolio.best_walk` does. The result is the serial loop's, with any
number of workers. :func:`improve_walks` is :func:`planners.walks.portfolio.improve_walk` of
every walk, in the pool too.

The pool is used from :data:`POOL_MIN_CELLS` territory cells on (forked workers, one per core;
the environment variable ``COVERAGE_ENVS_WALK_WORKERS`` sets their number, ``0`` or ``1``:
serial), where a walk takes far longer than starting a worker.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import contextmanager

import numpy as np

from coverage_envs.grid_map import Cell
from planners.walks.portfolio import (
    RANDOM_WALKS,
    CroppedTerritory,
    Hit,
    ScoredWalk,
    WalkCache,
    WalkSettings,
    base_kinds,
    fastest,
    improve_walk,
)

#: Territory cells of one call from which the walks run in worker processes.
POOL_MIN_CELLS = 100_000
#: The environment variable that sets the number of worker processes (0 or 1: serial).
WORKERS_ENV = "COVERAGE_ENVS_WALK_WORKERS"


def pool_workers(cells: int) -> int:
    """Worker processes for walks over ``cells`` territory cells in all: 0 (serial) below
    :data:`POOL_MIN_CELLS`, without the ``fork`` start method or on one core; else
    ``COVERAGE_ENVS_WALK_WORKERS`` or the number of usable cores."""
    if cells < POOL_MIN_CELLS or "fork" not in multiprocessing.get_all_start_methods():
        return 0
    text = os.environ.get(WORKERS_ENV, "").strip()
    if text:
        if not text.isdigit():
            raise ValueError(f"{WORKERS_ENV} must be a whole number of worker processes, not {text!r}")
        workers = int(text)
    else:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return workers if workers > 1 else 0


@contextmanager
def _pool(workers: int) -> Iterator[Executor | None]:
    if workers == 0:
        yield None
        return
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        yield pool


def _deterministic_walks(cropped: CroppedTerritory, kinds: tuple[str, ...], settings: WalkSettings) -> list[Hit]:
    """The walks ``kinds`` (none of :data:`RANDOM_WALKS`) of ``cropped``: a worker's job."""
    unused = np.random.default_rng(0)  # the deterministic walks draw nothing from it
    return [settings.scored(cropped, kind, unused) for kind in kinds]


def walk_territories(
    labels: np.ndarray,
    starts: Sequence[Cell],
    rng: np.random.Generator,
    settings: WalkSettings,
    cache: WalkCache,
    *,
    kinds_for: Callable[[np.ndarray], tuple[str, ...]] | None = None,
    fast: bool = False,
) -> list[ScoredWalk]:
    """Robot ``i``'s fastest walk of its territory ``labels == i`` for every robot, of the walks
    ``kinds_for(territory)`` (default :func:`planners.walks.portfolio.base_kinds` with ``fast``):
    the same as :func:`planners.walks.portfolio.best_walk` robot by robot with ``rng`` and
    ``cache``, the deterministic walks in worker processes on large maps."""
    territories = [labels == i for i in range(len(starts))]
    kinds = [kinds_for(t) if kinds_for else base_kinds(t, fast) for t in territories]
    cropped = [CroppedTerritory.of(t, s) for t, s in zip(territories, starts, strict=True)]
    hits: list[dict[str, Hit]] = [{} for _ in starts]
    todo: list[tuple[str, ...]] = []
    for i, crop in enumerate(cropped):
        for kind in kinds[i]:
            hit = cache.get(settings.cache_key(kind, crop)) if kind not in RANDOM_WALKS else None
            if hit is not None:
                hits[i][kind] = hit
        todo.append(tuple(k for k in kinds[i] if k not in RANDOM_WALKS and k not in hits[i]))
    with _pool(pool_workers(sum(int(np.count_nonzero(c.local)) for c in cropped))) as pool:
        jobs = {}
        if pool is not None:
            jobs = {
                i: pool.submit(_deterministic_walks, cropped[i], todo[i], settings) for i, t in enumerate(todo) if t
            }
        for i, crop in enumerate(cropped):
            for kind in kinds[i]:
                if kind in RANDOM_WALKS:
                    hits[i][kind] = settings.scored(crop, kind, rng)
                elif kind not in hits[i]:
                    hit = jobs[i].result()[todo[i].index(kind)] if pool else settings.scored(crop, kind, rng)
                    hits[i][kind] = cache[settings.cache_key(kind, crop)] = hit
    return [fastest(crop, k, [h[kind] for kind in k]) for crop, k, h in zip(cropped, kinds, hits, strict=True)]


def improve_walks(walks: Sequence[ScoredWalk], settings: WalkSettings) -> list[ScoredWalk]:
    """:func:`planners.walks.portfolio.improve_walk` of each of ``walks`` with ``settings``' times,
    in worker processes on large maps (the same result)."""
    improve = functools.partial(
        improve_walk, return_to_start=settings.return_to_start, t_s=settings.t_s, t_t=settings.t_t
    )
    with _pool(pool_workers(sum(len(w.path) for w in walks))) as pool:
        if pool is None:
            return [improve(w) for w in walks]
        return list(pool.map(improve, walks))
