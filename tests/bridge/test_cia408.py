"""The CANopen (CiA 408) backend: the bridge's master against the emulated valve (a
``canopen`` LocalNode), both on python-can's virtual bus in this process.

The deadline tests drive the valve's timer by hand (``ValveDevice.check(now)`` with
chosen times), so they are exact; one test runs the valve's own timer thread in real
time to check the whole chain (bridge gone -> spool to null) with a margin."""

from __future__ import annotations

import math
import random
import struct
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import can
import canopen
import pytest

from elhs_daq_bridge import cia408
from elhs_daq_bridge.cia408 import (
    ACTIVE,
    FAULT,
    FULL_SCALE,
    READY,
    SWITCH_ON_DISABLED,
    SWITCHED_ON,
    Cia408Config,
    Cia408Master,
    attach_network,
    counts_to_volts,
    detach_network,
    state_of_status,
    volts_to_counts,
)
from elhs_daq_bridge.cia408_device import ValveDevice

pytestmark = pytest.mark.realtime  # timing is part of what is tested: run alone

CHANNELS = iter(range(10_000))
VALVE = cia408.VALVE_NODE_ID


@dataclass
class Rig:
    valve: ValveDevice
    master: Cia408Master
    valve_bus: can.BusABC
    master_bus: can.BusABC


MakeRig = Callable[..., Rig]


@pytest.fixture
def make_rig() -> Iterator[MakeRig]:
    made: list[Rig] = []

    def make(
        config: Cia408Config | None = None, refuse_active: bool = False, timer: bool = False
    ) -> Rig:
        channel = f"cia408-{next(CHANNELS)}"
        vb = can.Bus(interface="virtual", channel=channel)
        mb = can.Bus(interface="virtual", channel=channel)
        valve = ValveDevice(attach_network(vb), refuse_active=refuse_active)
        valve.boot()
        if timer:
            valve.start()
        master = Cia408Master(attach_network(mb), config or Cia408Config())
        rig = Rig(valve, master, vb, mb)
        made.append(rig)
        return rig

    yield make
    for rig in made:
        rig.master.close()
        rig.valve.stop()
        for net in (rig.master.network, rig.valve.network):
            assert net.notifier is not None and net.notifier.exception is None
            detach_network(net, owned=True)
        rig.valve_bus.shutdown()
        rig.master_bus.shutdown()


def wait_until(cond: Callable[[], bool], timeout_s: float = 1.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.0005)
    return False


# -- pure --------------------------------------------------------------------------------
def test_status_words_decode_to_their_state() -> None:
    for state, sw in cia408.STATUS_BITS.items():
        assert state_of_status(sw) == state
        assert state_of_status(sw | 0x0200 | 0x0080) == state  # remote, warning
    assert state_of_status(0x000F) == FAULT  # fault reaction active
    assert state_of_status(0x0007) == -1  # quick stop active: not a state we enter


def test_scaling_both_ways() -> None:
    assert volts_to_counts(10.0, 10.0) == FULL_SCALE == 0x4000
    assert volts_to_counts(-10.0, 10.0) == -FULL_SCALE
    assert volts_to_counts(25.0, 10.0) == FULL_SCALE
    assert volts_to_counts(-1e300, 10.0) == -FULL_SCALE
    for bad in (math.nan, math.inf, -math.inf):
        assert volts_to_counts(bad, 10.0) == 0
    rng = random.Random(3)
    for _ in range(1000):
        v = rng.uniform(-10, 10)
        assert abs(counts_to_volts(volts_to_counts(v, 10.0), 10.0) - v) <= 10.0 / FULL_SCALE / 2


def test_object_dictionary_has_the_profile_objects() -> None:
    d = cia408.make_object_dictionary()
    assert d[0x1000].default & 0xFFFF == 408
    for index in (0x6040, 0x6041, 0x1016, 0x1017, 0x1400, 0x1600, 0x1800, 0x1A00):
        assert index in d
    assert d[0x6300][1].data_type == d[0x6301][1].data_type == cia408.od.INTEGER16
    assert d[0x1400][5].name == "Event timer"


