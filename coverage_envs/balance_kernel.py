"""The balance loop of :func:`coverage_envs.work_regions.balance_offsets`, compiled.

One pass per update over the robots' travel times instead of numpy's temporaries (``np.add``,
``argmin``, ``bincount`` on a robots x cells array, 21 times, at every step of a walker that is
played ahead thousands of times per team step by ``greedy-rollout``). The same float operations
in the same order as the numpy loop, and numpy's ``argmin`` rule (the first minimum; a NaN counts
as the minimum, its first one wins), so the offsets are bit-identical; the numpy loop
(:func:`~coverage_envs.work_regions.balance_offsets_numpy`) stays the reference, used when numba
is absent or ``COVERAGE_ENVS_NUMBA=0`` (:mod:`coverage_envs.jit`).
"""

from __future__ import annotations

import math

import numpy as np

from coverage_envs.jit import kernel


@kernel
def balance_offsets_kernel(times: np.ndarray, uncovered: np.ndarray, iterations: int, step: float) -> np.ndarray:
    """``(n_robots,)`` offsets of the balance loop (``iterations`` updates of ``step``) on the
    ``(n_robots, n_free)`` ``times`` and the ``(n_free,)`` bool ``uncovered``."""
    n, cells = times.shape
    offsets = np.zeros(n)
    columns = np.empty(cells, dtype=np.int64)
    m = 0
    for j in range(cells):
        if uncovered[j]:
            for i in range(n):
                if math.isfinite(times[i, j]):
                    columns[m] = j
                    m += 1
                    break
    if n < 2 or m == 0:
        return offsets
    share = m / n
    fraction = share - math.floor(share)
    evenest = max(fraction, 1.0 - fraction) if fraction != 0.0 else 0.0
    best = offsets.copy()
    best_spread = np.inf
    counts = np.zeros(n, dtype=np.int64)
    for _ in range(iterations + 1):
        counts[:] = 0
        for k in range(m):
            j = columns[k]
            low = times[0, j] + offsets[0]
            which = 0
            for i in range(1, n):
                value = times[i, j] + offsets[i]
                # numpy's argmin: the first minimum, a NaN below everything (its first one).
                if value < low or (value != value and low == low):
                    low = value
                    which = i
            counts[which] += 1
        spread = 0.0
        for i in range(n):
            spread = max(spread, abs(counts[i] - share))
        if spread < best_spread:
            best[:] = offsets
            best_spread = spread
            if spread <= evenest:
                break
        updated = np.empty(n)
        for i in range(n):
            updated[i] = offsets[i] + step * (counts[i] - share) / share
        offsets = updated
    return best
