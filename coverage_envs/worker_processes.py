"""Worker processes of a pool that leave Ctrl-C to their parent and never outlive it.

Shared by the evaluation's episode pool (:mod:`baselines.evaluation`) and the planner's walk
pool (:mod:`planners.walks.territory_pool`).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time


def start_pool_worker(parent_pid: int) -> None:
    """A pool worker's set-up: Ctrl-C is the parent's to handle (ignored here), SIGTERM kills,
    and the worker dies with its parent (:func:`die_with_parent`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(parent_pid)


def die_with_parent(parent_pid: int) -> None:
    """End this process when ``parent_pid`` (its parent) dies: ``prctl(PR_SET_PDEATHSIG,
    SIGTERM)`` on Linux, otherwise a daemon thread that polls the parent id every second."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            if libc.prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0) == 0:
                if os.getppid() != parent_pid:  # the parent died before prctl took effect
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()
