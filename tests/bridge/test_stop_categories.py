"""The bridge's safe stops (docs/safety.md, IEC 60204-1 categories). A fault of the
commands with a trusted position is a category 2 stop: the bridge answers every
sample with the valve side's position hold (Enable 1, hydraulics on), without the
controller, until the operator acts; without a trusted position it is category 0
(0 V, Enable 0, HydraulicEnable 0). Logic only: every time is given."""

from __future__ import annotations

from typing import Any

from bridge_samples import make_core, sensor_frames

from elhs_core.flags import FLAG_SAFE_COMMAND_ACTIVE, FLAG_SAFE_HOLD
from elhs_core.params import SafeStopParams
from elhs_core.valve_side import StopCategory
from elhs_daq_bridge.bridge_core import ARMED, DISARMED, FAULT, BridgeCore, Frame
from elhs_daq_bridge.frames import SETPOINT

DT = 1e-3
STOP = SafeStopParams()
BROKEN_WIRE_M = -0.3  # 0 V at the position input: below its 0.05 V, a broken wire


def setpoints(core: BridgeCore, frames: list[Frame]) -> list[dict[str, float]]:
    out = []
    for f in frames:
        decoded = core.codec.decode(f.frame_id, f.data)
        if decoded is not None and decoded[0] == SETPOINT:
            out.append(decoded[1])
    return out


def step(core: BridgeCore, k: int, x: float, command: bool = True) -> list[dict[str, float]]:
    """Sample k at position x (1 ms apart), answered with 0.5 V when ``command``; the
    setpoints the bridge sent for it (its own, and the command's)."""
    t = k * DT
    sent: list[Frame] = []
    for f in sensor_frames(core, k, x=x):
        for s in core.on_frame(f.frame_id, f.data, t):
            sent += core.sample_frames(s, t)
            if command:
                sent += core.on_command(0.5, s.seq, t, True)
    sent += core.tick(t + DT / 2)
    return setpoints(core, sent)


def holding_core(**changes: Any) -> tuple[BridgeCore, int]:
    """Armed on samples 0..9 at 10 mm, then the controller falls silent: the command
    watchdog's fault, a category 2 stop. The next sample's seq."""
    core = make_core(stop=STOP, **changes)
    for k in range(10):
        step(core, k, 0.010)
        if k == 0:
            assert core.arm(0.0)[0], core.events
    k = 10
    while core.state == ARMED:
        step(core, k, 0.010, command=False)
        k += 1
    assert core.stop is StopCategory.HOLD, core.events
    return core, k


def test_a_silent_controller_is_a_category_2_stop_that_holds_the_rod() -> None:
    core, k = holding_core()
    assert core.state == FAULT and core.faults[0].startswith("command watchdog")
    assert "safe stop: category 2, the rod held where it is" in core.events
    # the rod pushed 0.2 mm above where it was held: pushed back, Enable and hydraulics on
    (sp,) = step(core, k, 0.0102, command=False)
    assert sp["Enable"] == 1 and sp["HydraulicEnable"] == 1
    assert abs(sp["SetpointVoltage"] - (-STOP.hold_gain_v_m * 0.0002)) < 5e-3
    # the next sample carries what the valve had: the hold, flagged as such
    step(core, k + 1, 0.0102, command=False)
    s = core._last_sample
    assert s is not None and s.flags & FLAG_SAFE_COMMAND_ACTIVE and s.flags & FLAG_SAFE_HOLD
    # the controller's commands do not end it: the operator does
    assert step(core, k + 2, 0.0102)[0]["SetpointVoltage"] < 0
    assert core.state == FAULT
    assert core.arm((k + 3) * DT)[0]
    assert core.state == ARMED and core.stop is StopCategory.OFF


def test_a_dead_position_sensor_stops_category_0_within_one_period() -> None:
    """Armed: a sample whose position the DAQ cannot measure (a broken wire) is a
    fault at once, Enable 0 and HydraulicEnable 0 for that very sample. Holding: the
    hold ends on it the same way."""
    core = make_core(stop=STOP)
    for k in range(10):
        step(core, k, 0.010)
        if k == 0:
            assert core.arm(0.0)[0]
    sent = step(core, 10, BROKEN_WIRE_M)
    assert core.state == FAULT and core.stop is StopCategory.OFF
    assert sent and all(sp["Enable"] == 0 and sp["HydraulicEnable"] == 0 for sp in sent), sent
    assert any(f.startswith("position not measured") for f in core.faults), core.faults
    core, k = holding_core()
    sent = step(core, k, BROKEN_WIRE_M, command=False)
    assert sent == [{**sent[0], "SetpointVoltage": 0.0, "Enable": 0, "HydraulicEnable": 0}], sent
    assert core.stop is StopCategory.OFF
    assert "safe stop: category 0 (the hold ended: position not trusted)" in core.events


def test_a_silent_sensor_ends_the_hold_and_the_operator_stop_is_category_0() -> None:
    core, k = holding_core()
    t = (k + 10) * DT  # no sensor frame for 10 ms: the hold cannot go on
    sent = setpoints(core, core.tick(t))
    assert sent and sent[0]["Enable"] == 0 and sent[0]["HydraulicEnable"] == 0
    assert core.stop is StopCategory.OFF
    assert any(f.startswith("sensor watchdog") for f in core.faults), core.faults
    core, k = holding_core()
    sent = setpoints(core, core.disarm("operator (~/disarm)"))
    assert core.state == DISARMED and core.stop is StopCategory.OFF
    assert sent[0]["Enable"] == 0 and sent[0]["HydraulicEnable"] == 0
    assert step(core, k, 0.010, command=False)[0]["HydraulicEnable"] == 0


def test_faults_of_the_sensors_or_the_hydraulics_are_category_0() -> None:
    core = make_core(stop=STOP, over_pressure_pa=16.2e6)
    for k in range(5):
        step(core, k, 0.010)
        if k == 0:
            assert core.arm(0.0)[0]
    sent = []
    t = 5 * DT
    for f in sensor_frames(core, 5, x=0.010, p=16.5e6):  # plausible, above the trip
        for s in core.on_frame(f.frame_id, f.data, t):
            sent += setpoints(core, core.sample_frames(s, t))
    assert core.state == FAULT and core.stop is StopCategory.OFF
    assert sent and sent[0]["HydraulicEnable"] == 0
    # no hold configured (safe_stop.hold_gain_v_m 0): a silent controller is category 0
    core = make_core()
    for k in range(10):
        step(core, k, 0.010)
        if k == 0:
            assert core.arm(0.0)[0]
    k = 10
    while core.state == ARMED:
        step(core, k, 0.010, command=False)
        k += 1
    assert core.stop is StopCategory.OFF
    assert step(core, k, 0.010, command=False)[0]["Enable"] == 0
