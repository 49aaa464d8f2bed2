"""The bench behind the bus: ``python -m elhs_daq_bridge.emulator`` (not a ROS node).

It plays what the real bench has and ROS never sees: the cylinder (the core's own
plant model, :func:`elhs_core.assembly.make_plant`, the one ``plant_sim`` and the
offline runner use), a 16-bit DAQ that samples its sensors once per period and sends
them as ``DAQ_SENSORS_A``/``B`` (the ADC's quantisation is the DBC signal's), and the
valve input the DAQ drives from ``VALVE_SETPOINT`` frames. Like the real DAQ it checks
every frame's CRC and alive counter, and it enforces its own output watchdog: no valid
enabled setpoint for ``OutputWatchdogMs`` (set by ``DAQ_CONFIG``) and the output goes
to 0 V and the hydraulic-enable output drops (a category 0 stop), whatever the
bridge does, also when the bridge process is killed. ``HydraulicEnable`` 0 in a
setpoint puts the valve input at 0 V too and, in real time, locks the rod where it is (the
plant rests, sampled but not integrated), as the rig's blocking valve or its pump going
off does: without it the valve's null bias would move the rod at a few mm/s.

Transports: ``--interface virtual`` (python-can's, within one process: tests),
``--interface udp --channel LOCAL_PORT>PEER_PORT`` (the suite's point-to-point bus over
127.0.0.1, :mod:`elhs_daq_bridge.udp_bus`: what ``make run PLANT=can`` uses), or
``--serve PORT``: the emulator opens a virtual channel in its process and serves it
over python-can-remote on **127.0.0.1** only (the bridge connects with
``bridge.interface: remote``, ``bridge.channel: ws://127.0.0.1:PORT/``). On a bench
PC with ``vcan0``: ``--interface socketcan --channel vcan0``.

Modes: ``realtime``: one sample per period on the wall clock, the output held
between setpoints (zero-order hold); the plant rests where it is (sampled, not
integrated) until the first enabled setpoint, as a bench at rest before its run.
``lockstep``: sample k+1 is taken only when the setpoint answering sample k has
arrived (while it waits, sample k's frames are repeated every 10 ms, as a DAQ that
keeps sampling a frozen plant would), so a lockstep run over CAN is deterministic.

CiA 408 valve (``--valve canopen``, the bridge's ``canopen`` backend): the valve is a
CANopen device on the same bus (:class:`elhs_daq_bridge.cia408_device.ValveDevice`, node
0x20, sharing the emulator's one notifier): the plant gets its spool command (null
unless the device is in its active state), it trips to null by its own heartbeat
consumer and RPDO deadline, and in lockstep each SYNC answers the current sample.
``--refuse-active``: the valve never enters the active state.

Wiring faults (``--wiring reversed-valve|swapped-pressures|dead-p1|dead-p2|no-watchdog``,
``--position-offset-mm``): a rig wired wrong, for the commissioning's tests. The DAQ
sends ``DAQ_STATUS`` every 100 ms and at once when its output is cut or enabled.

Fault injection (``--drop``, ``--duplicate``, ``--corrupt``, ``--delay-ms`` with a
rate each, ``--silent-sensor A|B`` from ``--fault-after`` s, ``--bus-off-after`` s for
``--bus-off-s``): the bridge's tests use it. ``--truth FILE`` writes what the valve
really got, per sample (NPZ), for the tests and for analysis.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import random
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import can
import numpy as np

from elhs_core.assembly import make_plant
from elhs_core.errors import ParameterError
from elhs_core.node_params import BridgeParams, node_section
from elhs_core.paramfile import load_params_file, parse_set
from elhs_core.params import SuiteParams, flatten, from_mapping
from elhs_core.realtime import (
    limit_math_threads,
    quiet_collector,
    realtime_priority,
    tight_timer_slack,
)
from elhs_core.valve_side import SAFE_COMMAND_V
from elhs_daq_bridge.frames import (
    CONFIG,
    SENSORS_A,
    SENSORS_B,
    SETPOINT,
    SETPOINT_COUNTER_MOD,
    STATUS,
    Calibration,
    Codec,
    FrameChecker,
)
from elhs_daq_bridge.udp_bus import open_bus

__all__ = ["WIRING_FAULTS", "Emulator", "Faults", "main"]

WIRING_FAULTS = ("reversed-valve", "swapped-pressures", "dead-p1", "dead-p2", "no-watchdog")


@dataclasses.dataclass
class Faults:
    """Injected faults: rates are per frame sent by the emulator."""

    drop: float = 0.0
    duplicate: float = 0.0
    corrupt: float = 0.0
    delay_rate: float = 0.0
    delay_ms: float = 0.0
    silent_sensor: str = ""  # "A" or "B": that frame is no longer sent after fault_after
    fault_after_s: float = 0.0
    bus_off_after_s: float = -1.0  # < 0: never
    bus_off_s: float = 0.0
    seed: int = 7
    # wiring faults of a rig (commissioning catches each): the valve's command wires
    # reversed, P1 and P2 swapped, the position sensor offset, a dead transducer (its
    # channel at 0 V: "p1", "p2"), the DAQ's output watchdog disabled
    reversed_valve: bool = False
    swapped_pressures: bool = False
    position_offset_m: float = 0.0
    dead_sensor: str = ""
    no_watchdog: bool = False


class Emulator:
    """The bench: plant, DAQ and valve input, on one python-can bus."""

    def __init__(
        self,
        bus: can.BusABC,
        params: SuiteParams,
        bridge: BridgeParams,
        lockstep: bool,
        steps: int,
        faults: Faults | None = None,
        codec: Codec | None = None,
    ) -> None:
        self.bus = bus
        plant_params = dataclasses.replace(params.plant, adc_bits=0)  # the DBC quantises
        self.plant = make_plant(dataclasses.replace(params, plant=plant_params), warm=True)
        self.dt_s = params.loop.period_s
        self.rated_v = params.plant.rated_voltage_v
        self.supply_pa = params.model.supply_pressure_pa  # a constant supply, measured
        self.codec = codec or Codec()
        # a DBC without them (an older DAQ): the bridge keeps what it sent as applied
        self._reports_setpoint = self.codec.has_signal(SENSORS_A, "SetpointCounter")
        self.checker = FrameChecker(self.codec)
        self.cal = Calibration.from_params(bridge)
        self.lockstep = lockstep
        self.steps = steps
        self.faults = faults or Faults()
        self._rng = random.Random(self.faults.seed)
        self.watchdog_s = math.inf  # until DAQ_CONFIG: no watchdog, output 0 V
        self.configured = False
        self.output_v = SAFE_COMMAND_V
        self.enabled = False
        self.tripped = False
        self.hydraulics = False  # the hydraulic-enable output (pump or blocking valve)
        self._last_setpoint_t = -math.inf
        self._answer: dict[int, tuple[float, int]] = {}  # daq seq -> its answer (V, counter)
        self._output_counter = 0  # AliveCounter of the setpoint frame now at the output
        # what drove the last period, reported with the next sample: the setpoint
        # frame's counter (SetpointCounter) and whether the output was off (OutputOff)
        self.driven_by: tuple[int, bool] = (0, True)
        self._lock = threading.Lock()
        self.k = 0
        self.log: list[tuple[int, float, float, float]] = []  # seq, u applied, x, t_wall
        self.counters: dict[str, int] = {
            "setpoints": 0,
            "watchdog_trips": 0,
            "frames_sent": 0,
            "dropped": 0,
            "corrupted": 0,
            "duplicated": 0,
            "delayed": 0,
        }
        self._t0 = time.monotonic()
        self._measured: Any = None
        self._running = False
        self._status_due = False  # DAQ_STATUS at the next tick: the output changed
        self.daq_seq = 0
        self.cia: Any = None  # the CiA 408 valve (attach_cia408_valve), else the DAQ's input

    def attach_cia408_valve(self, notifier: can.Notifier, refuse_active: bool = False) -> Any:
        """Put the CiA 408 valve on the bus (sharing ``notifier``); the plant follows it."""
        from elhs_daq_bridge.cia408 import attach_network
        from elhs_daq_bridge.cia408_device import ValveDevice

        valve = ValveDevice(
            attach_network(self.bus, notifier),
            rated_voltage_v=self.rated_v,
            refuse_active=refuse_active,
        )
        valve.on_sync = self._on_valve_sync
        valve.boot()
        valve.start()
        self.cia = valve
        return valve

    def _on_valve_sync(self, spool_v: float) -> None:
        with self._lock:
            self.counters["setpoints"] += 1
            self._last_setpoint_t = time.monotonic()
            self._answer[self.k % 65536] = (spool_v, 0)  # lockstep: the SYNC answers sample k

    # -- bus in -----------------------------------------------------------------------
    def on_message(self, msg: can.Message) -> None:
        """A frame from the bus (notifier thread)."""
        if msg.is_error_frame:
            return
        checked = self.checker.check(msg.arbitration_id, bytes(msg.data), msg.is_remote_frame)
        if checked is None:
            return
        name, sig = checked
        now = time.monotonic()
        with self._lock:
            if not self.lockstep:  # lockstep: simulated time waits for the frame
                self._check_watchdog(now, 0.0)  # at every frame too, not only at the tick
            if name == CONFIG:
                self.watchdog_s = float(sig["OutputWatchdogMs"]) * 1e-3
                self.configured = True
            elif name == SETPOINT:
                self.counters["setpoints"] += 1
                v = float(sig["SetpointVoltage"])
                v = max(-self.rated_v, min(self.rated_v, v))  # the DAC's range
                enabled = bool(sig["Enable"])
                self._status_due |= enabled != self.enabled
                self.enabled = enabled
                # a DBC without the hydraulic-enable output: the hydraulics are always on
                self.hydraulics = bool(sig.get("HydraulicEnable", 1.0))
                self.output_v = v if self.enabled and self.hydraulics else SAFE_COMMAND_V
                self._output_counter = int(sig["AliveCounter"]) % SETPOINT_COUNTER_MOD
                self._last_setpoint_t = now
                self.tripped = False
                self._answer[int(sig["SampleSeq"])] = (self.output_v, self._output_counter)

    # -- bus out ----------------------------------------------------------------------
    def _send(self, name: str, signals: dict[str, float]) -> None:
        data = self.codec.encode(name, signals)
        f = self.faults
        if f.bus_off_after_s >= 0:
            t = time.monotonic() - self._t0
            if f.bus_off_after_s <= t < f.bus_off_after_s + f.bus_off_s:
                return  # the bus is off: nothing reaches the bridge
        if self._rng.random() < f.drop:
            self.counters["dropped"] += 1
            return
        if self._rng.random() < f.corrupt:
            self.counters["corrupted"] += 1
            i = self._rng.randrange(len(data))
            data = data[:i] + bytes([data[i] ^ (1 << self._rng.randrange(8))]) + data[i + 1 :]
        if f.delay_rate and self._rng.random() < f.delay_rate:
            self.counters["delayed"] += 1
            time.sleep(f.delay_ms * 1e-3)
        msg = can.Message(arbitration_id=self.codec.frame_id(name), data=data, is_extended_id=False)
        self.bus.send(msg)
        self.counters["frames_sent"] += 1
        if self._rng.random() < f.duplicate:
            self.counters["duplicated"] += 1
            self.bus.send(msg)

    def send_sample(self) -> None:
        """Send the current sample's frames; one measurement per sample (the lockstep
        hold repeats it, so the sensor noise draws stay those of plant_sim)."""
        if self._measured is None or self._measured.seq != self.plant.seq or not self.lockstep:
            self._measured = self.plant.measure()
        y = self._measured
        # lockstep: the plant's sample; real time: the DAQ's own count (it samples on
        # while the plant rests)
        seq = (y.seq if self.lockstep else self.daq_seq) % 65536
        cal = self.cal
        f = self.faults
        silent = f.silent_sensor if time.monotonic() - self._t0 >= f.fault_after_s else ""
        p1, p2 = (y.p2_pa, y.p1_pa) if f.swapped_pressures else (y.p1_pa, y.p2_pa)
        p1_v = 0.0 if f.dead_sensor == "p1" else cal.p1.to_volts(p1)
        p2_v = 0.0 if f.dead_sensor == "p2" else cal.p2.to_volts(p2)
        if silent != "A":
            a = {
                "PositionVoltage": cal.position.to_volts(y.position_m + f.position_offset_m),
                "P1Voltage": p1_v,
                "SampleSeq": seq,
                "AdcFault": 0,
            }
            if self._reports_setpoint:
                a["SetpointCounter"] = self.driven_by[0]
            self._send(SENSORS_A, a)
        if silent != "B":
            b = {
                "P2Voltage": p2_v,
                "SupplyVoltage": cal.supply.to_volts(self.supply_pa),
                "SampleSeq": seq,
                "AdcFault": 0,
            }
            if self._reports_setpoint:
                b["OutputOff"] = int(self.driven_by[1])
            self._send(SENSORS_B, b)

    def send_status(self) -> None:
        with self._lock:
            sig = {
                "OutputWatchdogMs": min(1000.0, self.watchdog_s * 1e3)
                if math.isfinite(self.watchdog_s)
                else 0.0,
                "WatchdogTripped": int(self.tripped),
                "OutputEnabled": int(self.enabled),
                "Configured": int(self.configured),
                "AppliedVoltage": self.output_v,
            }
        if self.codec.has_signal(STATUS, "HydraulicEnabled"):
            sig["HydraulicEnabled"] = int(self.hydraulics)
        self._send(STATUS, sig)

    # -- stepping ---------------------------------------------------------------------
    def _output(self, now: float) -> float:
        """The DAQ output for the next period (its watchdog first)."""
        if self.cia is not None:  # the CiA 408 valve: its own deadlines, its own null
            self.driven_by = (0, True)  # the DAQ's own output drives nothing
            v = float(self.cia.spool_command_v)
            self.enabled = bool(self.cia.active)
            return v
        with self._lock:
            # the output is held for the coming period: it must not outlive the deadline
            self._check_watchdog(now, self.dt_s)
            v = self.output_v if self.enabled else SAFE_COMMAND_V
            self.driven_by = (self._output_counter, not (self.enabled and self.hydraulics))
            return -v if self.faults.reversed_valve else v

    def output_deadline_s(self) -> float:
        """When the output watchdog cuts the output if no setpoint comes: the last
        setpoint's time plus ``watchdog_s``, on the clock of :attr:`log` (s from start)."""
        with self._lock:
            return self._last_setpoint_t - self._t0 + self.watchdog_s

    def _check_watchdog(self, now: float, held_s: float) -> None:
        """The output watchdog: 0 V once no valid setpoint came for ``watchdog_s``, or
        would not have by the end of an output held for ``held_s`` from ``now``."""
        if self.faults.no_watchdog:
            return
        if self.enabled and now + held_s - self._last_setpoint_t > self.watchdog_s:
            self._status_due = True
            self.enabled = False
            self.hydraulics = False  # category 0: the DAQ's own stop
            self.output_v = SAFE_COMMAND_V
            self.tripped = True
            self.counters["watchdog_trips"] += 1

    def _step(self, u: float, now: float) -> None:
        self.log.append((self.k, u, self.plant.truth().position_m, now - self._t0))
        if self.hydraulics or self.lockstep or self.cia is not None:
            self.plant.step(u)
        # else: real time, the hydraulic enable off: the rod locked, the plant rests
        self.k += 1

    def run(self, stop: threading.Event) -> None:
        """Until ``stop``: waits for DAQ_CONFIG, steps ``steps`` samples, then holds the
        plant where it is and keeps sampling it (as the bench would, until stopped)."""
        while not self.configured and not stop.is_set():
            stop.wait(0.005)
        next_status = time.monotonic()
        if self.lockstep:
            self._run_lockstep(stop, next_status)
        else:
            self._run_realtime(stop, next_status)

    def _run_realtime(self, stop: threading.Event, next_status: float) -> None:
        t_next = time.monotonic()
        self.send_sample()
        while not stop.is_set():
            t_next += self.dt_s
            delay = t_next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.1:  # far behind (machine stalled): resynchronise
                t_next = time.monotonic()
            now = time.monotonic()
            u = self._output(now)
            if self.enabled or self.tripped:
                self._running = True  # the bench rests until the first enabled setpoint
            if self.k < self.steps and self._running:
                self._step(u, now)
            self.daq_seq += 1
            self.send_sample()  # before the first and after the last step: sampled at rest
            if now >= next_status or self._status_due:
                self._status_due = False
                self.send_status()
                next_status = now + 0.1

    def _run_lockstep(self, stop: threading.Event, next_status: float) -> None:
        self.send_sample()
        last_sent = time.monotonic()
        while not stop.is_set():
            seq = self.k % 65536
            with self._lock:
                answer = self._answer.pop(seq, None)
                for old in [s for s in self._answer if s != seq]:
                    del self._answer[old]
            now = time.monotonic()
            if answer is None or self.k >= self.steps:
                if now - last_sent > 0.01:  # hold: the frozen plant sampled again
                    self.send_sample()
                    last_sent = now
                if now >= next_status:
                    self.send_status()
                    next_status = now + 0.1
                time.sleep(0.0001)
                continue
            enabled = self.enabled or self.cia is not None  # the valve's answer is its spool
            answer_v, counter = answer
            self.driven_by = (counter, not self.enabled or self.cia is not None)
            self._step(answer_v if enabled else SAFE_COMMAND_V, now)
            self.send_sample()
            last_sent = now

    def write_truth(self, path: Path) -> None:
        a = np.array(self.log, dtype=np.float64).reshape(-1, 4)
        np.savez(
            path,
            seq=a[:, 0],
            valve_command_applied_v=a[:, 1],
            position_m=a[:, 2],
            wall_time_s=a[:, 3],
            t0_monotonic_s=self._t0,  # wall_time_s is time.monotonic() - this
            counters=json.dumps(self.counters),
        )


