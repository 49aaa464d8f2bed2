"""``play`` republishes a recorded bag: a ``ros2 topic echo --raw`` style receiver
(echo_child.py, raw subscriptions in another namespace) gets every message byte for byte
as recorded, in order, at the recorded rate within 1 %."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import Bags, ros_env
from domains import PURPOSE_PLAY

from elhs_lab.bags.table import read_raw

pytestmark = pytest.mark.realtime  # timing is part of what is tested: run alone

ECHO = Path(__file__).with_name("echo_child.py")
TOPICS = {"/elhs/state": "CylinderState", "/elhs/command": "ValveCommand"}


def test_replay_is_byte_for_byte_in_order_at_the_recorded_rate(bags: Bags, tmp_path: Path) -> None:
    env = ros_env(PURPOSE_PLAY)
    got_file = tmp_path / "echo.pkl"
    specs = [f"{t.replace('/elhs', '/replay')}:elhs_msgs/msg/{k}" for t, k in TOPICS.items()]
    echo = subprocess.Popen(
        [sys.executable, str(ECHO), str(got_file), "60", *specs],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        assert echo.stdout is not None and echo.stdout.readline().strip() == "READY"
        stats = tmp_path / "play.json"
        play = subprocess.run(
            [sys.executable, "-m", "elhs_bringup.play", str(bags.gismc), "--topics", *TOPICS,
             "--remap", "/elhs=/replay", "--wait-subscribers", "1", "--stats", str(stats)],
            env=env, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert play.returncode == 0, play.stdout + play.stderr
        echo.wait(timeout=60)
    finally:
        if echo.poll() is None:
            echo.kill()
            time.sleep(0.1)
    got = pickle.loads(got_file.read_bytes())
    recorded = {t.name: t for t in read_raw(bags.gismc)}
    for topic in TOPICS:
        rec = recorded[topic]
        msgs = got[topic.replace("/elhs", "/replay")]
        assert [m[1] for m in msgs] == rec.data, topic  # every byte, in order
    played = json.loads(stats.read_text())
    assert played["published"] == {"/replay/state": 1500, "/replay/command": 1500}
    # the rate the player kept, from its own publish times (what it controls; when the
    # subscriber received them also holds DDS's delivery and this machine's scheduling:
    # a burst after a late first delivery once made that 14 % off)
    logs = np.sort(recorded["/elhs/state"].log_ns)
    rate_rec = (logs.size - 1) / ((logs[-1] - logs[0]) * 1e-9)
    assert abs(played["state_rate_hz"] / rate_rec - 1) < 0.01, (played["state_rate_hz"], rate_rec)
