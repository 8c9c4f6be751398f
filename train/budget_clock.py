"""The clock a training budget is counted on: wall-clock seconds, or the process's CPU seconds.

A recipe's budget is wall-clock on a quiet 2-core machine (``--minutes``). The trainers here are
single-threaded (one torch thread, the env copies in the same process), so on a quiet machine
one wall-clock second buys one CPU second. On a shared machine it buys less; there the ``cpu``
clock (``time.process_time``: every thread of this process, no sleeping) gives a run the same
amount of work it would get from the wall-clock budget on a dedicated core, however loaded the
machine is. The wall-clock minutes are still recorded beside it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

BUDGET_CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}


def budget_clock(kind: str) -> Callable[[], float]:
    """The seconds counter of ``kind`` (``"wall"`` or ``"cpu"``); a clear error for anything else."""
    try:
        return BUDGET_CLOCKS[kind]
    except KeyError:
        raise ValueError(f"budget clock must be one of {sorted(BUDGET_CLOCKS)}, got {kind!r}") from None
