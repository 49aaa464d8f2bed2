"""The bridge core and the sensor frames of one sample, as the bench DAQ sends them
(for the bridge's tests)."""

from __future__ import annotations

import dataclasses
from typing import Any

from elhs_core.model import ModelParams
from elhs_core.node_params import BridgeParams
from elhs_core.params import LimitsParams, SafeStopParams
from elhs_daq_bridge.bridge_core import BridgeCore, Frame
from elhs_daq_bridge.frames import (
    SENSORS_A,
    SENSORS_B,
    SETPOINT,
    SETPOINT_COUNTER_MOD,
    Calibration,
    Codec,
)


def make_core(
    lockstep: bool = False, stop: SafeStopParams | None = None, **changes: Any
) -> BridgeCore:
    """The bench's bridge core: its limits and the model's supply pressure, as the node
    builds it, and the safe stop ``stop`` (None: no hold, every stop category 0);
    ``changes`` to the bridge parameters."""
    b = dataclasses.replace(BridgeParams(), **changes)
    return BridgeCore(
        Codec(),
        Calibration.from_params(b),
        b,
        lockstep=lockstep,
        limits=LimitsParams(),
        supply_pa=ModelParams().supply_pressure_pa,
        hold_gain_v_m=stop.hold_gain_v_m if stop else 0.0,
        hold_max_v=stop.hold_max_v if stop else 0.0,
    )


def sensor_frames(
    core: BridgeCore,
    seq: int,
    x: float = 0.005,
    p: float = 8e6,
    p1: float | None = None,
    driven_by: int | None = None,
) -> list[Frame]:
    """``driven_by``: the alive counter of the setpoint frame the DAQ says drove the valve
    over the period (its SetpointCounter; None: the last frame the bridge sent, on time)."""
    counter = core.codec.last_counter(SETPOINT) if driven_by is None else driven_by
    cal = core.calibration
    c = core.codec
    a = c.encode(
        SENSORS_A,
        {
            "PositionVoltage": cal.position.to_volts(x),
            "P1Voltage": cal.p1.to_volts(p if p1 is None else p1),
            "SampleSeq": seq,
            "AdcFault": 0,
            "SetpointCounter": counter % SETPOINT_COUNTER_MOD,
        },
    )
    b = c.encode(
        SENSORS_B,
        {
            "P2Voltage": cal.p2.to_volts(p),
            "SupplyVoltage": cal.supply.to_volts(16e6),
            "SampleSeq": seq,
            "AdcFault": 0,
            "OutputOff": 0,
        },
    )
    return [Frame(c.frame_id(SENSORS_A), a), Frame(c.frame_id(SENSORS_B), b)]
