"""Child process of test_bridge_vanish: the real BridgeNode (rclpy) against the bench
emulator (the core's plant behind the DBC frames) on the loopback UDP interface, in
real time, whose interface then vanishes under the running node.

    python bridge_vanish_child.py

The node is armed through its own service handler; each sample it publishes is
answered with 0 V by a direct call (as the composed controller does). Then the socket
of the node's bus is closed under its receive thread (as a removed adapter or a downed
can0). Prints one line ``RESULT <json>``: what the node reported at each phase.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

import can
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

from elhs_core.node_params import BridgeParams
from elhs_core.paramfile import load_params_file
from elhs_core.params import from_mapping
from elhs_core.realtime import limit_math_threads, realtime_priority
from elhs_daq_bridge.arming import Refusal
from elhs_daq_bridge.bridge_core import ARMED
from elhs_daq_bridge.bridge_node import BridgeNode
from elhs_daq_bridge.emulator import Emulator
from elhs_daq_bridge.udp_bus import LoopbackUdpBus
from elhs_msgs.msg import ValveCommand
from elhs_ros.node import prepare_loop

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> int:
    # as the bridge's and the emulator's processes of a real-time run do (spin_nodes):
    # SCHED_FIFO when the test's environment sets ELHS_RT_PRIORITY, before any thread
    # starts so that all inherit it (beside a CPU hog at normal priority, at normal
    # priority itself, this process once went 300 ms without a sensor frame handled)
    limit_math_threads()
    realtime_priority()
    here, there = _free_port(), _free_port()
    params = from_mapping(load_params_file(ROOT / "config" / "bench.yaml"))
    emu_bus = LoopbackUdpBus(f"{there}>{here}")
    emu = Emulator(emu_bus, params, BridgeParams(), lockstep=False, steps=10**6)
    emu_notifier = can.Notifier(emu_bus, [emu.on_message])
    emu_stop = threading.Event()
    emu_thread = threading.Thread(target=emu.run, args=(emu_stop,), daemon=True)
    emu_thread.start()
    rclpy.init(
        args=[
            "--ros-args",
            "-r",
            "__ns:=/elhs",
            "--params-file",
            str(ROOT / "config" / "bench.yaml"),
            "--params-file",
            str(ROOT / "config" / "nodes.yaml"),
            "-p",
            "mode:=realtime",
            "-p",
            "bridge.interface:=udp",
            "-p",
            f"bridge.channel:={here}>{there}",
            "-p",
            "bridge.reconnect_period_s:=0.2",
            # the emulator, the bridge and this loop share one Python process here, and
            # the bridge's receive thread runs 20-100 ms behind the frames' arrival
            # (measured); the sensor watchdog counts from the arrival, so at 50 ms it
            # faulted 8 of 30 runs. The watchdogs have their own tests
            # (tests/bridge/test_bridge_inputs.py); this one is about the bus vanishing
            "-p",
            "bridge.command_timeout_s:=0.3",
            "-p",
            "bridge.sensor_timeout_s:=0.3",
            # while the bus is gone the valve is at 0 V and the rod settles on its lower
            # end stop (-2.5 mm): the soft stroke reaches it, so that the re-arm this
            # test is about is not refused for the position (tests/bridge/test_arming.py)
            "-p",
            "bridge.soft_stroke_min_m:=-0.003",
        ]
    )
    node = BridgeNode()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    cmd = ValveCommand()

    def answer(state: Any) -> None:  # the controller's command for each sample: 0 V
        cmd.voltage_v = 0.0
        cmd.state_seq = state.seq
        node._on_command(cmd, True)

    node.local_state_sink = answer
    node.core.accepting = True
    prepare_loop(realtime=True)  # as the node's own process does (spin_nodes)
    result: dict[str, Any] = {}

    def spin(seconds: float, until: Any = None) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.001)
            node.poll(time.monotonic())
            if until is not None and until():
                return True
        return until() if until is not None else True

    def arm() -> tuple[bool, str]:
        resp = node._on_arm(Trigger.Request(), Trigger.Response())
        return bool(resp.success), str(resp.message)

    try:
        spin(5.0, lambda: node.core.counters["samples"] > 200)
        ok, why = False, ""
        for _ in range(20):  # the first frames may still be settling
            ok, why = arm()
            if ok:
                break
            spin(0.1)
        result["armed"] = ok
        result["arm_message"] = why
        spin(0.5)
        result["armed_after_0_5_s"] = node.core.state == ARMED
        sent_before = node.core.counters["frames_sent"]
        result["frames_sent_armed"] = sent_before
        # the interface vanishes under the running receive thread
        bus = node.link.bus
        assert isinstance(bus, LoopbackUdpBus)
        t_vanish = time.monotonic()
        bus._sock.close()
        result["noticed"] = spin(3.0, lambda: node.link.losses >= 1)
        result["noticed_after_s"] = time.monotonic() - t_vanish
        result["state_after_loss"] = int(node.core.state)
        result["bus_state_after_loss"] = node.core.bus_state
        result["faults_after_loss"] = list(node.core.faults)
        samples_at_loss = node.core.counters["samples"]
        # it reopens by itself and samples come again, but stays out of the armed state
        result["reconnected"] = spin(
            5.0,
            lambda: (
                node.core.counters["reconnects"] >= 1
                and node.core.counters["samples"] > samples_at_loss + 200
            ),
        )
        result["reconnects"] = node.core.counters["reconnects"]
        result["bus_state_after_reconnect"] = node.core.bus_state
        spin(0.3)
        result["armed_by_itself"] = node.core.state == ARMED
        result["emulator_watchdog_trips"] = emu.counters["watchdog_trips"]
        for _ in range(20):  # as at the first arm: a refusal of a bench still settling
            ok, why = arm()
            refusal = Refusal.parse(why)
            if ok or refusal is None or not refusal.reason.transient:
                break
            spin(0.1)
        result["rearmed"] = ok
        result["rearm_message"] = why
        spin(0.3)
        result["armed_after_rearm"] = node.core.state == ARMED
        result["faults_after_rearm"] = list(node.core.faults)
        result["losses"] = node.link.losses
        result["bridge_counters"] = dict(node.core.counters)
        result["frame_counters"] = dict(node.core.checker.counters)
        result["transitions"] = node.counters.get("transitions", 0)
    finally:
        node.on_stop(lambda t: None)
        node.destroy_node()
        rclpy.try_shutdown()
        emu_stop.set()
        emu_thread.join(timeout=5)
        emu_notifier.stop()
        emu_bus.shutdown()
    print("RESULT " + json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
