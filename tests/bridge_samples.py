"""The bridge core and the sensor frames of one sample, as the bench DAQ sends them
(for the bridge's tests)."""

from __future__ import annotations

import dataclasses
from typing import Any

from elhs_core.node_params import BridgeParams
from elhs_daq_bridge.bridge_core import BridgeCore, Frame
from elhs_daq_bridge.frames import SENSORS_A, SENSORS_B, Calibration, Codec


def make_core(lockstep: bool = False, **changes: Any) -> BridgeCore:
    b = dataclasses.replace(BridgeParams(), **changes)
    return BridgeCore(Codec(), Calibration.from_params(b), b, lockstep=lockstep)


def sensor_frames(core: BridgeCore, seq: int, x: float = 0.005, p: float = 8e6) -> list[Frame]:
    cal = core.calibration
    c = core.codec
    a = c.encode(
        SENSORS_A,
        {
            "PositionVoltage": cal.position.to_volts(x),
            "P1Voltage": cal.p1.to_volts(p),
            "SampleSeq": seq,
            "AdcFault": 0,
        },
    )
    b = c.encode(
        SENSORS_B,
        {
            "P2Voltage": cal.p2.to_volts(p),
            "SupplyVoltage": cal.supply.to_volts(16e6),
            "SampleSeq": seq,
            "AdcFault": 0,
        },
    )
    return [Frame(c.frame_id(SENSORS_A), a), Frame(c.frame_id(SENSORS_B), b)]
