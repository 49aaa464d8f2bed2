"""Commissioning's logic without ROS: the bridge core's DAQ output watchdog test, and
each step's judge on made-up measurements (elhs_daq_bridge.commissioning)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bridge_samples import make_core, sensor_frames

from elhs_daq_bridge.bridge_core import ARMED, FAULT, BridgeCore
from elhs_daq_bridge.commissioning import (
    Cause,
    Pulse,
    Step,
    judge_bus,
    judge_estop,
    judge_first_motion,
    judge_polarity,
    judge_rest,
    judge_watchdog,
    two_point_calibration,
)
from elhs_daq_bridge.frames import SETPOINT, STATUS, frame_bits


def _armed() -> tuple[BridgeCore, float]:
    core = make_core()
    t = 1.0
    for f in sensor_frames(core, 0):
        core.on_frame(f.frame_id, f.data, t)
    ok, why, _ = core.arm(t)
    assert ok, why
    core.on_command(0.0, 0, t + 1e-4, True)
    return core, t + 1e-4


def _daq_status(core: BridgeCore, enabled: bool, t: float) -> None:
    data = core.codec.encode(
        STATUS,
        {
            "OutputWatchdogMs": 20,
            "WatchdogTripped": int(not enabled),
            "OutputEnabled": int(enabled),
            "Configured": 1,
            "AppliedVoltage": 0.0,
            "HydraulicEnabled": int(enabled),
        },
    )
    core.on_frame(core.codec.frame_id(STATUS), data, t)


def test_the_watchdog_test_starts_only_armed_at_0_v() -> None:
    core = make_core()
    assert "not armed" in core.start_watchdog_test(0.0)
    core, t = _armed()
    core.on_command(0.5, 1, t + 1e-3, True)
    core._sent_v = 0.5  # a valve frame of 0.5 V went out
    assert "0.500 V" in core.start_watchdog_test(t + 2e-3)
    assert not core.muted


def _loop(core: BridgeCore, t: float, seq: int, n: int, off_at: float = math.inf) -> list:
    """``n`` samples of 1 ms, each answered by a 0 V command; the DAQ reports its output
    off from ``off_at`` (its status every sample); the frames the core sent."""
    sent = []
    for k in range(n):
        now = t + k * 1e-3
        sent += core.tick(now)
        for f in sensor_frames(core, seq + k):
            for s in core.on_frame(f.frame_id, f.data, now):
                sent += core.sample_frames(s, now)
                sent += core.on_command(0.0, s.seq, now + 1e-4, True)
        _daq_status(core, now < off_at, now + 2e-4)
    return sent


def test_the_watchdog_test_silences_the_valve_and_measures_the_daqs_cut() -> None:
    core, t = _armed()
    last = core._sent_t
    assert core.start_watchdog_test(t) == "" and core.muted
    assert "a test is running" in core.start_watchdog_test(t)
    _loop(core, t + 1e-3, 1, 99, off_at=last + 0.0203)  # the DAQ cuts at 20.3 ms
    assert core.muted and core.state == ARMED  # the bridge sends nothing meanwhile
    frames = _loop(core, t + 0.1, 100, 3)  # three watchdog times, at least 100 ms: over
    assert not core.muted and core.state == FAULT
    decoded = [core.codec.decode(f.frame_id, f.data) for f in frames]
    assert decoded and all(
        d is not None and d[0] == SETPOINT and d[1]["Enable"] == 0 for d in decoded
    )
    after, text = core.watchdog_test or (None, "")
    assert after is not None and 0.0203 <= after <= 0.0203 + 1e-3 + 1e-9
    assert "ms after the last setpoint" in text
    assert any("DAQ output watchdog test done" in x for x in core.faults)


def test_a_daq_that_never_cuts_is_reported_as_such() -> None:
    core, t = _armed()
    assert core.start_watchdog_test(t) == ""
    _loop(core, t + 1e-3, 1, 110)
    after, text = core.watchdog_test or (0.0, "")
    assert after is None and "kept its output on" in text


def test_a_fault_or_a_disarm_ends_the_silence_at_once() -> None:
    core, t = _armed()
    core.start_watchdog_test(t)
    frames = core.disarm("operator")
    assert not core.muted and frames
    assert core.watchdog_test is not None and core.watchdog_test[1].startswith("aborted")
    core, t = _armed()
    core.start_watchdog_test(t)
    core.tick(t + 0.01)  # no command for 10 ms: the command watchdog (5 ms) trips
    assert not core.muted and core.state == FAULT


# -- the judges ------------------------------------------------------------------------------
def test_bus() -> None:
    bits = frame_bits(8)
    load = 3011 * bits / 1e6
    ok = judge_bus(1.0, 1000, 2010, 2000, {"bad_crc": 0}, 1000.0, load, load * 1.02)
    assert ok.passed and ok.step is Step.BUS
    assert judge_bus(1.0, 0, 0, 0, {}, 1000.0, load, 0.0).cause is Cause.NO_FRAMES
    crc = judge_bus(1.0, 1000, 2010, 1990, {"bad_crc": 10}, 1000.0, load, load)
    assert crc.cause is Cause.FRAME_ERRORS and "10 sensor frames refused" in crc.message
    slow = judge_bus(1.0, 500, 1000, 1000, {}, 1000.0, load, load / 2)
    assert slow.cause is Cause.FRAME_RATE


def _rest(**over: float) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(1)
    base = {"position_m": 0.010, "p1_pa": 8e6, "p2_pa": 8e6, "supply_pa": 16e6}
    base.update(over)
    return {k: v + rng.normal(0, 1e-6 if k == "position_m" else 1e4, 500) for k, v in base.items()}


def _judge_rest(values: dict[str, np.ndarray], invalid: int = 0) -> object:
    volts = {k: 1.0 for k in values}
    return judge_rest(values, volts, dict.fromkeys(values, invalid), (-0.0015, 0.0215), 16e6, 1.5e6)


def test_sensors_at_rest() -> None:
    assert _judge_rest(_rest()).passed  # type: ignore[attr-defined]
    cases = [
        (_rest(p1_pa=0.05e6), Cause.SENSOR_DEAD, "P1 reads 0.05 MPa"),
        (_rest(position_m=-0.005), Cause.POSITION_OFF, "-5.00 mm at rest"),
        (_rest(supply_pa=9e6), Cause.SUPPLY_OFF, "supply reads 9.00 MPa"),
        (_rest(p2_pa=19e6), Cause.PRESSURE_HIGH, "P2 reads 19.00 MPa"),
    ]
    for values, cause, text in cases:
        r = _judge_rest(values)
        assert r.cause is cause and text in r.message, (cause, r)  # type: ignore[attr-defined]
    assert _judge_rest(_rest(), invalid=3).cause is Cause.CHANNEL_INVALID  # type: ignore[attr-defined]
    noisy = _rest()
    noisy["position_m"] = noisy["position_m"] + np.random.default_rng(2).normal(0, 2e-4, 500)
    assert _judge_rest(noisy).cause is Cause.NOISY  # type: ignore[attr-defined]


def test_two_point_calibration() -> None:
    gain, offset = two_point_calibration(0.5, 9.5, -0.0025, 0.4475, 0.05)
    assert gain == pytest.approx(0.05) and offset == pytest.approx(0.55)
    with pytest.raises(ValueError, match="must be moved"):
        two_point_calibration(5.2, 5.2001, -0.0025, 0.0225, 0.05)  # a quantum apart: noise
    with pytest.raises(ValueError, match="wrong way round"):
        two_point_calibration(5.5, 5.0, -0.0025, 0.0225, 0.05)
    with pytest.raises(ValueError, match="more than twice off"):
        two_point_calibration(5.0, 5.1, -0.0025, 0.0225, 0.05)  # 0.25 m/V


def test_watchdog() -> None:
    assert judge_watchdog(0.0203, 0.020, 0.001).passed
    assert judge_watchdog(None, 0.020, 0.001).cause is Cause.WATCHDOG_OFF
    assert judge_watchdog(0.035, 0.020, 0.001).cause is Cause.WATCHDOG_LATE


def test_estop() -> None:
    assert judge_estop(0.002, False, "estop: latched", True, 0.001).passed
    assert judge_estop(None, False, "estop", True, 0.001).cause is Cause.ESTOP_IGNORED
    assert judge_estop(0.002, True, "", True, 0.001).cause is Cause.ESTOP_ARMS
    assert judge_estop(0.002, False, "estop", False, 0.001, "x").cause is Cause.BRIDGE_FAULT


def _pulse_trace(gain: float, swap: bool = False) -> tuple[np.ndarray, ...]:
    """A rod at 45 mm/s per +0.2 V x gain (and 2 mm/s of drift); the load pressure
    p1 - p2 follows the command's sign."""
    t = np.arange(-0.2, 0.8, 0.001)
    pulses = [
        Pulse(v, 0.1 + i * 0.15, 0.15 + i * 0.15, 0.02)
        for i, v in enumerate((0.2, -0.2, -0.2, 0.2))
    ]
    u = np.zeros_like(t)
    for p in pulses:
        u[(t >= p.start_s) & (t < p.end_s)] = p.volts
    v = gain * 0.225 * u - 0.002
    x = 0.010 + np.cumsum(v) * 0.001
    dp = 0.3e6 * np.sign(u)
    p1, p2 = 8e6 + dp, 8e6 - dp
    if swap:
        p1, p2 = p2, p1
    return t, x, p1, p2, np.array(pulses, dtype=object)


