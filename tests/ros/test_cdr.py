"""elhs_ros.cdr packs the suite's stream messages into the very CDR rclpy makes.

Every byte of ``Encoder.encode(msg)`` is compared with
``rclpy.serialization.serialize_message(msg)`` (rmw_fastrtps' serializer), except the
alignment padding, which rclpy leaves uninitialised and the encoder zeroes. Values are
chosen where a wrong layout or conversion shows: the largest integers, a negative
zero, NaN, infinities, a subnormal, and strings whose lengths move every later field's
alignment (empty, one byte, four bytes, multi-byte UTF-8).
"""

from __future__ import annotations

import itertools
import math
import struct

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message, serialize_message

from elhs_msgs.msg import (
    BridgeStatus,
    ControllerStatus,
    CylinderState,
    ObserverEstimate,
    PlantGroundTruth,
    ValveCommand,
)
from elhs_ros.cdr import ENCAPSULATION, UnsupportedFieldError, encoder_for

STREAMS = (CylinderState, ObserverEstimate, ValveCommand, ControllerStatus, PlantGroundTruth)
FLOATS = (0.0, -0.0, 1.0e-310, -123.456789012345, 1.0e300, math.inf, -math.inf, math.nan)
INTS = {"uint64": (0, 1, 2**64 - 1), "uint32": (0, 7, 2**32 - 1)}
STRINGS = ("", "x", "abcd", "gismc_ppc", "sinus \u00e9t\u00e9 \u2713")


def _fill(msg: object, k: int) -> None:
    """Field values of case ``k`` (cycling through the edge values)."""
    for i, (name, kind) in enumerate(type(msg).get_fields_and_field_types().items()):
        if kind == "double":
            setattr(msg, name, FLOATS[(k + i) % len(FLOATS)])
        elif kind in INTS:
            setattr(msg, name, INTS[kind][(k + i) % len(INTS[kind])])
        elif kind == "string":
            setattr(msg, name, STRINGS[(k + i) % len(STRINGS)])
    header = msg.header  # type: ignore[attr-defined]
    header.stamp.sec = (-(2**31), 0, 1_797_935_312, 2**31 - 1)[k % 4]
    header.stamp.nanosec = (0, 999_999_999, 1)[k % 3]
    header.frame_id = STRINGS[(k + 2) % len(STRINGS)]


def _assert_rclpys(msg: object, ours: bytes) -> None:
    theirs = bytes(serialize_message(msg))
    assert len(ours) == len(theirs)
    pads = set(encoder_for(type(msg)).padding(msg))
    differ = [i for i in range(len(ours)) if i not in pads and ours[i] != theirs[i]]
    assert differ == [], f"{type(msg).__name__}: bytes {differ} differ"
    assert all(ours[i] == 0 for i in pads)


def _cases() -> list[tuple[type, int]]:
    return list(itertools.product(STREAMS, range(10)))


@pytest.mark.parametrize(("msg_type", "k"), _cases())
def test_every_byte_but_the_padding_is_rclpys(msg_type: type, k: int) -> None:
    msg = msg_type()
    _fill(msg, k)
    enc = encoder_for(msg_type)
    ours = enc.encode(msg)
    assert ours[:4] == ENCAPSULATION
    _assert_rclpys(msg, ours)
    # and rclpy reads it back to the same values (NaN as NaN: compare re-encoded bytes)
    assert enc.encode(deserialize_message(ours, msg_type)) == ours


def test_a_string_length_change_moves_the_later_fields() -> None:
    """The layout is cached per string length: a longer controller name must not reuse
    the shorter one's packing (every later double would be misaligned)."""
    enc = encoder_for(ValveCommand)
    msg = ValveCommand()
    msg.voltage_v, msg.state_seq, msg.flags = 1.25, 42, 3
    for name in ("pid", "gismc_ppc", "pid", ""):
        msg.controller = name
        out = enc.encode(msg)
        _assert_rclpys(msg, out)
        back = deserialize_message(out, ValveCommand)
        assert (back.controller, back.voltage_v, back.state_seq, back.flags) == (name, 1.25, 42, 3)


def test_values_outside_the_field_type_are_refused_as_rclpy_refuses_them() -> None:
    msg = CylinderState()
    msg.flags = 5
    enc = encoder_for(CylinderState)
    object.__setattr__(msg, "_flags", -1)  # bypass the setter's check, as a bug could
    with pytest.raises(struct.error):
        enc.encode(msg)


@pytest.mark.parametrize("msg_type", [DiagnosticArray, BridgeStatus])
def test_messages_it_cannot_lay_out_are_refused_when_the_encoder_is_built(
    msg_type: type,
) -> None:
    """Arrays and nested types other than the header (here: a sequence of statuses, a
    string array): refused at once, so ElhsNode.send publishes those as objects."""
    with pytest.raises(UnsupportedFieldError, match=msg_type.__name__):
        encoder_for(msg_type)