# -- bring-up, state machine -------------------------------------------------------------
def test_bring_up_configures_the_valve_and_stays_out_of_the_active_state(make_rig: MakeRig) -> None:
    cfg = Cia408Config(valve_consumer_ms=40, rpdo_timeout_ms=25, valve_heartbeat_ms=10)
    rig = make_rig(cfg)
    m, v = rig.master, rig.valve
    assert v.state == SWITCH_ON_DISABLED
    assert m.configure() == ""
    assert v.node.nmt.state == "OPERATIONAL"
    assert v.state == READY  # configured, not active: the bridge is disarmed
    assert (v.hb_master_id, v.hb_consumer_ms) == (cfg.master_id, 40)
    assert v.rpdo_timeout_ms == 25
    assert wait_until(lambda: v.last_hb_t < math.inf)  # our heartbeat reaches it
    fb = m.exchange(5.0)
    assert fb is not None and fb.state == READY and fb.actual_counts == 0
    assert v.spool_command_v == 0.0
    assert m.enable() == ""
    assert v.state == ACTIVE and m.active
    fb = m.exchange(5.0)
    assert fb is not None and fb.state == ACTIVE
    assert fb.actual_v == pytest.approx(5.0) == v.spool_command_v


def test_pdo_scaling_both_ways(make_rig: MakeRig) -> None:
    rig = make_rig()
    m, v = rig.master, rig.valve
    assert m.enable() == ""
    q = 10.0 / FULL_SCALE
    for volts in (0.0, 1.0, -1.0, 2.5, -7.3, 9.99, 10.0, -10.0, 0.0003):
        fb = m.exchange(volts)
        assert fb is not None
        assert v.setpoint == volts_to_counts(volts, 10.0)  # RPDO -> 0x6300 sub 1
        assert abs(fb.actual_v - volts) <= q / 2  # TPDO 0x6301 sub 1 -> volts
        assert v.spool_command_v == fb.actual_v
        assert int(v.node.sdo[0x6301][1].raw) == fb.actual_counts  # same over SDO
    for beyond, clamp in ((12.0, 10.0), (-50.0, -10.0), (math.nan, 0.0), (math.inf, 0.0)):
        fb = m.exchange(beyond)
        assert fb is not None and fb.actual_v == clamp


def test_safe_leaves_the_active_state_at_once(make_rig: MakeRig) -> None:
    rig = make_rig()
    m, v = rig.master, rig.valve
    assert m.enable() == ""
    assert m.exchange(4.0) is not None and v.spool_command_v == pytest.approx(4.0, abs=1e-3)
    m.safe()  # RPDO + SYNC, no SDO
    assert wait_until(lambda: v.state == READY)
    assert v.spool_command_v == 0.0 and not m.active
    fb = m.exchange(4.0)  # not active: the master sends null whatever it is given
    assert fb is not None and fb.actual_counts == 0 and v.setpoint == 0
    assert m.enable() == "" and v.state == ACTIVE  # re-armed from null
    fb = m.exchange(0.0)
    assert fb is not None and fb.actual_counts == 0


def test_fault_then_fault_reset(make_rig: MakeRig) -> None:
    rig = make_rig()
    m, v = rig.master, rig.valve
    assert m.enable() == ""
    m.exchange(3.0)
    v.trip("test fault", 0x5000)
    assert v.state == FAULT and v.spool_command_v == 0.0
    fb = m.exchange(3.0)
    assert fb is not None and fb.state == FAULT
    assert m.check(time.monotonic()) == ["valve left the active state: fault"]
    assert not m.active
    # a plain enable operation does nothing in fault; only the bit-7 edge resets
    v.node.sdo[0x6040].raw = 0x0F
    assert v.state == FAULT
    assert wait_until(lambda: any("0x5000" in e for e in m.events))  # the EMCY
    assert m.enable() == ""  # fault reset, then up again
    assert v.state == ACTIVE and v.fault_cause == "" and m.faults == []
    assert any("fault reset" in e for e in m.events)


