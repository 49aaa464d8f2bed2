"""How a process of the 1 kHz loop asks the OS for real-time service, ROS-free: the
nodes (``elhs_ros.node``), the bench emulator (the DAQ's stand-in), the bag player.

``ELHS_RT_PRIORITY=N`` (environment, 1-99) runs the process with SCHED_FIFO priority
N, as on a real-time box; the run's orchestrator sets it for each process it starts.
"""

from __future__ import annotations

import gc
import os
import sys
from typing import Any

__all__ = [
    "MATH_THREAD_VARIABLES",
    "limit_math_threads",
    "quiet_collector",
    "realtime_priority",
    "scheduler",
    "tight_timer_slack",
]

MATH_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""What keeps a BLAS library loaded from now on to one thread (unless the user set it)."""


def limit_math_threads() -> None:
    """One thread for the BLAS libraries loaded after this call (scipy's, loaded when a
    valve model is discretised): the loop's matrices are tiny, and a pool created after
    ``ELHS_RT_PRIORITY`` would inherit SCHED_FIFO, where its workers' spin-waits starve
    the other real-time processes (the layouts ``none`` and ``control`` at SCHED_FIFO
    20 never got ready within 60 s with them)."""
    for name in MATH_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


def realtime_priority() -> None:
    """SCHED_FIFO at ``ELHS_RT_PRIORITY`` (1-99) when set: for the calling thread and
    the threads it starts from now on (call it first). Not permitted: one warning."""
    value = os.environ.get("ELHS_RT_PRIORITY", "")
    if not value or value == "0":
        return
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(value)))
    except (OSError, ValueError) as exc:
        print(f"warning: ELHS_RT_PRIORITY={value} not applied: {exc}", file=sys.stderr)


def scheduler() -> dict[str, Any]:
    """The process's scheduling policy and priority (what ELHS_RT_PRIORITY obtained)."""
    try:
        policy = os.sched_getscheduler(0)
        priority = os.sched_getparam(0).sched_priority
    except (OSError, AttributeError):
        return {"policy": "unknown", "priority": 0}
    return {"policy": "fifo" if policy == os.SCHED_FIFO else "other", "priority": priority}


def tight_timer_slack() -> None:
    """1 us timer slack for this thread (Linux default 50 us): deadlines are kept closer."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(29, 1000, 0, 0, 0)  # PR_SET_TIMERSLACK, ns
    except (OSError, AttributeError):
        pass


def quiet_collector(realtime: bool) -> None:
    """Before a 1 kHz loop: what exists now lives for the whole run, so it leaves the
    collector's full passes (``gc.freeze``); in real time the automatic collections
    are off (``gc.disable``; refcounting frees the messages and samples), since their
    pauses grow with the heap and made most of a loop's latency tail."""
    gc.collect()
    gc.freeze()
    if realtime:
        gc.disable()