def test_polarity() -> None:
    t, x, p1, p2, pulses = _pulse_trace(1.0)
    ok = judge_polarity(t, x, p1, p2, list(pulses), 0.2e-3, 0.02e6)
    assert ok.passed, [c.line() for c in ok.checks if not c.passed]
    t, x, p1, p2, pulses = _pulse_trace(-1.0)
    assert judge_polarity(t, x, p1, p2, list(pulses), 0.2e-3, 0.02e6).cause is Cause.VALVE_REVERSED
    t, x, p1, p2, pulses = _pulse_trace(1.0, swap=True)
    assert (
        judge_polarity(t, x, p1, p2, list(pulses), 0.2e-3, 0.02e6).cause is Cause.PRESSURES_SWAPPED
    )
    t, x, p1, p2, pulses = _pulse_trace(0.001)
    assert judge_polarity(t, x, p1, p2, list(pulses), 0.2e-3, 0.02e6).cause is Cause.NO_MOTION
    aborted = judge_polarity(t, x, p1, p2, list(pulses), 0.2e-3, 0.02e6, "the rod reached -1.6 mm")
    assert aborted.cause is Cause.LIMIT


def test_first_motion() -> None:
    assert judge_first_motion(0.1e-3, 0.35e-3, 2e-3, "", 0).passed
    bad = judge_first_motion(0.9e-3, 1.5e-3, 2e-3, "", 0)
    assert bad.cause is Cause.TRACKING
    run = judge_first_motion(0.1e-3, 0.3e-3, 2e-3, "safety events: 5 safe commands", 4)
    assert run.cause is Cause.RUN_FAILED and "5 safe commands" in run.message
    assert math.isclose(run.checks[0].value, 0.1)
