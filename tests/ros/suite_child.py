"""Child process of the fault tests: runs the suite with elhs_bringup.run.Suite and
kills one of its processes mid-run.

    python suite_child.py SCENARIO OUT_DIR

``kill_recorder``: lockstep run, SIGKILL the recorder 0.6 s after it reported 1000
states written, then stop the rest. ``kill_controller``: lockstep run with a 50 ms
command timeout, SIGKILL the controller 1 s after the start, let the plant run on for
1 s, stop everything.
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


def wait_recorded(suite: Suite, states: int, timeout_s: float) -> int:
    """Spin the orchestrator until the recorder reports ``states`` state messages
    written; the count it reported."""
    assert suite.monitor is not None
    end = time.monotonic() + timeout_s
    key = "recorded /elhs/state"
    while time.monotonic() < end:
        suite.monitor.spin(0.1)
        n = int(suite.monitor.value("recorder", key) or 0)
        if n >= states:
            return n
    raise SystemExit(f"the recorder did not report {states} states in {timeout_s} s")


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
            result["recorded_before_kill"] = wait_recorded(suite, KILL_AFTER_STATES, 60.0)
            time.sleep(0.6)
            result["kill_ns"] = time.time_ns()
            suite.kill("recorder")
        elif scenario == "kill_controller":
            time.sleep(1.0)
            result["kill_ns"] = time.time_ns()
            suite.kill("controller")
            time.sleep(1.0)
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
