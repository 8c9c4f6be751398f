"""The clock a training budget is counted on: wall-clock seconds, or the process's CPU seconds.

A recipe's budget is wall-clock on a quiet 2-core machine (``--minutes``). The trainers here are
single-threaded (one torch thread, the env copies in the same process), so on a quiet machine
one wall-clock second buys one CPU second. On a shared machine it buys less; there the ``cpu``
clock (``time.process_time``: every thread of this process, no sleeping) gives a run the same
amount of work it would get from the wall-clock budget on a dedicated core, however loaded the
machine is. The wall-clock minutes are still recorded beside it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

BUDGET_CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}


def budget_clock(kind: str) -> Callable[[], float]:
    """The seconds counter of ``kind`` (``"wall"`` or ``"cpu"``); a clear error for anything else."""
    try:
        return BUDGET_CLOCKS[kind]
    except KeyError:
        raise ValueError(f"budget clock must be one of {sorted(BUDGET_CLOCKS)}, got {kind!r}") from None


class Budget:
    """A run's budget of ``minutes`` on the clock ``kind`` (``None``: unlimited), started now;
    it also keeps the wall-clock and CPU minutes since its start."""

    def __init__(self, kind: str, minutes: float | None) -> None:
        self.kind, self.clock = kind, budget_clock(kind)
        self.start, self.wall_start, self.cpu_start = self.clock(), time.perf_counter(), time.process_time()
        self.deadline = self.start + minutes * 60 if minutes is not None else math.inf

    def left(self) -> float:
        """Seconds of the budget left."""
        return self.deadline - self.clock()

    def seconds(self) -> float:
        """Seconds spent on the budget's clock."""
        return self.clock() - self.start

    def wall_minutes(self) -> float:
        return (time.perf_counter() - self.wall_start) / 60

    def cpu_minutes(self) -> float:
        return (time.process_time() - self.cpu_start) / 60
