"""The real-time throttling probe sees the kernel take the CPU from a SCHED_FIFO spinner."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from elhs_lab.analysis.rt_throttling import rt_limits

pytestmark = pytest.mark.realtime  # it spins a CPU at SCHED_FIFO: run alone


def test_a_fifo_spinner_loses_the_rest_of_each_rt_period() -> None:
    limits = rt_limits()
    runtime, period = limits["sched_rt_runtime_us"], limits["sched_rt_period_us"]
    if runtime is None or period is None or runtime < 0 or runtime >= period:
        pytest.skip(f"no real-time throttling on this kernel ({limits})")
    seconds = 2.1 * period / 1e6  # a whole period inside, wherever the spin starts
    cmd = [sys.executable, "-m", "elhs_lab.analysis.rt_throttling", "--seconds", f"{seconds:g}"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=True)
    probe = json.loads(done.stdout)
    if not probe["fifo_permitted"]:
        pytest.skip(f"SCHED_FIFO not permitted here: {probe.get('error')}")
    # at least one throttled stretch: most of what the budget leaves of a period
    lost_ms = (period - runtime) / 1e3
    assert probe["gaps"] >= 1, probe
    assert probe["gap_ms_max"] >= 0.5 * lost_ms, probe
