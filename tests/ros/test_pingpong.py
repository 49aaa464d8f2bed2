"""The transport experiment of `make bench` does what its table says: the bounded type
goes by Fast DDS data sharing only when the endpoints take their QoS from
config/fastdds_datasharing.xml (rmw_fastrtps turns it off otherwise), and the pings are
answered in each variant. Behaviour only: the round-trip times are the benchmark's."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PROFILES = ROOT / "config" / "fastdds_datasharing.xml"
MOST_ANSWERED = 900
"""Pings answered of 1000: the echo reads with the suite's control QoS (keep last 10,
the newest wins), so a stall of a process on this shared machine drops a few (a fresh
clone's run lost 29); the benchmark reports them as ``lost``."""


def _pingpong(env: dict[str, str], tmp: Path, layout: str, message: str, xml: bool) -> dict:
    env = dict(env)
    if xml:
        env["RMW_FASTRTPS_USE_QOS_FROM_XML"] = "1"
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(PROFILES)
    mod = [sys.executable, "-m", "elhs_bringup.pingpong"]
    args = ["--duration", "1", "--message", message]
    stats = tmp / "ping.json"
    echo = None
    if layout == "processes":
        echo = subprocess.Popen([*mod, "echo", *args], env=env, stdout=subprocess.DEVNULL)
    try:
        role = "ping" if echo else "both"
        ping = subprocess.run(
            [*mod, role, *args, "--ros-args", "-p", f"stats_file:={stats}"],
            env=env,
            timeout=90,
            check=False,
        )
    finally:
        if echo:
            echo.terminate()
            echo.wait(timeout=20)
    assert ping.returncode == 0
    if not echo:
        stats = tmp / "ping.pingpong_ping.json"
    return json.loads(stats.read_text())


@pytest.mark.parametrize(
    ("message", "xml", "shared"),
    [
        ("unbounded", False, False),
        ("unbounded", True, False),  # a Header's string: not bounded, no data sharing
        ("bounded", False, False),
        ("bounded", True, True),
    ],
)
def test_data_sharing_only_for_the_bounded_type_with_the_xml_profiles(
    ros_child_env: dict[str, str], tmp_path: Path, message: str, xml: bool, shared: bool
) -> None:
    data = _pingpong(ros_child_env, tmp_path, "processes", message, xml)
    assert data["pings"] == 1000 and len(data["rtt_us"]) >= MOST_ANSWERED, len(data["rtt_us"])
    assert (data["datasharing_segments"] > 0) == shared, data["datasharing_segments"]


def test_one_process_pingpong_answers_the_pings(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    data = _pingpong(ros_child_env, tmp_path, "both", "unbounded", False)
    assert data["pings"] == 1000 and len(data["rtt_us"]) >= MOST_ANSWERED, len(data["rtt_us"])
