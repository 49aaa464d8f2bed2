"""Child process of test_can_campaign: a fault campaign on the CAN bus of a lockstep
run over the emulator (docs/safety.md), from a node on that bus.

    python can_campaign_child.py OUT_DIR

The run is the suite's own (``elhs_bringup.run.Suite``, plant ``emulator``): emulator,
bridge composed with EDO and controller, recorder, each its own process. This process
sits on the loopback bus between the emulator and the bridge (both directions pass
through it, as every node on a CAN bus sees every frame) and, at given samples,
sends what an attacker on the bus can: a frame far ahead (SampleSeq + 3000), a
verbatim replay of a 1-s-old frame, the same replay re-signed (counter and CRC
recomputed), a forged next sample with the position 3 mm off, one with P1 at 18 MPa;
then it publishes on ``command`` itself (an intruder), so the bridge stops: the
category 2 hold must keep the rod where it was. Prints ``RESULT <json>``: what it
sent, at which samples.
"""

from __future__ import annotations

import json
import os
import select
import socket
import struct
import sys
import threading
import time
from pathlib import Path
from typing import Any, TypeVar

from elhs_bringup.run import Suite, free_port, workspace_root
from elhs_core.node_params import BridgeParams
from elhs_core.paramfile import load_params_file
from elhs_core.params import from_mapping
from elhs_daq_bridge.frames import SENSORS_A, SENSORS_B, Calibration, Codec

HEADER = struct.Struct("<IBB")  # elhs_daq_bridge.udp_bus's datagram header
HOST = "127.0.0.1"
FUTURE, VERBATIM, RESIGNED, JUMP, OVER_SUPPLY, INTRUDER = 300, 400, 500, 600, 700, 800
DURATION_S = 1.5


class Relay:
    """A node on the bus between the emulator and the bridge: forwards every frame both
    ways (emulator -> bridge on ``relay_port``, bridge -> emulator on
    ``relay_back_port``) and hands each to :meth:`observe` / :meth:`observe_back` with
    the monotonic time it passed."""

    def __init__(self, relay_port: int, relay_back_port: int, bridge: int, emu: int) -> None:
        self.codec = Codec(None)
        self.bridge, self.emu = bridge, emu
        self.rx = self._bind(relay_port)
        self.back = self._bind(relay_back_port)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.priority = 0  # SCHED_FIFO of the relaying thread (0: normal)

    def run(self) -> None:
        if self.priority:  # on Linux this thread only: a node on a bus is hardware
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
        while not self.stop.is_set():
            ready, _, _ = select.select([self.rx, self.back], [], [], 0.05)
            for sock in ready:
                packet = sock.recv(128)
                now = time.monotonic()
                if sock is self.back:
                    self.back.sendto(packet, (HOST, self.emu))
                    self.observe_back(packet, now)
                    continue
                self.rx.sendto(packet, (HOST, self.bridge))
                self.observe(packet, now)

    def observe(self, packet: bytes, now: float) -> None:
        """A frame from the emulator, just forwarded to the bridge at ``now``."""

    def observe_back(self, packet: bytes, now: float) -> None:
        """A frame from the bridge, just forwarded to the emulator at ``now``."""

    @staticmethod
    def _bind(port: int) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind((HOST, port))
        return s


