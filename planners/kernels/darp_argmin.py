"""DARP's assignment step (:func:`planners.paper.darp._darp_loop`, eqs. 2 and 12), compiled.

``argmin_i E_i`` per cell with ``E_i = dist_i * m_i * C_i * (1 + p * noise_i)`` (or ``dist_i +
b_i`` in the balanced split), in one pass over the arrays instead of numpy's temporaries: the
same float operations in the same order as the numpy expressions, and numpy's ``argmin`` rule
(the first minimum; a NaN counts as the minimum, its first one wins).
"""

from __future__ import annotations

import numpy as np

from planners.kernels.jit import kernel


@kernel
def scaled_argmin(
    dist: np.ndarray, m: np.ndarray, conn: np.ndarray, noise: np.ndarray, perturbation: float
) -> np.ndarray:
    """``argmin(dist * m[:, None] * conn * (1.0 + perturbation * noise), axis=0)``; no noise
    factor with ``perturbation == 0``."""
    n, cells = dist.shape
    best = np.full(cells, np.inf)
    which = np.zeros(cells, dtype=np.int64)
    noisy = perturbation > 0
    for i in range(n):
        mi = m[i]
        for j in range(cells):
            value = dist[i, j] * mi * conn[i, j]
            if noisy:
                value = value * (1.0 + perturbation * noise[i, j])
            low = best[j]
            # numpy's argmin: the first minimum, a NaN below everything (its first one).
            if value < low or (value != value and low == low):
                best[j] = value
                which[j] = i
    return which


@kernel
def shifted_argmin(dist: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """``argmin(dist + bias[:, None], axis=0)``."""
    n, cells = dist.shape
    best = np.full(cells, np.inf)
    which = np.zeros(cells, dtype=np.int64)
    for i in range(n):
        bi = bias[i]
        for j in range(cells):
            value = dist[i, j] + bi
            low = best[j]
            if value < low or (value != value and low == low):
                best[j] = value
                which[j] = i
    return which
