"""Stalls of the real-time loop told apart: the host's steal, another task, the suite's
own code, or a sleep; and the run's exit status built from them."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from typing import Any

import pytest

from elhs_lab.analysis.stalls import (
    HostSampler,
    Stall,
    StallCause,
    attribute,
    host_report,
    read_steal_s,
)

PID = 4242


def _samples(steal: list[float], run_ns: list[int], wait_ns: list[int]) -> dict[str, Any]:
    """Samples at t = 0, 0.01, ... s with one CPU's cumulative steal and one thread."""
    return {
        "t": [0.01 * k for k in range(len(steal))],
        "steal_s": [[0.0, s] for s in steal],
        "threads": {str(PID): [[r, w] for r, w in zip(run_ns, wait_ns, strict=True)]},
    }


def test_steal_over_the_stall_is_the_host() -> None:
    # 100 ms with no tick (0.02 .. 0.12 s); CPU 1 stole 100 ms of it; the loop ran 1 ms
    samples = _samples(
        [0.0, 0.0, 0.0, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1],
        [0] * 14,
        [0] * 14,
    )
    (a,) = attribute([Stall(0.021, 0.121, 121, 1, 0.001)], samples, PID)
    assert a.cause is StallCause.HOST and a.cause.from_host
    assert a.steal_s == pytest.approx(0.1)
    assert a.as_dict()["timeout_steps"] == 1


def test_the_loop_running_is_the_suite_even_with_steal_beside_it() -> None:
    # the loop's own clock says it ran 80 of the 100 ms: a long callback, whatever the
    # other CPU's steal says
    samples = _samples([0.0] * 3 + [0.1] * 11, [0] * 14, [0] * 14)
    (a,) = attribute([Stall(0.021, 0.121, 121, 1, 0.08)], samples, PID)
    assert a.cause is StallCause.BUSY and not a.cause.from_host


def test_waiting_on_the_run_queue_is_preemption_and_a_sleep_is_blocked() -> None:
    wait = [0] * 3 + [60_000_000] * 11  # 60 ms runnable but not running
    samples = _samples([0.0] * 14, [0] * 14, wait)
    (a,) = attribute([Stall(0.021, 0.121, 121, 1, 0.001)], samples, PID)
    assert a.cause is StallCause.PREEMPTED and not a.cause.from_host
    (b,) = attribute(
        [Stall(0.021, 0.121, 121, 1, 0.001)], _samples([0.0] * 14, [0] * 14, [0] * 14), PID
    )
    assert b.cause is StallCause.BLOCKED


def test_a_stall_outside_the_samples_is_unknown_and_the_report_counts_it() -> None:
    samples = _samples([0.0, 0.0, 0.02], [0] * 3, [0] * 3)
    stalls = [Stall(5.0, 5.2, 5200, 1, 0.0)]
    (a,) = attribute(stalls, samples, PID)
    assert a.cause is StallCause.UNKNOWN
    report = host_report(stalls, samples, PID)
    assert report["stall_count"] == 1 and report["longest_stall_ms"] == pytest.approx(200.0)
    assert report["steal_s"] == pytest.approx(0.02)
    assert report["steal_percent"] == pytest.approx(100 * 0.02 / (0.02 * 2))


def test_read_steal_parses_proc_stat() -> None:
    text = "cpu  1 2 3 4 5 6 7 80 0 0\ncpu0 1 2 3 4 5 6 7 30 0 0\ncpu1 1 2 3 4 5 6 7 50 0 0\n"
    hz = os.sysconf("SC_CLK_TCK")
    assert read_steal_s(text) == [30 / hz, 50 / hz]
    assert len(read_steal_s()) == os.cpu_count()


def test_the_sampler_sees_a_busy_process_run() -> None:
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        sampler = HostSampler(period_s=0.005)
        sampler.watch(busy.pid)
        sampler.start()
        time.sleep(0.3)
        sampler.stop()
    finally:
        busy.kill()
        busy.wait()
    data = sampler.to_json()
    assert len(data["t"]) >= 2 and len(data["steal_s"][0]) == os.cpu_count()
    rows = [r for r in data["threads"][str(busy.pid)] if r]
    assert rows[-1][0] > rows[0][0], rows  # its run time grew between the samples
