"""Child process of test_can_kill: a real-time run over CAN (the suite's own processes:
emulator, critical path with the bridge, recorder) with a node on the bus that times
every frame, then ``kill -9`` of the bridge's process or of the emulator while armed.

    python can_kill_child.py OUT_DIR bridge|emulator

What the bus shows is the deadline: after the bridge dies, its last valve frame and
the emulated DAQ's output at 0 V (its truth file, on the same monotonic clock); after
the emulator dies, its last sensor frame and the bridge's first frame with ``Enable``
0. Prints ``RESULT <json>``.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from can_campaign_child import HEADER, Relay, on_the_bus

from elhs_bringup.run import DEFAULT_RT_PRIORITY, Suite, workspace_root
from elhs_core.paramfile import load_params_file
from elhs_core.params import from_mapping
from elhs_daq_bridge.frames import SENSORS_A, SENSORS_B, SETPOINT

DURATION_S = 6.0
KILL_AFTER_SAMPLES = 2500  # armed and stepping for 2.5 s
# the bridge's watchdogs for this run (see test_can_kill): the deadlines are measured
# against these
TIMEOUTS = {"bridge.sensor_timeout_s": 0.05, "bridge.command_timeout_s": 0.05}


class Timer(Relay):
    """Relays, and keeps when each sensor sample and each valve frame passed."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.sensor_t: list[tuple[int, float]] = []  # (SampleSeq, t) of each B frame
        self.valve: list[tuple[float, int, float]] = []  # (t, Enable, setpoint V)
        self.seq = 0

    def observe(self, packet: bytes, now: float) -> None:
        frame_id, _, dlc = HEADER.unpack_from(packet)
        decoded = self.codec.decode(frame_id, packet[HEADER.size : HEADER.size + dlc])
        if decoded is not None and decoded[0] in (SENSORS_A, SENSORS_B):
            self.seq = int(decoded[1]["SampleSeq"])
            if decoded[0] == SENSORS_B:
                self.sensor_t.append((self.seq, now))

    def observe_back(self, packet: bytes, now: float) -> None:
        frame_id, _, dlc = HEADER.unpack_from(packet)
        decoded = self.codec.decode(frame_id, packet[HEADER.size : HEADER.size + dlc])
        if decoded is not None and decoded[0] == SETPOINT:
            sig = decoded[1]
            self.valve.append((now, int(sig["Enable"]), float(sig["SetpointVoltage"])))


def main(out: Path, victim: str) -> int:
    mapping = load_params_file(workspace_root() / "config" / "bench.yaml")
    mapping["loop.duration_s"] = DURATION_S
    params = from_mapping(mapping)
    suite = Suite(
        params,
        out / "kill",
        "realtime",
        "all",
        dict(TIMEOUTS),
        rt_priority=DEFAULT_RT_PRIORITY,
        plant="emulator",
    )
    # the relay in the frames' path at the critical path's priority: at normal
    # priority, beside the run's processes at SCHED_FIFO, it held frames back 50 ms
    timer = on_the_bus(suite, Timer, DEFAULT_RT_PRIORITY)
    result: dict[str, Any] = {"run_dir": str(suite.run_dir), "victim": victim}
    try:
        suite.start()
        suite.wait_ready()
        suite.start_plant()
        assert suite.monitor is not None
        armed_at = len(timer.sensor_t)
        end = time.monotonic() + 60.0
        while len(timer.sensor_t) < armed_at + KILL_AFTER_SAMPLES:
            assert time.monotonic() < end, "the run did not step"
            suite.monitor.spin(0.02)
        prog = "critical_path_can" if victim == "bridge" else "emulator"
        killed_t = time.monotonic()
        os.kill(suite.procs[prog].pid, signal.SIGKILL)
        result["killed_t"] = killed_t
        result["state_before_kill"] = suite.monitor.value("daq_bridge", "bridge state")
        time.sleep(1.0)  # what follows the kill, on the bus
        suite.stop()
        result["exit_codes"] = suite.exit_codes
    finally:
        suite.kill_all()
        timer.stop.set()
    result["sensor_t"] = timer.sensor_t
    result["valve"] = timer.valve
    print("RESULT " + json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]), sys.argv[2]))