def test_a_valve_that_refuses_the_active_state_is_reported_and_not_armed(make_rig: MakeRig) -> None:
    rig = make_rig(Cia408Config(step_timeout_s=0.05), refuse_active=True)
    m, v = rig.master, rig.valve
    assert m.configure() == ""
    why = m.enable()
    assert "refused the active state" in why and "switched on" in why
    assert not m.active
    assert v.state != ACTIVE
    fb = m.exchange(6.0)
    assert fb is not None and fb.state != ACTIVE and fb.actual_counts == 0
    assert v.spool_command_v == 0.0 and v.setpoint == 0


def test_configure_refuses_a_device_of_another_profile(make_rig: MakeRig) -> None:
    rig = make_rig()
    rig.valve.node.data_store[0x1000] = {0: struct.pack("<I", 0x00020192)}  # a CiA 402 drive
    why = rig.master.configure()
    assert "not a CiA 408 device" in why
    assert rig.master.enable() != "" and rig.valve.state == SWITCH_ON_DISABLED


# -- deadlines -------------------------------------------------------------------------------
def test_rpdo_event_timer_trips_the_valve_to_null_at_its_time(make_rig: MakeRig) -> None:
    rig = make_rig(Cia408Config(rpdo_timeout_ms=20, valve_consumer_ms=0))
    m, v = rig.master, rig.valve
    assert m.enable() == ""
    assert m.exchange(5.0) is not None
    t = v.last_rpdo_t
    v.check(t + 0.0199)
    assert v.state == ACTIVE and v.spool_command_v == pytest.approx(5.0, abs=1e-3)
    v.check(t + 0.0201)
    assert v.state == FAULT and v.spool_command_v == 0.0
    assert "RPDO timeout" in v.fault_cause
    assert wait_until(lambda: any("0x8250" in e for e in m.events))
    fb = m.exchange(5.0)
    assert fb is not None and fb.state == FAULT and fb.actual_counts == 0


def test_heartbeat_consumer_trips_the_valve_to_null_at_its_time(make_rig: MakeRig) -> None:
    rig = make_rig(Cia408Config(valve_consumer_ms=30, heartbeat_ms=10, rpdo_timeout_ms=0))
    m, v = rig.master, rig.valve
    assert m.enable() == ""
    m.exchange(2.0)
    m.stop_heartbeat()  # the bridge is gone, its last heartbeat in flight
    time.sleep(0.02)
    t = v.last_hb_t
    assert t < math.inf
    v.check(t + 0.0299)
    assert v.state == ACTIVE
    v.check(t + 0.0301)
    assert v.state == FAULT and v.spool_command_v == 0.0
    assert f"heartbeat of node {m.cfg.master_id} lost" in v.fault_cause
    assert wait_until(lambda: any("0x8130" in e for e in m.events))


def test_bridge_gone_in_real_time_the_valve_goes_to_null_by_itself(make_rig: MakeRig) -> None:
    rig = make_rig(Cia408Config(rpdo_timeout_ms=20, valve_consumer_ms=30), timer=True)
    m, v = rig.master, rig.valve
    assert m.enable() == ""
    for _ in range(20):  # a few samples at about 1 kHz
        assert m.exchange(3.0) is not None
        time.sleep(0.001)
    t_last = v.last_rpdo_t
    m.stop_heartbeat()  # kill -9: no RPDO, no heartbeat
    assert wait_until(lambda: v.spool_command_v == 0.0, 1.0)
    elapsed = time.monotonic() - t_last
    assert v.state == FAULT
    assert 0.020 <= elapsed < 0.020 + 0.1, elapsed  # its time, plus the timer's jitter


def test_master_reports_a_silent_valve(make_rig: MakeRig) -> None:
    rig = make_rig(Cia408Config(valve_heartbeat_ms=10, valve_heartbeat_timeout_ms=40))
    m, v = rig.master, rig.valve
    assert m.enable() == ""
    assert m.check(time.monotonic()) == []
    v.node.nmt.stop_heartbeat()  # the valve's node dies
    v.network.unsubscribe(0x200 + VALVE, v._on_rpdo)
    v.network.unsubscribe(0x80, v._on_sync)
    m.send(1.0)
    time.sleep(0.06)
    m.send(1.0)
    faults = m.check(time.monotonic())
    assert any("valve heartbeat lost" in f for f in faults)
    assert any("TPDO silent" in f for f in faults)
    assert not m.active


