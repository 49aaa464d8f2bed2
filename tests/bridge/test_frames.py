"""DBC frames of the bench: round trips with the calibration, CRC and alive counter."""

from __future__ import annotations

import math
import random

import cantools
import pytest

from elhs_core.node_params import BridgeParams
from elhs_daq_bridge.frames import (
    SENSORS_A,
    SENSORS_B,
    SETPOINT,
    Calibration,
    Codec,
    FrameChecker,
    crc8_j1850,
)

LSB_V = 10.0 / 65536


@pytest.fixture(scope="module")
def codec() -> Codec:
    return Codec()


def test_crc8_j1850_check_value() -> None:
    # the standard check value of CRC-8/SAE-J1850 for "123456789"
    assert crc8_j1850(b"123456789") == 0x4B


def test_crc8_table_matches_the_bitwise_definition() -> None:
    def bitwise(data: bytes) -> int:
        crc = 0xFF
        for byte in data:
            crc ^= byte
            for _ in range(8):
                crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        return crc ^ 0xFF

    rng = random.Random(5)
    for n in range(1, 12):
        for _ in range(200):
            data = bytes(rng.randrange(256) for _ in range(n))
            assert crc8_j1850(data) == bitwise(data)


def test_one_encode_gives_the_bytes_cantools_packs_with_the_crc(codec: Codec) -> None:
    """Encoding packs once and puts the CRC into its byte: the same bytes as cantools
    packing every signal, the CRC included (each frame of the DBC, random values)."""
    rng = random.Random(11)
    for msg in codec.db.messages:
        for _ in range(100):
            values = {
                s.name: (
                    rng.randint(int(s.minimum), int(s.maximum))
                    if s.is_float is False and s.scale == 1
                    else rng.uniform(s.minimum, s.maximum)
                )
                for s in msg.signals
                if s.name not in ("CRC", "AliveCounter")
            }
            counter = rng.randrange(16)
            fast = codec.encode_with_counter(msg.name, values, counter)
            both = {**values, "AliveCounter": counter, "CRC": 0}
            raw = bytes(msg.encode(both, strict=True))
            both["CRC"] = crc8_j1850(bytes((msg.frame_id & 0xFF, msg.frame_id >> 8)) + raw[:7])
            assert fast == bytes(msg.encode(both, strict=True)), msg.name


def test_the_compiled_plans_pack_and_unpack_as_cantools(codec: Codec) -> None:
    """Every frame of the bench's DBC has a plan; on random values and random bytes it
    gives cantools' bytes and cantools' values, and refuses what cantools' strict
    encode refuses (out of range, a signal missing, an unknown one)."""
    rng = random.Random(17)
    for msg in codec.db.messages:
        plan = codec.plans[msg.frame_id]
        assert plan is not None, msg.name
        for _ in range(300):
            values = {
                s.name: (
                    rng.randint(int(s.minimum), int(s.maximum))
                    if s.scale == 1
                    else rng.uniform(s.minimum, s.maximum)
                )
                for s in msg.signals
            }
            assert bytes(plan.encode(values)) == bytes(msg.encode(values, strict=True))
            data = bytes(rng.randrange(256) for _ in range(msg.length))
            want = {k: float(v) for k, v in msg.decode(data, decode_choices=False).items()}
            assert plan.decode(data) == want, msg.name
        good = {s.name: s.minimum for s in msg.signals}
        first = msg.signals[0]
        for bad in (
            {**good, first.name: first.maximum + 1},
            {**good, first.name: first.minimum - 1},
            {k: v for k, v in good.items() if k != first.name},
            {**good, "NoSuchSignal": 0},
        ):
            with pytest.raises(cantools.database.EncodeError):
                msg.encode(bad, strict=True)
            with pytest.raises(cantools.database.EncodeError):
                plan.encode(bad)