class Attacker(Relay):
    """The node on the bus: relays, and injects towards the bridge at the samples above."""

    def __init__(self, relay_port: int, relay_back_port: int, bridge: int, emu: int) -> None:
        super().__init__(relay_port, relay_back_port, bridge, emu)
        self.cal = Calibration.from_params(BridgeParams())
        self.history: dict[int, dict[str, tuple[bytes, dict[str, float]]]] = {}
        self.counter: dict[str, int] = {}
        self.sent: dict[str, list[int]] = {}
        self.done: set[int] = set()

    def frame(self, name: str, signals: dict[str, float]) -> bytes:
        """A frame of ``name`` with the bus's next alive counter of that id, CRC signed."""
        counter = (self.counter[name] + 1) % 16
        self.counter[name] = counter
        data = self.codec.encode_with_counter(name, signals, counter)
        return HEADER.pack(self.codec.frame_id(name), 0, len(data)) + data

    def inject(self, packet: bytes, what: str, seq: int) -> None:
        self.rx.sendto(packet, (HOST, self.bridge))
        self.sent.setdefault(what, []).append(seq)

    def observe(self, packet: bytes, now: float) -> None:
        frame_id, _, dlc = HEADER.unpack_from(packet)
        decoded = self.codec.decode(frame_id, packet[HEADER.size : HEADER.size + dlc])
        if decoded is None or decoded[0] not in (SENSORS_A, SENSORS_B):
            return
        name, sig = decoded
        self.counter[name] = int(sig["AliveCounter"])
        seq = int(sig["SampleSeq"])
        self.history.setdefault(seq, {})[name] = (packet, sig)
        if name != SENSORS_B or seq in self.done:
            return  # each sample's attack once, after its B frame (the sample complete)
        self.done.add(seq)
        a_sig = self.history[seq][SENSORS_A][1]
        b_sig = sig
        if seq == FUTURE:
            for n, s in ((SENSORS_A, a_sig), (SENSORS_B, b_sig)):
                self.inject(self.frame(n, {**s, "SampleSeq": seq + 3000}), "future", seq)
        elif seq == VERBATIM:
            old = self.history[seq - 200]
            for n in (SENSORS_A, SENSORS_B):
                self.inject(old[n][0], "verbatim", seq - 200)
        elif seq == RESIGNED:
            old = self.history[seq - 200]
            for n in (SENSORS_A, SENSORS_B):
                self.inject(self.frame(n, dict(old[n][1])), "resigned", seq - 200)
        elif seq in (JUMP, OVER_SUPPLY):
            forged = {**a_sig, "SampleSeq": seq + 1}  # the next sample, before the DAQ's
            if seq == JUMP:
                x = self.cal.position.to_si(a_sig["PositionVoltage"]) + 0.003
                forged["PositionVoltage"] = self.cal.position.to_volts(x)
                self.inject(self.frame(SENSORS_A, forged), "jump", seq + 1)
            else:
                forged["P1Voltage"] = self.cal.p1.to_volts(18e6)
                self.inject(self.frame(SENSORS_A, forged), "over_supply", seq + 1)
        self.history.pop(seq - 250, None)


R = TypeVar("R", bound=Relay)


def on_the_bus(suite: Suite, relay_cls: type[R], priority: int = 0) -> R:
    """A relay of ``relay_cls`` between the emulator and the bridge of ``suite`` (not
    started yet), running: the bridge sends to the relay's second port, the emulator to
    its first, so every frame passes through it, as every frame on a CAN bus reaches
    every node."""
    bridge_port, emu_port = suite.can_ports
    relay, relay_back = free_port(), free_port()
    suite.can_ports = (bridge_port, relay_back)
    plain = suite.emulator_command

    def emulator_command() -> list[str]:
        cmd = plain()
        i = cmd.index("--channel")
        cmd[i + 1] = f"{emu_port}>{relay}"
        return cmd

    suite.emulator_command = emulator_command  # type: ignore[method-assign]
    node = relay_cls(relay, relay_back, bridge_port, emu_port)
    node.priority = priority
    node.thread.start()
    return node


def main(out: Path) -> int:
    mapping = load_params_file(workspace_root() / "config" / "bench.yaml")
    mapping["loop.duration_s"] = DURATION_S
    mapping["controller.name"] = "pid"
    params = from_mapping(mapping)
    suite = Suite(params, out / "campaign", "lockstep", "control", {}, plant="emulator")
    attacker = on_the_bus(suite, Attacker)
    result: dict[str, Any] = {"run_dir": str(suite.run_dir)}
    try:
        suite.start()
        suite.wait_ready()
        suite.start_plant()
        assert suite.monitor is not None
        from elhs_msgs.msg import ValveCommand
        from elhs_ros import topics

        intruder = None
        end = time.monotonic() + 120.0
        while time.monotonic() < end:
            suite.monitor.spin(0.02)
            seq = max(attacker.history, default=0)
            if intruder is None and seq >= INTRUDER:
                # a second publisher on command (its messages never sent): the bridge's
                # guard sees it, stops, and holds the rod
                intruder = suite.monitor.node.create_publisher(
                    ValveCommand, f"/elhs/{topics.COMMAND}", topics.reliable_qos(10)
                )
                result["intruder_at"] = seq
            if suite.monitor.value("daq_bridge", "done") == "true":
                break
        suite.stop()
        result["exit_codes"] = suite.exit_codes
    finally:
        suite.kill_all()
        attacker.stop.set()
    result["sent"] = attacker.sent
    print("RESULT " + json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