# -- one notifier per bus ---------------------------------------------------------------------
def test_network_shares_the_bus_notifier_with_the_sensor_listener() -> None:
    channel = f"cia408-{next(CHANNELS)}"
    mb = can.Bus(interface="virtual", channel=channel)
    vb = can.Bus(interface="virtual", channel=channel)
    got: list[int] = []
    notifier = can.Notifier(mb, [lambda msg: got.append(msg.arbitration_id)], timeout=0.05)
    try:
        with pytest.raises(ValueError):
            can.Notifier(mb, [])  # the trap: python-can 4.6, one notifier per bus
        with pytest.raises(ValueError):
            canopen.Network(mb).connect()
        master_net = attach_network(mb, notifier)
        assert master_net.notifier is notifier
        valve = ValveDevice(attach_network(vb))
        valve.boot()
        master = Cia408Master(master_net)
        assert master.enable() == ""
        vb.send(can.Message(arbitration_id=0x110, data=bytes(8), is_extended_id=False))
        fb = master.exchange(1.5)
        assert fb is not None and fb.actual_v == pytest.approx(1.5, abs=1e-3)
        assert wait_until(lambda: 0x110 in got)  # the sensor listener still gets its frames
        assert 0x180 + VALVE in got
        master.close()
        valve.stop()
        detach_network(master_net, owned=False)
        detach_network(valve.network, owned=True)
        assert notifier.exception is None
    finally:
        notifier.stop()
        mb.shutdown()
        vb.shutdown()


# -- fuzz --------------------------------------------------------------------------------------
def test_fuzz_frames_and_commands_never_move_a_valve_that_is_not_active(make_rig: MakeRig) -> None:
    rig = make_rig()
    m, v = rig.master, rig.valve
    rng = random.Random(408)
    assert m.configure() == ""
    moved_wrongly: list[tuple[int, float]] = []
    stop = threading.Event()

    def watch() -> None:  # the spool moves only in the active state
        while not stop.is_set():
            with v.lock:
                if v.spool_command_v != 0.0 and v.state != ACTIVE:
                    moved_wrongly.append((v.state, v.spool_command_v))
            time.sleep(0.0002)

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    ids = [0x80, 0x200 + VALVE, 0x600 + VALVE, 0x700 + m.cfg.master_id]
    for _ in range(2000):
        can_id = rng.choice(ids)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        if can_id == 0x200 + VALVE and rng.random() < 0.7:  # well-formed, random content
            cw = rng.choice([0, 0x06, 0x07, 0x0F, 0x80, rng.randrange(65536)])
            data = struct.pack("<Hh", cw, rng.randrange(-32768, 32768))
        rig.master_bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
    # garbage towards the master too (TPDO, EMCY, heartbeat, SDO response ids)
    for _ in range(500):
        can_id = rng.choice([0x180 + VALVE, 0x80 + VALVE, 0x700 + VALVE, 0x580 + VALVE])
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        rig.valve_bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
    # random commands: never beyond full scale, null unless active
    for _ in range(300):
        x = rng.choice([math.nan, math.inf, -math.inf, 1e9, rng.uniform(-20, 20)])
        m.send(x)

    def quiet() -> bool:  # the valve has answered every fuzzed SDO request
        n = m.node.sdo.responses.qsize()
        time.sleep(0.02)
        return m.node.sdo.responses.qsize() == n

    assert wait_until(quiet, 5.0)
    stop.set()
    watcher.join()
    assert moved_wrongly == []
    assert v.state in cia408.STATE_NAMES
    assert abs(v.setpoint) <= FULL_SCALE
    assert m.counters["bad_tpdos"] > 0
    # whatever the fuzz did, the master brings the valve back to the active state
    m.configured = False
    assert m.enable() == ""
    fb = m.exchange(-2.0)
    assert fb is not None and fb.state == ACTIVE and fb.actual_v == pytest.approx(-2.0, abs=1e-3)
    assert v.state in (ACTIVE, SWITCHED_ON, READY, FAULT, SWITCH_ON_DISABLED)