def _params(args: argparse.Namespace) -> tuple[SuiteParams, BridgeParams]:
    mapping: dict[str, Any] = {}
    if args.params:
        mapping.update(load_params_file(Path(args.params)))
    mapping.update(parse_set(args.set))
    flat = flatten(mapping)  # the file's sections and the dotted --set, later wins
    # a shared parameter file also holds other nodes' parameters: not the emulator's
    core = {
        k: v for k, v in flat.items() if k.split(".", 1)[0] in ("preset", *SuiteParams.SECTIONS)
    }
    return from_mapping(core), node_section(BridgeParams, flat)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="elhs_daq_bridge.emulator", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--interface", default="virtual")
    parser.add_argument("--channel", default="elhs")
    parser.add_argument("--serve", type=int, default=0, help="serve the channel on 127.0.0.1:PORT")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--params", help="parameter file (core sections and bridge.*)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument(
        "--steps", type=int, default=0, help="hold the plant after N samples (0: never)"
    )
    parser.add_argument("--truth", help="write what the valve got per sample (NPZ)")
    parser.add_argument("--ready-file", help="touched once the bus is open")
    for name in ("drop", "duplicate", "corrupt", "delay-rate"):
        parser.add_argument(f"--{name}", type=float, default=0.0)
    parser.add_argument("--delay-ms", type=float, default=0.0)
    parser.add_argument("--silent-sensor", choices=("", "A", "B"), default="")
    parser.add_argument("--fault-after", type=float, default=0.0)
    parser.add_argument("--bus-off-after", type=float, default=-1.0)
    parser.add_argument("--bus-off-s", type=float, default=0.0)
    parser.add_argument("--valve", choices=("daq", "canopen"), default="daq")
    parser.add_argument(
        "--wiring",
        action="append",
        default=[],
        choices=WIRING_FAULTS,
        help="a wiring fault of the rig (repeatable)",
    )
    parser.add_argument("--position-offset-mm", type=float, default=0.0)
    parser.add_argument("--refuse-active", action="store_true", help="CiA 408 valve: never active")
    args = parser.parse_args(argv)
    # the DAQ's stand-in is real-time hardware: SCHED_FIFO when ELHS_RT_PRIORITY is set
    # (the orchestrator sets it for every process of a real-time run), before any thread
    limit_math_threads()
    realtime_priority()
    try:
        params, bridge = _params(args)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    steps = args.steps if args.steps > 0 else sys.maxsize
    faults = Faults(
        args.drop,
        args.duplicate,
        args.corrupt,
        args.delay_rate,
        args.delay_ms,
        args.silent_sensor,
        args.fault_after,
        args.bus_off_after,
        args.bus_off_s,
        reversed_valve="reversed-valve" in args.wiring,
        swapped_pressures="swapped-pressures" in args.wiring,
        position_offset_m=args.position_offset_mm * 1e-3,
        dead_sensor=next((w[5:] for w in args.wiring if w.startswith("dead-")), ""),
        no_watchdog="no-watchdog" in args.wiring,
    )
    server = None
    if args.serve:
        from can_remote.server import RemoteServer

        server = RemoteServer(
            host="127.0.0.1", port=args.serve, interface="virtual", channel=args.channel
        )
        threading.Thread(target=server.serve_forever, daemon=True).start()
        bus = can.Bus(interface="virtual", channel=args.channel)
    else:
        bus = open_bus(args.interface, args.channel)
    emu = Emulator(bus, params, bridge, args.mode == "lockstep", steps, faults)
    notifier = can.Notifier(bus, [emu.on_message])
    if args.valve == "canopen":
        emu.attach_cia408_valve(notifier, args.refuse_active)
    # a DAQ does not pause: no collector runs in its loop, its sleeps wake on time
    quiet_collector(args.mode == "realtime")
    tight_timer_slack()
    if args.ready_file:
        Path(args.ready_file).touch()
    stop = threading.Event()
    import signal

    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        emu.run(stop)
    finally:
        if args.truth:
            emu.write_truth(Path(args.truth))
        if emu.cia is not None:
            emu.cia.stop()
        notifier.stop()
        bus.shutdown()
        if server is not None:
            server.shutdown()
    print(json.dumps({"steps": emu.k, **emu.counters}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
