"""Does the kernel throttle a SCHED_FIFO thread that takes a whole CPU, and for how long?

Linux lets real-time tasks use ``sched_rt_runtime_us`` of every ``sched_rt_period_us``
(by default 950 ms of each second); a CPU whose real-time tasks want more is taken
from them for the rest of the period. A real-time loop whose process needs nearly a
whole core then stops for tens of milliseconds once a second, runnable but not
running: in :mod:`elhs_lab.analysis.stalls` that is a ``preempted`` stall.

:func:`probe` measures it: a thread pinned to one CPU spins at SCHED_FIFO for
``seconds`` and records every gap of 2 ms or more in its reading of the monotonic
clock. ``python -m elhs_lab.analysis.rt_throttling`` runs it in a process of its own and prints
the JSON (``make bench`` keeps it under ``rt_throttling``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["GAP_MIN_S", "probe", "rt_limits"]

GAP_MIN_S = 0.002
"""A gap in the spinning thread's clock readings this long or longer is counted."""


def rt_limits() -> dict[str, int | None]:
    """The kernel's real-time budget: ``sched_rt_runtime_us`` of ``sched_rt_period_us``
    (-1: no throttling)."""
    out: dict[str, int | None] = {}
    for name in ("sched_rt_runtime_us", "sched_rt_period_us"):
        try:
            out[name] = int(Path(f"/proc/sys/kernel/{name}").read_text())
        except (OSError, ValueError):
            out[name] = None
    return out


def probe(seconds: float = 3.0, priority: int = 20, cpu: int | None = None) -> dict[str, Any]:
    """Spin at SCHED_FIFO ``priority`` on ``cpu`` (default: the last) for ``seconds``;
    the gaps the thread saw. Changes this process's policy and affinity: run it alone
    (``python -m elhs_lab.analysis.rt_throttling``)."""
    result: dict[str, Any] = {"seconds": seconds, "priority": priority, **rt_limits()}
    cpus = sorted(os.sched_getaffinity(0))
    target = cpus[-1] if cpu is None else cpu
    try:
        os.sched_setaffinity(0, {target})
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        result.update(fifo_permitted=False, error=str(exc))
        return result
    gaps: list[float] = []
    end = time.monotonic() + seconds
    last = time.monotonic()
    while last < end:
        now = time.monotonic()
        if now - last >= GAP_MIN_S:
            gaps.append(now - last)
        last = now
    result.update(
        fifo_permitted=True,
        cpu=target,
        gaps=len(gaps),
        gaps_per_s=len(gaps) / seconds,
        gap_ms_max=round(max(gaps) * 1e3, 2) if gaps else 0.0,
        gap_ms_median=round(statistics.median(gaps) * 1e3, 2) if gaps else 0.0,
        not_run_ms_per_s=round(sum(gaps) / seconds * 1e3, 1),
    )
    return result


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m elhs_lab.analysis.rt_throttling", description=__doc__
    )
    parser.add_argument("--seconds", type=float, default=3.0, help="how long to spin (s)")
    parser.add_argument("--priority", type=int, default=20, help="SCHED_FIFO priority (1-99)")
    args = parser.parse_args(argv)
    if not (0 < args.seconds <= 60):
        parser.error(f"--seconds = {args.seconds}: must be in (0, 60]")
    if not (1 <= args.priority <= 99):
        parser.error(f"--priority = {args.priority}: must be in [1, 99]")
    print(json.dumps(probe(args.seconds, args.priority)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
