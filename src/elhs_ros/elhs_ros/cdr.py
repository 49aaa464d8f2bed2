"""The suite's 1 kHz messages serialized in Python, without rclpy's message conversion.

``rclpy`` publishes serialized bytes as readily as message objects; a message object
costs a Python-to-C conversion of every field and the C serialization on every
publish (``make bench``: ``publish_us_per_sample_object_subscribed`` against
``publish_us_per_sample_cdr_subscribed``, :mod:`elhs_bringup.publish_bench`). These
encoders read the filled message's fields and pack them with one precompiled
:class:`struct.Struct` into the CDR that rmw_fastrtps sends (plain CDR, little
endian, XCDR1: a 4-byte encapsulation header, each primitive aligned to its size from
the end of that header, a string as its uint32 length with the NUL, its bytes and the
NUL). Padding bytes are zero. The topics stay the same ROS types: every subscriber,
``ros2 topic echo`` and the recorder read them as before; ``tests/ros/test_cdr.py``
checks every byte against ``rclpy.serialization.serialize_message``.

Only flat messages of ``std_msgs/Header``, strings and the fixed-size primitives
below are supported (the suite's stream messages); anything else is refused when the
encoder is built (:class:`UnsupportedFieldError`), never at publish time.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from operator import attrgetter
from typing import Any

__all__ = [
    "ENCAPSULATION",
    "Encoder",
    "UnsupportedFieldError",
    "encode_function",
    "encoder_for",
]

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, options 0

_PRIMITIVES = {  # ROS type -> (struct code, size = alignment)
    "double": ("d", 8),
    "float": ("f", 4),
    "int64": ("q", 8),
    "uint64": ("Q", 8),
    "int32": ("i", 4),
    "uint32": ("I", 4),
    "int16": ("h", 2),
    "uint16": ("H", 2),
    "int8": ("b", 1),
    "uint8": ("B", 1),
    "boolean": ("?", 1),
}


class UnsupportedFieldError(TypeError):
    """A message field this encoder does not lay out (nested, array, wide string)."""


def _flatten(msg_type: Any) -> list[tuple[tuple[str, ...], str]]:
    """(attribute path, ROS type) of every leaf field, in declaration order."""
    out: list[tuple[tuple[str, ...], str]] = []
    for name, kind in msg_type.get_fields_and_field_types().items():
        if kind == "std_msgs/Header":
            out += [((name, "stamp", "sec"), "int32"), ((name, "stamp", "nanosec"), "uint32")]
            out.append(((name, "frame_id"), "string"))
        elif kind == "builtin_interfaces/Time":
            out += [((name, "sec"), "int32"), ((name, "nanosec"), "uint32")]
        elif kind == "string" or kind in _PRIMITIVES:
            out.append(((name,), kind))
        else:
            raise UnsupportedFieldError(f"{msg_type.__name__}.{name}: {kind} is not supported")
    return out


class Encoder:
    """``encode(msg) -> bytes`` for one message type. The packing is compiled once per
    combination of string lengths (a publisher's strings rarely change), and ``encode``
    is generated code: one attribute read per field and one ``pack``."""

    def __init__(self, msg_type: type) -> None:
        self.msg_type = msg_type
        fields = _flatten(msg_type)
        self._kinds = [kind for _, kind in fields]
        self._paths = [".".join(("m", *path)) for path, _ in fields]
        self._packings: dict[tuple[int, ...], Callable[..., bytes]] = {}
        self.encode: Callable[[Any], bytes] = self._generate()

    def _generate(self) -> Callable[[Any], bytes]:
        strings = [p for p, k in zip(self._paths, self._kinds, strict=True) if k == "string"]
        lines = ["def encode(m):"]
        args = []
        for path, kind in zip(self._paths, self._kinds, strict=True):
            if kind == "string":
                j = strings.index(path)
                lines.append(f"    s{j} = {path}.encode()")
                args += [f"len(s{j}) + 1", f"s{j}"]
            else:
                args.append(path)
        key = "(" + "".join(f"len(s{j})," for j in range(len(strings))) + ")"
        lines.append(f"    pack = packings.get({key}) or packing({key})")
        lines.append(f"    return HEADER + pack({', '.join(args)})")
        scope: dict[str, Any] = {
            "packings": self._packings,
            "packing": self._packing,
            "HEADER": ENCAPSULATION,
        }
        exec(compile("\n".join(lines), f"<cdr encoder {self.msg_type.__name__}>", "exec"), scope)
        return scope["encode"]  # type: ignore[no-any-return]

    def _layout(self, lengths: tuple[int, ...]) -> tuple[struct.Struct, tuple[int, ...]]:
        """The packing of the fields for these string lengths, and its padding offsets."""
        fmt = ["<"]
        pads: list[int] = []
        offset = 0  # from the end of the encapsulation header: CDR's alignment origin
        strings = iter(lengths)
        for kind in self._kinds:
            if kind == "string":
                pad, n = -offset % 4, next(strings)
                fmt.append(f"{pad}xI{n + 1}s")  # the NUL: "s" pads its bytes with zeros
                size = 4 + n + 1
            else:
                code, size = _PRIMITIVES[kind]
                pad = -offset % size
                fmt.append(f"{pad}x{code}")
            pads += range(offset, offset + pad)
            offset += pad + size
        base = len(ENCAPSULATION)
        return struct.Struct("".join(fmt)), tuple(base + p for p in pads)

    def _packing(self, lengths: tuple[int, ...]) -> Callable[..., bytes]:
        pack = self._packings[lengths] = self._layout(lengths)[0].pack
        return pack

    def padding(self, msg: Any) -> tuple[int, ...]:
        """Offsets of the padding bytes of ``encode(msg)`` (zero here; rclpy leaves its
        own uninitialised, so the byte-for-byte test skips them)."""
        lengths = tuple(
            len(attrgetter(p[2:])(msg).encode())  # p: "m.header.frame_id"
            for p, k in zip(self._paths, self._kinds, strict=True)
            if k == "string"
        )
        return self._layout(lengths)[1]


_ENCODERS: dict[type, Encoder | None] = {}  # None: the type cannot be laid out


def encoder_for(msg_type: type) -> Encoder:
    """The (cached) encoder of ``msg_type``; :class:`UnsupportedFieldError` if it has none."""
    enc = _ENCODERS.get(msg_type)
    if enc is None:  # not built yet, or refused before: building it raises again
        enc = _ENCODERS[msg_type] = Encoder(msg_type)
    return enc


def encode_function(msg_type: type) -> Callable[[Any], bytes] | None:
    """``encode`` of ``msg_type``'s encoder, or None for a type it cannot lay out (both
    remembered: a publisher asks at every message)."""
    if msg_type not in _ENCODERS:
        try:
            _ENCODERS[msg_type] = Encoder(msg_type)
        except UnsupportedFieldError:
            _ENCODERS[msg_type] = None
    enc = _ENCODERS[msg_type]
    return None if enc is None else enc.encode
