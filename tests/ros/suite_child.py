"""Child process of the fault tests: runs the suite with elhs_bringup.run.Suite and
kills one of its processes mid-run.

    python suite_child.py SCENARIO OUT_DIR

``kill_recorder``: lockstep run, SIGKILL the recorder 0.6 s after it reported 1000
states written, then stop the rest. ``kill_controller``: lockstep run with a 50 ms
command timeout, SIGKILL the controller once the plant reported 1000 samples, let the
plant run on until it reported 20 more timeout steps, stop everything.
Prints one line ``RESULT <json>`` (run dir, kill time) and exits 0.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from elhs_bringup.run import Suite, workspace_root
from elhs_core.paramfile import load_params_file
from elhs_core.params import from_mapping

KILL_AFTER_STATES = 1000
SAFE_STEPS_AFTER_KILL = 20


def wait_reported(suite: Suite, node: str, key: str, at_least: int, timeout_s: float) -> int:
    """Spin the orchestrator until ``node`` reports (diagnostics, every second) the
    counter ``key`` at ``at_least`` or more; the value it reported."""
    assert suite.monitor is not None
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        suite.monitor.spin(0.1)
        n = int(suite.monitor.value(node, key) or 0)
        if n >= at_least:
            return n
    raise SystemExit(f"{node} did not report {key} >= {at_least} in {timeout_s} s")


def main(scenario: str, out: Path) -> int:
    mapping = load_params_file(workspace_root() / "config" / "bench.yaml")
    mapping["loop.duration_s"] = 20.0
    mapping["controller.name"] = "pid"
    params = from_mapping(mapping)
    node_params = {"plant_sim.lockstep_timeout_s": 0.05}
    suite = Suite(params, out / scenario, "lockstep", "none", node_params)
    result: dict[str, object] = {"run_dir": str(suite.run_dir)}
    try:
        suite.start()
        suite.wait_ready()
        suite.start_plant()
        if scenario == "kill_recorder":
            # an event, not a time: the recorder says (diagnostics, every second) it
            # has written KILL_AFTER_STATES states, which a flush (every 0.5 s) must
            # then have put on disk before the kill 0.6 s later
            result["recorded_before_kill"] = wait_reported(
                suite, "recorder", "recorded /elhs/state", KILL_AFTER_STATES, 60.0
            )
            time.sleep(0.6)
            result["kill_ns"] = time.time_ns()
            suite.kill("recorder")
        elif scenario == "kill_controller":
            # events, not times (beside a CPU hog a fixed 1 s after the kill saw 2 steps):
            # the loop has run, then the plant says it stepped on the safe command
            # SAFE_STEPS_AFTER_KILL times more than before the kill (one per 50 ms)
            wait_reported(suite, "plant_sim", "seq", KILL_AFTER_STATES, 60.0)
            assert suite.monitor is not None
            before = int(suite.monitor.value("plant_sim", "timeout_steps") or 0)
            result["kill_ns"] = time.time_ns()
            suite.kill("controller")
            result["timeout_steps_reported"] = wait_reported(
                suite, "plant_sim", "timeout_steps", before + SAFE_STEPS_AFTER_KILL, 60.0
            )
        else:
            raise SystemExit(f"unknown scenario {scenario}")
        suite.stop()
        result["exit_codes"] = suite.exit_codes
    finally:
        suite.kill_all()
    print("RESULT " + json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], Path(sys.argv[2])))