# -- the bridge core through the CiA 408 valve of the bench emulator (lockstep) ----------------
def test_lockstep_loop_through_the_emulator_cia408_valve() -> None:
    import dataclasses
    import queue

    from elhs_core.node_params import BridgeParams
    from elhs_core.params import from_mapping
    from elhs_daq_bridge.bridge_core import ARMED, BridgeCore
    from elhs_daq_bridge.emulator import Emulator
    from elhs_daq_bridge.frames import Calibration, Codec

    channel = f"cia408-{next(CHANNELS)}"
    params = from_mapping({"preset": "bench", "controller.name": "pid"})
    b = dataclasses.replace(BridgeParams(), lockstep_timeout_s=2.0)
    emu_bus = can.Bus(interface="virtual", channel=channel)
    bus = can.Bus(interface="virtual", channel=channel)
    steps = 300
    emu = Emulator(emu_bus, params, b, lockstep=True, steps=steps)
    emu_notifier = can.Notifier(emu_bus, [emu.on_message], timeout=0.05)
    valve = emu.attach_cia408_valve(emu_notifier)
    stop = threading.Event()
    thread = threading.Thread(target=emu.run, args=(stop,), daemon=True)
    thread.start()
    # the bridge: canopen owns the bus's one notifier, the sensor listener is added to it
    net = attach_network(bus)
    frames_in: queue.Queue[can.Message] = queue.Queue()
    assert net.notifier is not None
    net.notifier.add_listener(frames_in.put)
    codec = Codec()
    core = BridgeCore(codec, Calibration.from_params(b), b, lockstep=True)
    master = Cia408Master(net, Cia408Config(rpdo_timeout_ms=2500, valve_consumer_ms=500))
    out = cia408.Cia408Output(master, codec)

    def send(frames: list[object]) -> None:
        for f in out.route(frames, core.state == ARMED):  # type: ignore[arg-type]
            bus.send(can.Message(arbitration_id=f.frame_id, data=f.data, is_extended_id=False))

    try:
        assert master.configure() == "" and valve.state == READY
        send([core.config_frame()])
        commanded: dict[int, float] = {}
        armed = False
        deadline = time.monotonic() + 8.0
        while emu.k < steps and time.monotonic() < deadline:
            try:
                msg = frames_in.get(timeout=0.05)
            except queue.Empty:
                continue
            now = time.monotonic()
            for s in core.on_frame(msg.arbitration_id, bytes(msg.data), now):
                if not armed:
                    assert emu.k == 0  # lockstep: time holds until the bridge is armed
                    ok, why, frames = core.arm(now)
                    assert ok, why
                    assert out.arm() == ""
                    armed = True
                    send(frames)
                v = 1.0 * math.sin(s.seq * 0.05)  # a test command
                frames = core.on_command(v, s.seq, now, True)
                if frames:
                    commanded[s.seq] = core._sent_v  # after the core's limits
                send(frames)
        assert emu.k == steps, emu.k
        assert valve.state == ACTIVE and master.faults == []
        applied = {int(k): u for (k, u, _, _) in emu.log}
        q = 10.0 / FULL_SCALE
        # the valve got each sample's command (after the core's limits), within one count
        diffs = [abs(applied[k] - commanded[k]) for k in range(1, steps) if k in commanded]
        assert len(diffs) > steps - 5 and max(diffs) <= q, max(diffs)  # DBC + 0x6300 rounding
        assert max(abs(u) for u in applied.values()) > 0.5  # it did move
        assert master.counters["tpdos"] >= steps - 1
        send(core.disarm("test"))  # safe: the device leaves the active state
        assert wait_until(lambda: valve.state == READY and valve.spool_command_v == 0.0)
    finally:
        stop.set()
        thread.join(5)
        master.close()
        valve.stop()
        detach_network(valve.network, owned=False)
        emu_notifier.stop()
        detach_network(net, owned=True)
        emu_bus.shutdown()
        bus.shutdown()
