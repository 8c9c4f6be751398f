"""Whether the compiled kernels are used, and the decorator that compiles them: the planner's
name for :mod:`coverage_envs.jit` (which the env package's own kernels use too, as it may not
import :mod:`planners`)."""

from __future__ import annotations

from coverage_envs.jit import NUMBA_ENV, F, available, enabled, kernel, numba

__all__ = ["NUMBA_ENV", "F", "available", "enabled", "kernel", "numba"]
