"""A node process starts no BLAS thread pool: at SCHED_FIFO its spinning workers starve
the other real-time processes (the layouts none and control never got ready)."""

from __future__ import annotations

import subprocess
import sys

CHILD = """
import os
from elhs_core.realtime import MATH_THREAD_VARIABLES, limit_math_threads
for name in MATH_THREAD_VARIABLES:
    os.environ.pop(name, None)
limit_math_threads()
before = len(os.listdir("/proc/self/task"))
from elhs_core.valve import second_order_zoh  # loads scipy.linalg (its own OpenBLAS)
second_order_zoh(300.0, 0.7, 1e-3)
print(before, len(os.listdir("/proc/self/task")))
"""


def test_the_valve_model_discretised_in_a_node_process_adds_no_thread(
    ros_child_env: dict[str, str],
) -> None:
    env = {k: v for k, v in ros_child_env.items() if not k.endswith("_NUM_THREADS")}
    done = subprocess.run(
        [sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    before, after = (int(v) for v in done.stdout.split())
    assert after == before, f"{after - before} threads started by the BLAS library"
