"""The bridge's logic without ROS: arming, watchdogs, limits, faults, fuzzing; against
the bench emulator on python-can's virtual bus (in-process, real python-can)."""

from __future__ import annotations

import math
import random
import threading
import time
from collections.abc import Iterator
from typing import Any

import can
import pytest
from bridge_samples import make_core, sensor_frames

from elhs_core.flags import FLAG_P2_INVALID, FLAG_SUPPLY_INVALID
from elhs_core.node_params import BridgeParams
from elhs_core.params import from_mapping
from elhs_daq_bridge.bridge_core import ARMED, DISARMED, FAULT, BridgeCore, BusState, Frame
from elhs_daq_bridge.emulator import Emulator, Faults
from elhs_daq_bridge.frames import SENSORS_A, SENSORS_B, SETPOINT

pytestmark = pytest.mark.realtime  # timing is part of what is tested: run alone

CHANNELS = iter(range(10_000))


def feed(core: BridgeCore, frames: list[Frame], now: float) -> list[Any]:
    out = []
    for f in frames:
        out += core.on_frame(f.frame_id, f.data, now)
    return out


def setpoints(core: BridgeCore, frames: list[Frame]) -> list[dict[str, float]]:
    out = []
    for f in frames:
        decoded = core.codec.decode(f.frame_id, f.data)
        assert decoded is not None and decoded[0] == SETPOINT
        out.append(decoded[1])
    return out


def test_starts_disarmed_and_sends_only_the_safe_setpoint() -> None:
    core = make_core()
    assert core.state == DISARMED
    (sample,) = feed(core, sensor_frames(core, 0), 0.0)
    (sent,) = setpoints(core, core.sample_frames(sample, 0.0))
    assert sent["SetpointVoltage"] == 0.0 and sent["Enable"] == 0
    # a command while disarmed moves nothing
    assert core.on_command(5.0, sample.seq, 0.0001, True) == []


def test_arm_needs_fresh_valid_sensors_and_no_estop() -> None:
    core = make_core()
    ok, why, _ = core.arm(0.0)
    assert not ok and "not fresh" in why
    feed(core, sensor_frames(core, 0), 1.0)
    ok, why, _ = core.arm(1.0 + 0.010)  # 10 ms later: older than sensor_timeout_s (5 ms)
    assert not ok and "not fresh" in why
    core.estop(True)
    feed(core, sensor_frames(core, 1), 2.0)
    ok, why, _ = core.arm(2.0)
    assert not ok and "emergency stop" in why
    core.estop(False)
    ok, why, _ = core.arm(2.0)
    assert ok and core.state == ARMED and core.faults == []
    # over-pressure in the last sample: refused
    core.disarm()
    # (22 MPa is also above the 16 MPa supply + 1.5 MPa: the sample is refused as
    # implausible first; tests/bridge/test_arming.py has the trip itself)
    feed(core, sensor_frames(core, 2, p=22e6), 3.0)
    ok, why, _ = core.arm(3.0)
    assert not ok and "sample_invalid" in why and "flags 0x6" in why


def test_command_watchdog_trips_within_its_timeout_plus_one_period() -> None:
    core = make_core()
    t = 0.0
    feed(core, sensor_frames(core, 0), t)
    assert core.arm(t)[0]
    s = feed(core, sensor_frames(core, 1), t + 0.001)[0]
    assert setpoints(core, core.on_command(1.0, s.seq, t + 0.0012, True))[0]["Enable"] == 1
    # silence: ticks every period; the fault must come by timeout + one period
    tripped_at = None
    for k in range(1, 20):
        now = 0.0012 + k * 0.001
        feed(core, sensor_frames(core, 1 + k), now)
        frames = core.tick(now)
        if frames:
            tripped_at = now
            sp = setpoints(core, frames)[0]
            assert sp["SetpointVoltage"] == 0.0 and sp["Enable"] == 0
            break
    assert tripped_at is not None and tripped_at - 0.0012 <= 0.005 + 0.001 + 1e-9
    assert core.state == FAULT and "command watchdog" in core.faults[0]
    # latched: a good command does not move the valve until armed again
    s = feed(core, sensor_frames(core, 30), 0.03)[0]
    assert core.on_command(1.0, s.seq, 0.03, True) == []
    assert core.arm(0.03)[0] and core.state == ARMED