def test_sensor_round_trip_through_the_calibration(codec: Codec) -> None:
    cal = Calibration.from_params(BridgeParams())
    checker = FrameChecker(codec)
    rng = random.Random(3)
    for i in range(200):
        x = rng.uniform(-0.0025, 0.0225)
        p1, p2 = rng.uniform(0.1e6, 16e6), rng.uniform(0.1e6, 16e6)
        a = codec.encode(
            SENSORS_A,
            {
                "PositionVoltage": cal.position.to_volts(x),
                "P1Voltage": cal.p1.to_volts(p1),
                "SampleSeq": i,
                "AdcFault": 0,
                "SetpointCounter": 0,
            },
        )
        name, sig = checker.check(codec.frame_id(SENSORS_A), a)  # type: ignore[misc]
        assert name == SENSORS_A and sig["SampleSeq"] == i
        # one ADC count: 10 V / 65536 -> 7.63 um and 458 Pa
        assert abs(cal.position.to_si(sig["PositionVoltage"]) - x) <= 0.5 * LSB_V * 0.05 + 1e-12
        assert abs(cal.p1.to_si(sig["P1Voltage"]) - p1) <= 0.5 * LSB_V * 3e6 + 1e-6
        b = codec.encode(
            SENSORS_B,
            {
                "P2Voltage": cal.p2.to_volts(p2),
                "SupplyVoltage": cal.supply.to_volts(16e6),
                "SampleSeq": i,
                "AdcFault": 0,
                "OutputOff": 0,
            },
        )
        assert checker.check(codec.frame_id(SENSORS_B), b) is not None
    assert checker.counters["used"] == 400


def test_a_voltage_outside_the_channel_range_is_not_a_value() -> None:
    cal = Calibration.from_params(BridgeParams())
    assert math.isnan(cal.position.to_si(0.0))  # below position_min_v: a broken wire
    assert math.isnan(cal.position.to_si(10.0))
    assert cal.position.to_si(5.0) == 0.0


def test_strict_encoding_refuses_an_out_of_range_setpoint(codec: Codec) -> None:
    with pytest.raises(cantools.database.EncodeError):
        codec.encode(
            SETPOINT, {"SetpointVoltage": 12.0, "Enable": 1, "HydraulicEnable": 1, "SampleSeq": 0}
        )


def test_every_bad_frame_is_refused_by_reason(codec: Codec) -> None:
    checker = FrameChecker(codec)
    fid = codec.frame_id(SETPOINT)
    good = [
        codec.encode(
            SETPOINT, {"SetpointVoltage": 1.0, "Enable": 1, "HydraulicEnable": 1, "SampleSeq": k}
        )
        for k in range(4)
    ]
    assert checker.check(fid, good[0]) is not None
    flipped = bytearray(good[1])
    flipped[0] ^= 0x04
    assert checker.check(fid, bytes(flipped)) is None
    assert checker.counters["bad_crc"] == 1
    assert checker.check(fid, good[1]) is not None  # the real one still passes
    assert checker.check(fid, good[1]) is None  # the same counter again
    assert checker.counters["repeated_counter"] == 1
    assert checker.check(fid, good[3]) is None  # counter 3 after 1: one frame lost
    assert checker.counters["counter_jump"] == 1
    assert checker.check(fid, good[1][:7]) is None
    assert checker.counters["bad_length"] == 1
    assert checker.check(0x7FF, good[1]) is None
    assert checker.counters["unknown_id"] == 1
    assert checker.check(fid, good[1], is_remote=True) is None
    assert checker.counters["unknown_id"] == 2


def test_the_counter_wraps_at_16(codec: Codec) -> None:
    checker = FrameChecker(codec)
    fid = codec.frame_id(SENSORS_A)
    frames = [
        codec.encode_with_counter(
            SENSORS_A,
            {
                "PositionVoltage": 5.0,
                "P1Voltage": 2.0,
                "SampleSeq": k,
                "AdcFault": 0,
                "SetpointCounter": 0,
            },
            k % 16,
        )
        for k in range(40)
    ]
    assert all(checker.check(fid, f) is not None for f in frames)
