"""Where a stall of the real-time loop came from: the host, the guest's scheduler, or the suite.

A stall is a tick of the loop that came ``stall_min_s`` or more after the one before
(the plant records each in its stats file: :func:`stalls_of`). Whether the bench PC "hiccupped" or
the suite failed is told apart by what the kernel accounted over the stall's window:

* **steal** (``/proc/stat``, per CPU): the hypervisor ran something else on the
  vCPU; nothing in the guest ran. Resolution: one USER_HZ tick (10 ms).
* the loop thread's **run time** and **run-queue wait** (``/proc/<pid>/task/<tid>/
  schedstat``, ns; steal is not counted as run time where the kernel has
  ``PARAVIRT_TIME_ACCOUNTING``, checked by :func:`steal_excluded_from_run_time`).

:class:`HostSampler` reads both every ``period_s`` in a thread of the orchestrator
(another process than the loop, so that it sees the loop stop); :func:`attribute`
names each stall's cause (:class:`StallCause`), and :func:`host_report` gives the
run's steal and stalls for its summary.
"""

from __future__ import annotations

import bisect
import enum
import gzip
import os
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "Attribution",
    "HostSampler",
    "Stall",
    "StallCause",
    "attribute",
    "host_report",
    "read_steal_s",
    "stalls_of",
    "steal_excluded_from_run_time",
]

SHARE = 0.5
"""A cause is named when its accounted time covers at least this share of the stall."""

_USER_HZ = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


class StallCause(enum.Enum):
    """Why the loop did not tick, from the kernel's accounting over the stall."""

    HOST = "host"
    """The hypervisor did not run the VM's CPU (steal time): not the suite's fault."""
    PREEMPTED = "preempted"
    """The loop thread was runnable but another task of this machine ran."""
    BUSY = "busy"
    """The loop thread itself ran: the suite's own code (GC, a long callback...)."""
    BLOCKED = "blocked"
    """The loop thread slept (I/O, a lock, a wait past its deadline): the suite."""
    UNKNOWN = "unknown"
    """No host samples cover the stall."""

    @property
    def from_host(self) -> bool:
        """The hypervisor, not the suite or this PC's load, stopped the loop."""
        return self is StallCause.HOST


@dataclass(frozen=True)
class Stall:
    """One stall of the loop: its previous tick and the late one (monotonic s)."""

    start_s: float
    end_s: float
    seq: int
    """The sample the late tick published."""
    timeout_steps: int = 0
    """1 if the late tick found the held command timed out (the valve then applied its
    safe command for that step), else 0."""
    ran_s: float | None = None
    """CPU time the loop thread ran over the stall (its own clock), s."""

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def stalls_of(plant_stats: dict[str, Any]) -> list[Stall]:
    """The stalls a plant (or bridge) recorded: ``stalls`` rows of its stats file."""
    return [
        Stall(float(a), float(b), int(seq), int(timed_out), float(ran))
        for a, b, seq, timed_out, ran in plant_stats.get("stalls") or []
    ]


def read_steal_s(text: str | None = None) -> list[float]:
    """Cumulative steal time of each CPU, s (``/proc/stat``'s ``cpuN`` lines)."""
    if text is None:
        text = Path("/proc/stat").read_text()
    out = []
    for line in text.splitlines():
        if line.startswith("cpu") and line[3:4].isdigit():
            fields = line.split()
            out.append(int(fields[8]) / _USER_HZ if len(fields) > 8 else 0.0)
    return out


def _schedstat(pid: int, tid: int) -> tuple[int, int] | None:
    try:
        run, wait, _ = Path(f"/proc/{pid}/task/{tid}/schedstat").read_text().split()
    except (OSError, ValueError):
        return None
    return int(run), int(wait)


def steal_excluded_from_run_time() -> bool | None:
    """Whether the kernel keeps steal out of a thread's run time (None: unknown)."""
    try:
        with gzip.open("/proc/config.gz", "rt") as f:
            return any(ln.strip() == "CONFIG_PARAVIRT_TIME_ACCOUNTING=y" for ln in f)
    except OSError:
        return None


@dataclass
class _Series:
    t: list[float] = field(default_factory=list)
    steal: list[list[float]] = field(default_factory=list)
    threads: dict[int, list[tuple[int, int] | None]] = field(default_factory=dict)


class HostSampler:
    """Samples steal per CPU and the watched threads' run and wait time, every ``period_s``.

    ``watch(pid)`` adds a process's main thread (the loop of every elhs node) while it
    runs; ``start``/``stop`` bracket the run. At most ``max_samples`` are kept.
    """

    def __init__(self, period_s: float = 0.01, max_samples: int = 400_000) -> None:
        self.period_s = period_s
        self.max_samples = max_samples
        self._series = _Series()
        self._watched: list[int] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def watch(self, pid: int) -> None:
        with self._lock:
            if pid not in self._watched:
                self._watched.append(pid)
                self._series.threads[pid] = [None] * len(self._series.t)

    def sample(self) -> None:
        t = time.monotonic()
        steal = read_steal_s()
        with self._lock:
            s = self._series
            if len(s.t) >= self.max_samples:
                return
            s.t.append(t)
            s.steal.append(steal)
            for pid in self._watched:
                s.threads[pid].append(_schedstat(pid, pid))

    def _loop(self) -> None:
        next_at = time.monotonic()
        while not self._stop.is_set():
            self.sample()
            next_at += self.period_s
            delay = next_at - time.monotonic()
            if delay < 0:  # the sampler itself was stalled: keep the period, skip
                next_at = time.monotonic()
                delay = 0.0
            self._stop.wait(delay)

    @property
    def running(self) -> bool:
        return self._thread is not None and not self._stop.is_set()

    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="host-sampler", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.sample()

    def to_json(self) -> dict[str, Any]:
        """The samples (what ``attribute`` and ``host_report`` read)."""
        with self._lock:
            s = self._series
            return {
                "period_s": self.period_s,
                "t": list(s.t),
                "steal_s": [list(v) for v in s.steal],
                "threads": {
                    str(pid): [list(v) if v else None for v in rows]
                    for pid, rows in s.threads.items()
                },
                "steal_excluded_from_run_time": steal_excluded_from_run_time(),
            }


