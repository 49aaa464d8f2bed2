"""``elhs_bringup.chain_bench`` (make bench's ``can_chain_*`` keys) runs the real
composed CAN chain armed, every sample the whole way; what it measures is make bench's
to report, not this test's (no bound on the time here)."""

from __future__ import annotations

import json
import subprocess
import sys


def test_the_chain_benchmark_runs_the_armed_chain(ros_child_env: dict[str, str]) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "elhs_bringup.chain_bench", "--samples", "300"],
        env=ros_child_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    r = json.loads([ln for ln in done.stdout.splitlines() if ln.startswith("{")][-1])
    assert r["armed"] is True and r["faults"] == [], r
    assert r["cpu_us_per_sample"] > 0 and r["subscribers"] == 0, r