def test_sensor_watchdog_and_an_incomplete_sample() -> None:
    core = make_core()
    feed(core, sensor_frames(core, 0), 0.0)
    assert core.arm(0.0)[0]
    # frame B of sample 1 lost: sample 1 goes out when sample 2 starts, P2 and supply NaN
    a1, _ = sensor_frames(core, 1)
    assert feed(core, [a1], 0.001) == []
    out = feed(core, sensor_frames(core, 2)[:1], 0.002)
    assert len(out) == 1 and math.isnan(out[0].p2_pa)
    assert out[0].flags & FLAG_P2_INVALID and out[0].flags & FLAG_SUPPLY_INVALID
    core.on_command(0.5, out[0].seq, 0.002, True)
    # only A keeps coming: B silent for > sensor_timeout_s -> fault
    frames: list[Frame] = []
    for k in range(3, 12):
        feed(core, sensor_frames(core, k)[:1], k * 0.001)
        core.on_command(0.5, core.counters["samples"] - 1, k * 0.001, True)
        frames = core.tick(k * 0.001)
        if frames:
            break
    assert core.state == FAULT and any("DAQ_SENSORS_B silent" in f for f in core.faults)


def test_estop_is_immediate_and_latched() -> None:
    core = make_core()
    feed(core, sensor_frames(core, 0), 0.0)
    core.arm(0.0)
    frames = core.estop(True)
    assert setpoints(core, frames)[0]["Enable"] == 0 and core.state == FAULT
    assert not core.arm(0.0)[0]


def test_output_limits_clamp_slew_and_soft_stroke() -> None:
    core = make_core(max_command_v=2.0, slew_rate_v_s=1000.0)
    feed(core, sensor_frames(core, 0), 0.0)
    core.arm(0.0)
    s = feed(core, sensor_frames(core, 1), 0.001)[0]
    v = setpoints(core, core.on_command(9.0, s.seq, 0.001, True))[0]["SetpointVoltage"]
    assert v == pytest.approx(1.0, abs=1e-3)  # 1 ms after arming at 1000 V/s from 0 V
    s = feed(core, sensor_frames(core, 2), 0.01)[0]
    v = setpoints(core, core.on_command(9.0, s.seq, 0.01, True))[0]["SetpointVoltage"]
    assert v == pytest.approx(2.0, abs=1e-3)
    # at the upper soft limit, a command that extends further is cut to 0
    s = feed(core, sensor_frames(core, 3, x=0.0218), 0.02)[0]
    assert setpoints(core, core.on_command(1.0, s.seq, 0.02, True))[0]["SetpointVoltage"] == 0
    s = feed(core, sensor_frames(core, 4, x=0.0218), 0.03)[0]
    v = setpoints(core, core.on_command(-1.0, s.seq, 0.03, True))[0]["SetpointVoltage"]
    assert v == pytest.approx(-1.0, abs=1e-3)  # retracting is allowed


def test_over_pressure_and_bus_faults_latch() -> None:
    core = make_core()
    feed(core, sensor_frames(core, 0), 0.0)
    core.arm(0.0)
    feed(core, sensor_frames(core, 1, p=21e6), 0.001)
    assert core.state == FAULT and "over-pressure" in core.faults[0]
    feed(core, sensor_frames(core, 2), 0.002)
    assert core.arm(0.002)[0]
    core.bus_error(BusState.BUS_OFF)
    assert core.state == FAULT and not core.arm(0.003)[0]
    core.reconnected()
    assert core.state == FAULT and core.counters["reconnects"] == 1
    feed(core, sensor_frames(core, 3), 0.004)
    assert core.arm(0.004)[0]


@pytest.mark.parametrize("armed", [False, True])
def test_fuzzing_never_raises_and_never_drives_the_valve_unless_armed(armed: bool) -> None:
    core = make_core()
    rng = random.Random(11 if armed else 12)
    t = 0.0
    feed(core, sensor_frames(core, 0), t)
    if armed:
        assert core.arm(t)[0]
    bad_ids = [0x110, 0x111, 0x210, 0x300, 0x180, *range(0, 0x7FF, 37)]
    for _ in range(10_000):
        t += 0.0001
        fid = rng.choice(bad_ids) if rng.random() < 0.7 else rng.randrange(0x800)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 9)))
        core.on_frame(fid, data, t, is_remote=rng.random() < 0.01)
        u = rng.choice([math.nan, math.inf, -math.inf, 1e9, -1e9, rng.uniform(-20, 20)])
        frames = core.on_command(u, rng.randrange(-5, 10_000), t, rng.random() < 0.9)
        frames += core.tick(t)
        for sp in setpoints(core, frames):
            assert abs(sp["SetpointVoltage"]) <= 10.0
            if core.state != ARMED:
                assert sp["Enable"] == 0 and sp["SetpointVoltage"] == 0.0
        if not armed:
            assert core.state in (DISARMED, FAULT)
            assert all(sp["Enable"] == 0 for sp in setpoints(core, frames))
    c = core.checker.counters
    assert c["received"] == 10_002  # with the two good frames of sample 0
    assert c["unknown_id"] + c["bad_length"] + c["bad_crc"] + c["undecodable"] > 9000