@dataclass(frozen=True)
class Attribution:
    stall: Stall
    cause: StallCause
    steal_s: float
    """Largest steal of one CPU over the window."""
    run_s: float | None
    wait_s: float | None
    window_s: float
    """The sampled window that covers the stall (at least its duration)."""

    def as_dict(self) -> dict[str, Any]:
        return {
            "at_seq": self.stall.seq,
            "duration_ms": round(1e3 * self.stall.duration_s, 2),
            "cause": self.cause.value,
            "steal_ms": round(1e3 * self.steal_s, 1),
            "loop_ran_ms": None if self.run_s is None else round(1e3 * self.run_s, 2),
            "loop_waited_ms": None if self.wait_s is None else round(1e3 * self.wait_s, 2),
            "window_ms": round(1e3 * self.window_s, 1),
            "timeout_steps": self.stall.timeout_steps,
        }


def _bracket(t: Sequence[float], start: float, end: float) -> tuple[int, int] | None:
    """Indices of the last sample at or before ``start`` and the first at or after ``end``."""
    i = bisect.bisect_right(t, start) - 1
    j = bisect.bisect_left(t, end)
    if i < 0 or j >= len(t):
        return None
    return i, j


def attribute(
    stalls: Iterable[Stall], samples: dict[str, Any], loop_pid: int | None
) -> list[Attribution]:
    """Each stall with its cause, from the host samples over its window.

    What the loop thread ran is its own CPU clock over the stall (``Stall.ran_s``);
    steal and the thread's run-queue wait come from the samples that bracket the
    stall (``loop_pid``'s main thread; steal counts whole USER_HZ ticks, so a window's
    steal may exceed the stall by up to a tick). The first cause that covers
    :data:`SHARE` of the stall is named, in the order busy, host, preempted; a stall
    none of them covers is the loop thread sleeping (blocked).
    """
    t: list[float] = samples.get("t") or []
    steal: list[list[float]] = samples.get("steal_s") or []
    rows = (samples.get("threads") or {}).get(str(loop_pid)) if loop_pid else None
    out = []
    for stall in stalls:
        d = stall.duration_s
        run_s = stall.ran_s
        b = _bracket(t, stall.start_s, stall.end_s)
        if b is None:
            cause = StallCause.BUSY if run_s is not None and run_s >= SHARE * d else None
            out.append(Attribution(stall, cause or StallCause.UNKNOWN, 0.0, run_s, None, 0.0))
            continue
        i, j = b
        stolen = max((b2 - a for a, b2 in zip(steal[i], steal[j], strict=False)), default=0.0)
        wait_s = None
        if rows and rows[i] and rows[j]:
            wait_s = (rows[j][1] - rows[i][1]) * 1e-9
            if run_s is None:
                run_s = (rows[j][0] - rows[i][0]) * 1e-9
        if run_s is not None and run_s >= SHARE * d:
            cause = StallCause.BUSY
        elif stolen >= SHARE * d:
            cause = StallCause.HOST
        elif wait_s is not None and wait_s >= SHARE * d:
            cause = StallCause.PREEMPTED
        elif run_s is None:
            cause = StallCause.UNKNOWN
        else:
            cause = StallCause.BLOCKED
        out.append(Attribution(stall, cause, stolen, run_s, wait_s, t[j] - t[i]))
    return out


def host_report(
    stalls: Sequence[Stall],
    samples: dict[str, Any],
    loop_pid: int | None,
    command_timeout_s: float | None = None,
) -> dict[str, Any]:
    """The run's host steal and its stalls with their causes (the summary's ``host``).

    ``command_timeout_s``: the valve side's timeout; a stall at least this long would
    have let a DAQ on a rig apply its safe command (``beyond_timeout``)."""
    t = samples.get("t") or []
    steal = samples.get("steal_s") or []
    total = 0.0
    if len(t) >= 2:
        total = sum(b - a for a, b in zip(steal[0], steal[-1], strict=False))
    wall = (t[-1] - t[0]) if len(t) >= 2 else 0.0
    n_cpu = len(steal[0]) if steal else 0
    found = attribute(stalls, samples, loop_pid)
    return {
        "steal_s": round(total, 3),
        "steal_percent": round(100.0 * total / (wall * n_cpu), 3) if wall and n_cpu else None,
        "sampled_s": round(wall, 3),
        "stalls": [
            {
                **a.as_dict(),
                "beyond_timeout": command_timeout_s is not None
                and a.stall.duration_s >= command_timeout_s,
            }
            for a in found
        ],
        "command_timeout_s": command_timeout_s,
        "stall_count": len(found),
        "longest_stall_ms": round(max((1e3 * s.duration_s for s in stalls), default=0.0), 2),
        "steal_excluded_from_run_time": samples.get("steal_excluded_from_run_time"),
    }
