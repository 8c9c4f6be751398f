"""Whether the compiled kernels are used, and the decorator that compiles them (the planner's walks,
:mod:`planners.kernels`, through its re-export :mod:`planners.kernels.jit`, and the env package's
:mod:`coverage_envs.balance_kernel`).

The kernels are used when numba can be imported and the environment variable
``COVERAGE_ENVS_NUMBA`` is not ``0`` (read at each call, so tests can switch paths). Without
numba, :func:`kernel` returns the function itself: the kernels stay importable (and run, slowly,
as plain Python), but the walks never call them then. Compiled code is cached next to the module
(``cache=True``); where that directory (and numba's user-wide fallback) is not writable, the
kernel is compiled in memory at its first call instead.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

#: The environment variable that switches the kernels off (``0``) or on (anything else).
NUMBA_ENV = "COVERAGE_ENVS_NUMBA"

try:
    import numba
except ImportError:  # pragma: no cover - numba is an optional extra
    numba = None  # type: ignore[assignment]

F = TypeVar("F", bound=Callable[..., Any])


def available() -> bool:
    """Whether numba can be imported."""
    return numba is not None


def enabled() -> bool:
    """Whether the walks use the compiled kernels: numba importable and ``COVERAGE_ENVS_NUMBA``
    not ``0``."""
    return numba is not None and os.environ.get(NUMBA_ENV, "").strip() != "0"


def kernel(function: F) -> F:
    """``function`` compiled in nopython mode (cached on disk where possible); without numba,
    ``function`` itself."""
    if numba is None:
        return function
    try:
        return numba.njit(cache=True, nogil=True)(function)  # type: ignore[return-value]
    except (RuntimeError, OSError):  # no writable cache directory: numba refuses cache=True
        return numba.njit(cache=False, nogil=True)(function)  # type: ignore[return-value]
