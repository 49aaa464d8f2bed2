"""The bridge as a managed node: ``daq_bridge`` is a ROS 2 lifecycle node whose
transitions open the bus (configure), arm only past the pre-arm checks (activate),
disarm (deactivate), close the bus (cleanup) and end the process (shutdown); a fault
takes it back to inactive. Driven as an operator would, with the ``lifecycle``
command (the services ``ros2 lifecycle set`` calls), against the bench emulator on the
loopback UDP bus.

Not a timing test: the watchdogs are relaxed to 1 s (the bridge's receive thread went 339 ms without
handling a frame once, while a command line started beside it: seen in this test,
not yet explained), so a busy
machine cannot fault the bridge where the test expects it armed.
"""

from __future__ import annotations

from pathlib import Path

from suite_util import kill_group, run_child, start_emulator, start_node, wait_for

from elhs_bringup.run import free_port

CHILD = Path(__file__).with_name("lifecycle_child.py")


def test_the_bridge_goes_through_its_lifecycle(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    bridge_port, daq_port = free_port(), free_port()
    emulator = start_emulator(ros_child_env, tmp_path / "emulator.ready", daq_port, bridge_port)
    bridge = start_node(
        # at SCHED_FIFO as in a run (beside the emulator at FIFO and the command lines
        # starting, at normal priority it went 100 ms without handling a frame)
        {**ros_child_env, "ELHS_RT_PRIORITY": "20"},
        "elhs_daq_bridge",
        "daq_bridge",
        "-p",
        "mode:=realtime",
        "-p",
        "command_source:=operator",
        "-p",
        "bridge.interface:=udp",
        "-p",
        f"bridge.channel:={bridge_port}>{daq_port}",
        "-p",
        "bridge.configure_at_start:=false",
        "-p",
        "bridge.autostart:=false",
        "-p",
        "bridge.sensor_timeout_s:=1.0",
        "-p",
        "bridge.command_timeout_s:=1.0",
        # at 0 V (disarmed, and the 0 V the operator answers with) the emulator's rod
        # drifts onto its end stop at -2.5 mm: a soft stroke that includes it, so
        # that the second arm is not refused for the position
        "-p",
        "bridge.soft_stroke_min_m:=-0.003",
        log=tmp_path / "bridge.log",
    )
    try:
        out, _ = run_child(CHILD, [], ros_child_env, timeout_s=240.0)
        log = (tmp_path / "bridge.log").read_text()
        # unconfigured: no bus, nothing published; arming refused with its reason
        assert out["get_0"] == [0, "unconfigured [1]"], log
        assert out["states_unconfigured"] == 0
        ok, why = out["arm_unconfigured"]
        assert not ok and why.startswith("not_configured: lifecycle state unconfigured"), why
        code, text = out["activate_unconfigured"]
        assert code == 2 and "'activate': not offered by /elhs/daq_bridge" in text, text
        # configure: inactive, the sensors published, disarmed
        assert out["configure"] == [0, "Transitioning successful"], log
        assert out["get_1"] == [0, "inactive [2]"]
        assert out["inactive_state"] == 0
        # a refused activate: the transition fails with the pre-arm check that failed
        code, text = out["activate_estop"]
        assert code == 1 and text.startswith("Transitioning failed: arm refused: estop"), text
        assert out["get_2"] == [0, "inactive [2]"]
        assert out["last_transition_estop"].startswith("arm refused: estop"), out
        # ~/arm is the activate transition
        assert out["arm"] == [True, "armed"]
        assert out["get_3"] == [0, "active [3]"]
        # the command watchdog's fault: back to inactive by itself, the fault latched
        assert 0.9 < out["fault_after_s"] < 10.0, out
        assert any(f.startswith("command") for f in out["faults"]), out["faults"]
        assert out["get_4"] == [0, "inactive [2]"]
        # activate (the fault cleared by the arm), deactivate: disarmed at 0 V
        assert out["activate"] == [0, "Transitioning successful"], log
        assert out["deactivate"] == [0, "Transitioning successful"]
        assert out["command_v_deactivated"] == 0.0
        # cleanup: the bus closed; shutdown ends the process, cleanly
        assert out["cleanup"] == [0, "Transitioning successful"]
        assert out["get_5"] == [0, "unconfigured [1]"]
        assert out["states_after_cleanup"] == 0
        assert out["shutdown"] == [0, "Transitioning successful"]
        wait_for(lambda: bridge.poll() is not None, 20.0, "the bridge process to end")
        assert bridge.returncode == 0, log
    finally:
        kill_group(bridge)
        kill_group(emulator)