# -- against the emulator (python-can virtual bus, in-process threads) ----------------------
@pytest.fixture
def rig() -> Iterator[dict[str, Any]]:
    channel = f"elhs-test-{next(CHANNELS)}"
    params = from_mapping({"preset": "bench", "controller.name": "pid"})
    b = BridgeParams()
    emu_bus = can.Bus(interface="virtual", channel=channel)
    bridge_bus = can.Bus(interface="virtual", channel=channel)
    out: dict[str, Any] = {"params": params, "b": b, "emu_bus": emu_bus, "bus": bridge_bus}
    yield out
    for key in ("notifiers",):
        for n in out.get(key, []):
            n.stop()
    if "stop" in out:
        out["stop"].set()
        out["thread"].join(timeout=5)
    emu_bus.shutdown()
    bridge_bus.shutdown()


def send(bus: can.BusABC, frames: list[Frame]) -> None:
    for f in frames:
        bus.send(can.Message(arbitration_id=f.frame_id, data=f.data, is_extended_id=False))


def start_emulator(rig: dict[str, Any], lockstep: bool, steps: int, **faults: Any) -> Emulator:
    emu = Emulator(rig["emu_bus"], rig["params"], rig["b"], lockstep, steps, Faults(**faults))
    rig.setdefault("notifiers", []).append(can.Notifier(rig["emu_bus"], [emu.on_message]))
    stop = threading.Event()
    thread = threading.Thread(target=emu.run, args=(stop,), daemon=True)
    thread.start()
    rig.update(stop=stop, thread=thread)
    return emu


def test_the_daq_output_watchdog_makes_the_valve_safe_when_the_bridge_goes_silent(
    rig: dict[str, Any],
) -> None:
    bus = rig["bus"]
    core = make_core(output_watchdog_ms=20)
    emu = start_emulator(rig, lockstep=False, steps=100_000)

    send(bus, [core.config_frame()])
    deadline = time.monotonic() + 5
    armed = False
    sent_until = time.monotonic() + 0.3
    while time.monotonic() < deadline:
        msg = bus.recv(0.01)
        if msg is None:
            continue
        now = time.monotonic()
        for s in core.on_frame(msg.arbitration_id, bytes(msg.data), now):
            if not armed:
                armed = core.arm(now)[0]
            if now < sent_until:
                send(bus, core.on_command(2.0, s.seq, now, True))  # then the bridge "dies"
        if now > sent_until + 0.2:
            break
    assert armed and emu.counters["setpoints"] > 50
    assert emu.counters["watchdog_trips"] >= 1 and emu.tripped  # (a stall while fed trips too)
    applied = [u for (_, u, _, t) in emu.log]
    t_of = [t for (_, _, _, t) in emu.log]
    assert max(applied) == pytest.approx(2.0, abs=0.01)
    # never late: no output held past the deadline (the last setpoint + 20 ms), whenever
    # the emulator's ticks came; each tick's output is held for one period
    deadline = emu.output_deadline_s()
    assert emu.watchdog_s == 0.020
    late = [(t, u) for t, u in zip(t_of, applied, strict=True) if t + emu.dt_s > deadline and u]
    assert not late, (deadline, late[:5])
    last_fed = max(t for t, u in zip(t_of, applied, strict=True) if u != 0.0)
    assert all(u == 0.0 for t, u in zip(t_of, applied, strict=True) if t > last_fed)


STEPS = 300


def run_lockstep_loop(rig: dict[str, Any], **faults: Any) -> tuple[BridgeCore, Emulator, list[int]]:
    """A lockstep loop of STEPS samples against the faulty emulator: each published sample
    is complete and valid and gets 0.2 sin(0.05 k) V (within the soft stroke limits);
    then every sample must have been stepped with the command given for it."""
    bus = rig["bus"]
    core = make_core(lockstep=True)
    emu = start_emulator(rig, lockstep=True, steps=STEPS, **faults)
    send(bus, [core.config_frame()])
    commanded: dict[int, float] = {}
    published: list[int] = []
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and emu.k < STEPS:
        msg = bus.recv(0.05)
        if msg is None:
            continue
        now = time.monotonic()
        for s in core.on_frame(msg.arbitration_id, bytes(msg.data), now):
            assert s.flags == 0 or s.seq == 0, s  # a published sample is complete and valid
            published.append(s.seq)
            if core.state != ARMED:
                assert core.arm(now)[0]
            u = 0.2 * math.sin(0.05 * s.seq)
            commanded[s.seq] = u
            send(bus, core.on_command(u, s.seq, now, True))
    assert emu.k == STEPS, f"stepped {emu.k} of {STEPS}"
    # the emulator goes on holding the last sample: stop it, then the bridge reads every
    # frame still on the bus, so that its counts cover all the emulator sent
    rig["stop"].set()
    rig["thread"].join(timeout=10)
    assert not rig["thread"].is_alive()
    while (msg := bus.recv(0)) is not None:
        core.on_frame(msg.arbitration_id, bytes(msg.data), time.monotonic())
    assert core.counters.get("soft_limit_cuts", 0) == 0
    # what the valve got, sample by sample, is what was commanded for that sample
    applied = {int(k): u for (k, u, _, _) in emu.log}
    for k in range(STEPS):
        assert applied[k] == pytest.approx(commanded[k], abs=0.5 * 10 / 32767), k
    return core, emu, published


