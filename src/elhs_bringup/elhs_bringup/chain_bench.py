"""What one sample costs the CAN critical path: ``python -m elhs_bringup.chain_bench``.

The composed process of a real-time run over CAN (:func:`elhs_bringup.critical_path.
bridge_nodes`: bridge, EDO and controller, the real nodes with the suite's parameters)
is fed its sensor frames by direct calls, as python-can's receive thread calls it,
as fast as it takes them, armed; each sample goes the whole way (frames checked and
decoded, the sample published, EDO, controller, the command published, the valve frame
encoded and sent on the loopback UDP bus to a port nobody reads). The CPU time of the
process per sample, in microseconds, with nobody subscribed to its topics and then
with one subscriber to the four topics a sample publishes (``state``, ``estimate``,
``command``, ``status``: as the recorder does): what DDS delivery adds.

Prints one JSON object; ``make bench`` merges it into results/bench.json
(``can_chain_*`` keys). No wall-clock pacing, no executor, no emulator: the budget of
a 1 kHz loop is 1000 us per sample, and the critical path's target is 500.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from typing import Any

SUBSCRIBER = """
import sys, time, rclpy
from elhs_msgs.msg import ControllerStatus, CylinderState, ObserverEstimate, ValveCommand
from elhs_ros import topics
rclpy.init()
node = rclpy.create_node("chain_bench_subscriber", namespace="/elhs")
for name, kind in ((topics.STATE, CylinderState), (topics.ESTIMATE, ObserverEstimate),
                   (topics.COMMAND, ValveCommand), (topics.STATUS, ControllerStatus)):
    node.create_subscription(kind, name, lambda m: None, topics.recorder_qos(), raw=True)
print("ready", flush=True)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
"""


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def measure(samples: int, subscribed: bool) -> dict[str, Any]:
    """Per-sample CPU of the composed CAN chain (in this process, rclpy initialised)."""
    import can

    from elhs_bringup.critical_path import bridge_nodes
    from elhs_core.node_params import BridgeParams
    from elhs_daq_bridge.bridge_node import BridgeNode
    from elhs_daq_bridge.frames import SENSORS_A, SENSORS_B, Calibration, Codec

    nodes = bridge_nodes()
    bridge = nodes[0]
    assert isinstance(bridge, BridgeNode)
    codec, cal = Codec(), Calibration.from_params(BridgeParams())
    ids = codec.frame_id(SENSORS_A), codec.frame_id(SENSORS_B)

    def frames(k: int) -> list[can.Message]:
        seq = k % 65536
        a = codec.encode(
            SENSORS_A,
            {
                "PositionVoltage": cal.position.to_volts(0.005),
                "P1Voltage": cal.p1.to_volts(5e6),
                "SampleSeq": seq,
                "AdcFault": 0,
                "SetpointCounter": 0,
            },
        )
        b = codec.encode(
            SENSORS_B,
            {
                "P2Voltage": cal.p2.to_volts(5e6),
                "SupplyVoltage": cal.supply.to_volts(16e6),
                "SampleSeq": seq,
                "AdcFault": 0,
                "OutputOff": 0,
            },
        )
        return [
            can.Message(arbitration_id=i, data=d, is_extended_id=False)
            for i, d in zip(ids, (a, b), strict=True)
        ]

    feed = [frames(k) for k in range(samples + 50)]
    sub = None
    try:
        if subscribed:
            sub = subprocess.Popen(
                [sys.executable, "-c", SUBSCRIBER, "120"], stdout=subprocess.PIPE, text=True
            )
            assert sub.stdout is not None and sub.stdout.readline().strip() == "ready"
            end = time.monotonic() + 20.0
            while bridge.state_pub.get_subscription_count() < 1 and time.monotonic() < end:
                time.sleep(0.05)
        bridge.core.accepting = True

        def run(a: int, b: int) -> None:
            for k in range(a, b):
                for m in feed[k]:
                    m.timestamp = time.time()  # fresh: the bridge's watchdogs see it so
                    bridge.on_frame(m)

        run(0, 20)
        armed = bridge.core.arm(time.monotonic())[0]
        run(20, 50)  # the controller's commands flowing
        cpu0, t0 = _cpu_s(), time.perf_counter()
        run(50, 50 + samples)
        cpu, wall = _cpu_s() - cpu0, time.perf_counter() - t0
        return {
            "armed": armed,
            "subscribers": bridge.state_pub.get_subscription_count(),
            "faults": list(bridge.core.faults),
            "cpu_us_per_sample": round(cpu / samples * 1e6, 1),
            "wall_us_per_sample": round(wall / samples * 1e6, 1),
        }
    finally:
        if sub is not None:
            sub.kill()
            sub.wait(timeout=10)
        for n in nodes:
            n.destroy_node()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="elhs_bringup.chain_bench", description=__doc__)
    parser.add_argument("--samples", type=int, default=3000)
    parser.add_argument("--subscribed", action="store_true", help="one subscriber to the topics")
    args = parser.parse_args(argv)
    import rclpy

    from elhs_bringup.run import free_port, workspace_root
    from elhs_core.realtime import limit_math_threads, quiet_collector

    limit_math_threads()
    config = workspace_root() / "config"
    port = f"{free_port()}>{free_port()}"  # the valve frames go to a port nobody reads
    rclpy.init(
        args=[
            "chain_bench",
            "--ros-args",
            "-r",
            "__ns:=/elhs",
            "--params-file",
            str(config / "bench.yaml"),
            "--params-file",
            str(config / "nodes.yaml"),
            "-p",
            "mode:=realtime",
            "-p",
            "state_source:=daq_bridge",
            "-p",
            "bridge.interface:=udp",
            "-p",
            f"bridge.channel:={port}",
            # a CPU benchmark, not a timing one: a hiccup while the subscriber matches
            # must not latch a fault (the faulted path is another path)
            "-p",
            "bridge.sensor_timeout_s:=1.0",
            "-p",
            "bridge.command_timeout_s:=1.0",
        ]
    )
    quiet_collector(True)
    try:
        print(json.dumps(measure(args.samples, args.subscribed)), flush=True)
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
