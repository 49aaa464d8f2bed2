"""A sample carries the setpoint the DAQ says drove the valve, not the bridge's belief.

A valve frame that reaches the DAQ after its tick leaves the one before it applied over
that period. The DAQ names the frame that drove each period (``SetpointCounter`` of
DAQ_SENSORS_A: its alive counter mod 8; ``OutputOff`` of DAQ_SENSORS_B when its
output was off) and the bridge puts that frame's setpoint in the sample's
``valve_command_v``, the input the EDO and identification take (docs/bridge.md).
"""

from __future__ import annotations

from typing import Any

from bridge_samples import make_core, sensor_frames

from elhs_core.flags import FLAG_SAFE_COMMAND_ACTIVE
from elhs_daq_bridge.bridge_core import ARMED, BridgeCore, Frame
from elhs_daq_bridge.frames import SETPOINT, SETPOINT_COUNTER_MOD

DT = 1e-3
LSB_V = 20.0 / 65536  # VALVE_SETPOINT's SetpointVoltage: 16 bits over +-10 V


def feed(core: BridgeCore, frames: list[Frame], now: float) -> list[Any]:
    out: list[Any] = []
    for f in frames:
        out += core.on_frame(f.frame_id, f.data, now)
    return out


def sent(core: BridgeCore, frames: list[Frame]) -> tuple[float, int]:
    """The setpoint and alive counter of the one valve frame among ``frames``."""
    fid = core.codec.frame_id(SETPOINT)
    (frame,) = [f for f in frames if f.frame_id == fid]
    sig = core.codec.messages[SETPOINT].decode(frame.data)
    return float(sig["SetpointVoltage"]), int(sig["AliveCounter"])


def armed() -> tuple[BridgeCore, int]:
    core = make_core()
    for k in range(10):
        for s in feed(core, sensor_frames(core, k), k * DT):
            if core.state != ARMED:
                assert core.arm(k * DT)[0], core.events
            core.on_command(0.5, s.seq, k * DT, True)
    assert core.state == ARMED
    return core, 10


def test_the_sample_carries_the_setpoint_of_the_frame_the_daq_names() -> None:
    core, k = armed()
    lag = [0, 0, 1, 0, 2, 1, 0, 3, 0, 5, 0, 0]  # frames since the one the DAQ applied
    history: list[tuple[float, int]] = []
    for i, behind in enumerate(lag):
        t = (k + i) * DT
        named = history[-1 - behind] if history else None
        frames = sensor_frames(core, k + i, driven_by=None if named is None else named[1])
        (s,) = feed(core, frames, t)
        if named is not None:  # the frame's 16-bit setpoint: within one count (0.3 mV)
            assert abs(s.valve_command_v - named[0]) < LSB_V, (i, behind)
        history.append(sent(core, core.on_command(0.1 * (i + 1), s.seq, t, True)))
    assert len({v for v, _ in history}) == len(lag)  # every setpoint told apart
    assert core.counters["late_setpoints"] == sum(b > 0 for b in lag[1:])


def test_two_frames_answering_one_sample_are_told_apart() -> None:
    """A stale-state safe command after the controller's command answers the same
    sample: the DAQ's counter says which of the two it applied."""
    core, k = armed()
    (s,) = feed(core, sensor_frames(core, k), k * DT)
    first = sent(core, core.on_command(1.5, s.seq, k * DT, True))
    second = sent(core, core.on_command(1.2, s.seq, k * DT + 4e-4, True))
    assert first[1] != second[1]
    for named in (first, second):
        (s,) = feed(core, sensor_frames(core, k + 1, driven_by=named[1]), (k + 1) * DT)
        assert abs(s.valve_command_v - named[0]) < LSB_V
        k += 1


def test_an_output_off_is_the_valve_at_null() -> None:
    core, k = armed()
    (s,) = feed(core, sensor_frames(core, k), k * DT)
    core.on_command(1.5, s.seq, k * DT, True)
    frames = sensor_frames(core, k + 1)
    b = core.codec.messages["DAQ_SENSORS_B"]
    sig = b.decode(frames[1].data)
    frames[1] = Frame(
        frames[1].frame_id,
        core.codec.encode_with_counter(
            "DAQ_SENSORS_B",
            {**{n: sig[n] for n in sig if n not in ("AliveCounter", "CRC")}, "OutputOff": 1},
            int(sig["AliveCounter"]),
        ),
    )
    (s,) = feed(core, frames, (k + 1) * DT)
    assert s.valve_command_v == 0.0 and s.flags & FLAG_SAFE_COMMAND_ACTIVE


def test_the_counter_wraps_at_eight() -> None:
    assert SETPOINT_COUNTER_MOD == 8
    core, k = armed()
    for i in range(20):  # more frames than the counter tells apart: the newest count
        (s,) = feed(core, sensor_frames(core, k + i), (k + i) * DT)
        v, _ = sent(core, core.on_command(0.05 * i, s.seq, (k + i) * DT, True))
    (s,) = feed(core, sensor_frames(core, k + 20), (k + 20) * DT)
    assert abs(s.valve_command_v - v) < LSB_V


def test_a_sample_of_a_backlog_takes_the_frame_sent_before_it_arrived() -> None:
    """The bridge stalled: samples waited in the socket while it went on sending. The
    frame a queued sample names is the newest with that counter sent before the sample
    arrived, not a newer one of the backlog's that wrapped the counter."""
    core, k = armed()
    (s,) = feed(core, sensor_frames(core, k), k * DT)
    driving = sent(core, core.on_command(2.0, s.seq, k * DT, True))
    arrived = (k + 1) * DT
    for i in range(SETPOINT_COUNTER_MOD + 3):  # later frames, one of them the same counter
        core.on_command(0.1 * i, s.seq, arrived + (i + 1) * DT, True)
    (s,) = feed(core, sensor_frames(core, k + 1, driven_by=driving[1]), arrived)
    assert abs(s.valve_command_v - driving[0]) < LSB_V