def test_lockstep_loop_survives_dropped_and_corrupted_sensor_frames(
    rig: dict[str, Any],
) -> None:
    """The emulator drops 5 % and corrupts 5 % of its frames: the bridge refuses the bad
    ones by reason, the lockstep hold repeats a sample until it is complete, and the loop
    runs every sample with the commands the controller gave (nothing invalid applied)."""
    core, emu, _ = run_lockstep_loop(rig, drop=0.05, corrupt=0.05, seed=4)
    c = core.checker.counters
    assert emu.counters["corrupted"] > 10 and emu.counters["dropped"] > 10
    assert c["bad_crc"] == emu.counters["corrupted"]  # CRC-8 catches every single-bit flip
    assert c["counter_jump"] > 0  # the frame after a lost or refused one is not used either


def test_lockstep_loop_survives_duplicated_and_delayed_sensor_frames(
    rig: dict[str, Any],
) -> None:
    """The emulator sends 5 % of its frames twice and holds 5 % back by 2 ms: every
    second copy is refused as a repeated alive counter (never used twice), a late frame
    is still used, and every sample is stepped with the command given for it."""
    core, emu, published = run_lockstep_loop(
        rig, duplicate=0.05, delay_rate=0.05, delay_ms=2.0, seed=5
    )
    c = core.checker.counters
    assert emu.counters["duplicated"] > 10 and emu.counters["delayed"] > 10
    assert c["repeated_counter"] == emu.counters["duplicated"]  # each copy refused
    assert c["bad_crc"] == 0 and c["counter_jump"] == 0  # a late frame is in order, used
    assert published == sorted(set(published))  # no sample published twice


@pytest.mark.parametrize("fault", ["silent_sensor", "bus_off"])
def test_a_silent_sensor_or_a_bus_off_trips_the_sensor_watchdog_within_its_timeout(
    rig: dict[str, Any], fault: str
) -> None:
    """Real time against the emulator: after 0.3 s frame B goes silent (or the whole bus
    is off for 0.5 s); the bridge must latch a sensor-watchdog fault and send the safe
    setpoint no later than its timeout (50 ms here) plus a few periods of jitter."""
    bus = rig["bus"]
    # the command watchdog longer, so that the sensor watchdog is the one that must act
    core = make_core(sensor_timeout_s=0.05, command_timeout_s=0.1)
    faults = (
        {"silent_sensor": "B", "fault_after_s": 0.3}
        if fault == "silent_sensor"
        else {"bus_off_after_s": 0.3, "bus_off_s": 0.5}
    )
    emu = start_emulator(rig, lockstep=False, steps=100_000, **faults)

    def send_setpoints(frames: list[Frame]) -> list[dict[str, float]]:
        send(bus, frames)
        return setpoints(core, [f for f in frames if f.frame_id == core.codec.frame_id(SETPOINT)])

    send(bus, [core.config_frame()])
    last_frame_t = {"A": 0.0, "B": 0.0}
    tripped_at = None
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and tripped_at is None:
        msg = bus.recv(0.002)
        now = time.monotonic()
        if msg is not None:
            if msg.arbitration_id == core.codec.frame_id(SENSORS_B):
                last_frame_t["B"] = now
            if msg.arbitration_id == core.codec.frame_id(SENSORS_A):
                last_frame_t["A"] = now
            for s in core.on_frame(msg.arbitration_id, bytes(msg.data), now):
                if core.state == DISARMED and not core.faults:
                    assert core.arm(now)[0]
                send(bus, core.on_command(0.1, s.seq, now, True))
        sent = send_setpoints(core.tick(now))
        if core.state == FAULT:
            tripped_at = now
            assert sent and sent[0]["Enable"] == 0 and sent[0]["SetpointVoltage"] == 0.0
    assert tripped_at is not None, core.faults
    assert any("sensor watchdog" in f for f in core.faults), core.faults
    silent_since = last_frame_t["B"] if fault == "silent_sensor" else max(last_frame_t.values())
    assert tripped_at - silent_since <= 0.05 + 0.02, tripped_at - silent_since
    assert emu.counters["frames_sent"] > 100
