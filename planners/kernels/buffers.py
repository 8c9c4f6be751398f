"""A growable int64 buffer for kernels whose output length is not known in advance."""

from __future__ import annotations

import numpy as np

from planners.kernels.jit import kernel


@kernel
def room(buffer: np.ndarray, used: int, more: int) -> np.ndarray:
    """``buffer`` (its first ``used`` entries kept) with room for ``more`` entries after them:
    itself, or a copy of at least twice the size."""
    if used + more <= buffer.size:
        return buffer
    bigger = np.empty(max(2 * buffer.size, used + more), dtype=np.int64)
    bigger[:used] = buffer[:used]
    return bigger
