"""The generated elhs_msgs classes match the interface the nodes are written against.

In-process checks (no DDS link): field names and types, the header, the bit-flag
constants, and a CDR serialise/deserialise round trip of every message type.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from elhs_msgs import msg as elhs

F64 = "double"
U32 = "uint32"
U64 = "uint64"
STR = "string"
HEADER = "std_msgs/Header"

FIELDS: dict[str, dict[str, str]] = {
    "CylinderState": {
        "header": HEADER,
        "seq": U64,
        "position_m": F64,
        "p1_pa": F64,
        "p2_pa": F64,
        "supply_pressure_pa": F64,
        "valve_command_v": F64,
        "flags": U32,
    },
    "ValveCommand": {
        "header": HEADER,
        "voltage_v": F64,
        "state_seq": U64,
        "controller": STR,
        "flags": U32,
    },
    "ObserverEstimate": {
        "header": HEADER,
        "state_seq": U64,
        "position_m": F64,
        "velocity_m_s": F64,
        "acceleration_m_s2": F64,
        "disturbance_m_s3": F64,
        "adaptive_gain": F64,
        "diff_position_m": F64,
        "diff_velocity_m_s": F64,
        "diff_acceleration_m_s2": F64,
        "flags": U32,
    },
    "ControllerStatus": {
        "header": HEADER,
        "state_seq": U64,
        "controller": STR,
        "trajectory": STR,
        "reference_m": F64,
        "reference_velocity_m_s": F64,
        "reference_acceleration_m_s2": F64,
        "reference_jerk_m_s3": F64,
        "error_m": F64,
        "ppf_upper_m": F64,
        "ppf_lower_m": F64,
        "z1": F64,
        "sliding_variable": F64,
        "command_unsaturated_v": F64,
        "command_v": F64,
        "compute_time_s": F64,
        "flags": U32,
    },
    "PlantGroundTruth": {
        "header": HEADER,
        "seq": U64,
        "position_m": F64,
        "velocity_m_s": F64,
        "acceleration_m_s2": F64,
        "p1_pa": F64,
        "p2_pa": F64,
        "load_pressure_pa": F64,
        "spool_position": F64,
        "valve_command_applied_v": F64,
        "load_force_n": F64,
        "friction_force_n": F64,
        "disturbance_force_n": F64,
        "lumped_disturbance_m_s3": F64,
    },
}

CONSTANTS: dict[str, dict[str, int]] = {
    "CylinderState": {
        "FLAG_POSITION_INVALID": 1,
        "FLAG_P1_INVALID": 2,
        "FLAG_P2_INVALID": 4,
        "FLAG_SUPPLY_INVALID": 8,
        "FLAG_END_STOP": 16,
        "FLAG_SENSOR_FAULT": 32,
        "FLAG_SAFE_COMMAND_ACTIVE": 64,
        "FLAG_COMMAND_INVALID": 128,
        "FLAG_COMMAND_TIMEOUT": 256,
        "FLAG_COMMAND_REFUSED": 512,
        "FLAG_SAFE_HOLD": 1024,
    },
    "ValveCommand": {"FLAG_FAULT": 1, "FLAG_SATURATED": 2, "FLAG_SAFE_COMMAND": 4},
    "ObserverEstimate": {"FLAG_FAULT": 1, "FLAG_RESET": 2},
    "ControllerStatus": {
        "FLAG_FAULT": 1,
        "FLAG_SATURATED": 2,
        "FLAG_PPF_BOUNDARY": 4,
        "FLAG_STALE_STATE": 8,
        "FLAG_INVALID_STATE": 16,
        "FLAG_SAFE_COMMAND": 32,
        "FLAG_PPF_RESTART": 64,
        "FLAG_MODEL_MISMATCH": 128,
    },
    "PlantGroundTruth": {},
}


def _constants(cls: type) -> dict[str, int]:
    return {k: getattr(cls, k) for k in dir(cls) if k.startswith("FLAG_")}


def _sample_value(type_name: str, index: int) -> Any:
    if type_name == F64:
        return math.nan if index == 1 else index * 1.000000000001 - 3.5
    if type_name == U64:
        return 2**64 - 1 - index
    if type_name == U32:
        return 2**32 - 1 - index
    if type_name == STR:
        return f"value-{index}"
    raise AssertionError(type_name)


@pytest.mark.parametrize("name", sorted(FIELDS))
def test_fields_and_types(name: str) -> None:
    cls = getattr(elhs, name)
    assert cls.get_fields_and_field_types() == FIELDS[name]


@pytest.mark.parametrize("name", sorted(FIELDS))
def test_flag_constants(name: str) -> None:
    cls = getattr(elhs, name)
    constants = _constants(cls)
    assert constants == CONSTANTS[name]
    assert all(v & (v - 1) == 0 for v in constants.values()), "each flag is one bit"


@pytest.mark.parametrize("name", sorted(FIELDS))
def test_serialisation_round_trip(name: str) -> None:
    cls = getattr(elhs, name)
    sent = cls()
    sent.header.stamp.sec = 123
    sent.header.stamp.nanosec = 456
    sent.header.frame_id = "frame"
    values = {}
    for index, (field, type_name) in enumerate(FIELDS[name].items()):
        if field == "header":
            continue
        values[field] = _sample_value(type_name, index)
        setattr(sent, field, values[field])

    got = deserialize_message(serialize_message(sent), cls)

    assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == (
        123,
        456,
        "frame",
    )
    for field, value in values.items():
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(getattr(got, field)), field
        else:
            assert getattr(got, field) == value, field


def test_core_flag_bits_match_the_messages() -> None:
    """The ROS-free core uses the same bits as the messages it fills."""
    from elhs_core import valve_side
    from elhs_core.controllers import base
    from elhs_core.plant import FLAG_END_STOP
    from elhs_msgs.msg import ControllerStatus, CylinderState

    names = [n for n in base.__all__ if n.startswith("FLAG_")]
    assert len(names) == 8
    for name in names:  # every status bit of the core, under the same name in the .msg
        assert getattr(base, name) == getattr(ControllerStatus, name), name
    assert FLAG_END_STOP == CylinderState.FLAG_END_STOP
    from elhs_core import flags

    for name in [n for n in flags.__all__ if n.startswith("FLAG_")]:
        assert getattr(flags, name) == getattr(CylinderState, name), name
    from elhs_daq_bridge import bridge_core
    from elhs_msgs.msg import BridgeStatus

    assert (bridge_core.DISARMED, bridge_core.ARMED, bridge_core.FAULT) == (
        BridgeStatus.STATE_DISARMED,
        BridgeStatus.STATE_ARMED,
        BridgeStatus.STATE_FAULT,
    )
    for name in ("SAFE_COMMAND_ACTIVE", "COMMAND_INVALID", "COMMAND_TIMEOUT", "COMMAND_REFUSED"):
        assert getattr(valve_side, "FLAG_" + name) == getattr(CylinderState, "FLAG_" + name)


def test_bounded_sample_is_a_fixed_size_type() -> None:
    """The transport experiment's message has no string and no unbounded sequence (the
    condition for Fast DDS's data sharing)."""
    assert elhs.BoundedSample.get_fields_and_field_types() == {
        "stamp": "builtin_interfaces/Time",
        "seq": U64,
        "values": "double[6]",
        "flags": U32,
    }
