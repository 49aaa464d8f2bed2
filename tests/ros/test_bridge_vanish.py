"""The bridge node's CAN interface vanishes under it, in real time, while armed.

``bridge_vanish_child.py`` runs the real BridgeNode (rclpy) against the bench emulator
on the loopback UDP interface and closes the socket of the node's bus under its
receive thread, as a removed USB adapter or a downed can0 does.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from suite_util import run_child

pytestmark = pytest.mark.realtime  # timing is part of what is tested: run alone

CHILD = Path(__file__).with_name("bridge_vanish_child.py")


def test_a_vanished_interface_faults_reconnects_and_stays_disarmed(
    ros_child_env: dict[str, str],
) -> None:
    # real-time priority, as the bridge's process of a real-time run has
    r, proc = run_child(CHILD, [], {**ros_child_env, "ELHS_RT_PRIORITY": "20"})
    assert r["armed"] and r["armed_after_0_5_s"], r
    # noticed at once (the receive thread's error), a fault latched: the valve safe
    assert r["noticed"] and r["noticed_after_s"] < 0.5, r
    assert r["state_after_loss"] == 2 and r["bus_state_after_loss"] == "disconnected", r
    assert "CAN bus disconnected" in r["faults_after_loss"], r
    # reopened by itself, samples again, but never armed by itself
    assert r["reconnected"] and r["reconnects"] == 1, r
    assert r["bus_state_after_reconnect"] == "active" and not r["armed_by_itself"], r
    # the DAQ side saw the silence: its output watchdog drove the valve safe
    assert r["emulator_watchdog_trips"] >= 1, r
    # one loss, one event; the operator arms again and it takes
    assert r["losses"] == 1, r
    assert r["rearmed"], r["rearm_message"]
    assert r["armed_after_rearm"], r["faults_after_rearm"]
    # logged: armed, the loss (seen first by the receive or the send side, whichever
    # the scheduling makes first), the fault, the reconnection, armed again
    log = proc.stderr + proc.stdout
    assert re.search(r"lost \((receive failed|send failed|receive thread ended)", log), log
