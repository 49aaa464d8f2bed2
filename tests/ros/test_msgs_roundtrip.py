"""elhs_msgs/CylinderState crosses a real DDS link between two processes intact.

Two separate Python processes with rclpy (Fast DDS, LOCALHOST discovery, a domain
ID of their own): one publishes, the other receives and prints every field. The
values are chosen to catch lossy conversions: the largest uint64, float64 values
that are not exact in float32, a negative zero, and NaN for the unmeasured supply
pressure, which must arrive as NaN.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

CHILD = Path(__file__).with_name("roundtrip_child.py")
TOPIC = "/elhs_test/cylinder_state"
START_TIMEOUT_S = 20.0  # subscriber start-up (imports rclpy, creates the node)
RECEIVE_TIMEOUT_S = 20.0  # discovery + first message
PUBLISH_TIMEOUT_S = START_TIMEOUT_S + RECEIVE_TIMEOUT_S + 5.0

EXPECTED_FLAGS = {
    "FLAG_POSITION_INVALID": 1,
    "FLAG_P1_INVALID": 2,
    "FLAG_P2_INVALID": 4,
    "FLAG_SUPPLY_INVALID": 8,
    "FLAG_END_STOP": 16,
    "FLAG_SENSOR_FAULT": 32,
    "FLAG_SAFE_COMMAND_ACTIVE": 64,
    "FLAG_COMMAND_INVALID": 128,
    "FLAG_COMMAND_TIMEOUT": 256,
    "FLAG_COMMAND_REFUSED": 512,
    "FLAG_SAFE_HOLD": 1024,
}

SENT: dict[str, Any] = {
    "stamp_sec": 1_700_000_123,
    "stamp_nanosec": 999_999_999,
    "frame_id": "cylinder",
    "seq": 2**64 - 1,
    "position_m": 0.123456789012345,
    "p1_pa": 1.0e7 + 0.1,
    "p2_pa": -0.0,
    "supply_pressure_pa": math.nan,
    "valve_command_v": -9.876543210987654,
    "flags": EXPECTED_FLAGS["FLAG_SUPPLY_INVALID"] | EXPECTED_FLAGS["FLAG_SAFE_COMMAND_ACTIVE"],
}


def _stop(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def _read_line_starting(proc: subprocess.Popen[str], prefix: str, timeout_s: float) -> str:
    """Return the first stdout line of ``proc`` starting with ``prefix``."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    seen: list[str] = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:  # EOF: the child exited
            break
        seen.append(line.rstrip())
        if line.startswith(prefix):
            return line
    raise AssertionError(
        f"no {prefix!r} line from child within {timeout_s} s (exit {proc.poll()}); stdout: {seen}"
    )


def test_cylinder_state_round_trip(ros_child_env: dict[str, str]) -> None:
    sub = subprocess.Popen(
        [sys.executable, str(CHILD), "sub", TOPIC, str(RECEIVE_TIMEOUT_S)],
        env=ros_child_env,
        stdout=subprocess.PIPE,
        text=True,
    )
    pub = None
    try:
        _read_line_starting(sub, "READY", START_TIMEOUT_S)
        pub = subprocess.Popen(
            [sys.executable, str(CHILD), "pub", TOPIC, json.dumps(SENT), str(PUBLISH_TIMEOUT_S)],
            env=ros_child_env,
            stdout=subprocess.DEVNULL,
            text=True,
        )
        line = _read_line_starting(sub, "RESULT ", RECEIVE_TIMEOUT_S + 5.0)
        assert sub.wait(timeout=10) == 0
    finally:
        _stop(sub)
        if pub is not None:
            _stop(pub)

    got = json.loads(line.removeprefix("RESULT "))

    # The child really ran on this host only, in the test's own domain, on Fast DDS.
    assert got["env"] == {
        "ROS_DOMAIN_ID": ros_child_env["ROS_DOMAIN_ID"],
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    }
    assert got["rmw"] == "rmw_fastrtps_cpp"

    assert got["constants"] == EXPECTED_FLAGS
    for name in ("stamp_sec", "stamp_nanosec", "frame_id", "seq", "flags"):
        assert got[name] == SENT[name], name
    for name in ("position_m", "p1_pa", "valve_command_v"):
        assert got[name] == SENT[name], name  # bit-exact float64
    assert got["p2_pa"] == 0.0
    assert math.copysign(1.0, got["p2_pa"]) == -1.0  # sign of zero kept
    assert math.isnan(got["supply_pressure_pa"])
