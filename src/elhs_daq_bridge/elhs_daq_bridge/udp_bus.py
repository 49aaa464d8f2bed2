"""A point-to-point CAN bus between two processes over UDP on 127.0.0.1.

``bridge.interface: udp`` with ``bridge.channel: LOCAL_PORT>PEER_PORT``: each side
binds its own port on 127.0.0.1 (never another address) and sends every frame as one
datagram to the other side's port. A python-can :class:`can.BusABC`, so the bridge,
the emulator and python-can's Notifier use it like any interface; it needs no kernel
module (unlike vcan) and, unlike a websocket transport, a send never blocks: on
loopback a datagram takes tens of microseconds, which a 1 kHz loop over CAN needs.

Datagram: arbitration id (uint32, little-endian), flags (bit 0 extended id, bit 1
remote, bit 2 error frame), DLC (uint8), then the data bytes. Malformed datagrams are
counted (``malformed``) and dropped.

A received frame's ``timestamp`` is when the kernel received the datagram
(``SO_TIMESTAMPNS``, the wall clock, as SocketCAN's), not when it was read: a frame
that waited in the socket's queue shows its age.
"""

from __future__ import annotations

import select
import socket
import struct
import time
from typing import Any

import can

__all__ = ["LoopbackUdpBus", "open_bus", "parse_channel"]

_HEADER = struct.Struct("<IBB")
_HOST = "127.0.0.1"
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # Linux
_TIMESPEC = struct.Struct("@qq")


def parse_channel(channel: str) -> tuple[int, int]:
    """``"54701>54702"`` -> (local port, peer port)."""
    try:
        local, peer = (int(p) for p in channel.split(">"))
    except ValueError as exc:
        raise ValueError(
            f"bridge.channel = {channel!r}: for interface udp it must be LOCAL_PORT>PEER_PORT"
        ) from exc
    return local, peer


class LoopbackUdpBus(can.BusABC):
    """CAN frames as UDP datagrams between two ports of 127.0.0.1."""

    def __init__(self, channel: str, **kwargs: Any) -> None:
        self.local_port, self.peer_port = parse_channel(channel)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((_HOST, self.local_port))
        self._sock.setblocking(False)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
            self._stamped = True
        except OSError:  # not Linux: the read time stands in
            self._stamped = False
        self.malformed = 0
        self.channel_info = f"udp {_HOST}:{self.local_port} -> {_HOST}:{self.peer_port}"
        super().__init__(channel=channel, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        flags = (
            (1 if msg.is_extended_id else 0)
            | (2 if msg.is_remote_frame else 0)
            | (4 if msg.is_error_frame else 0)
        )
        data = bytes(msg.data)
        packet = _HEADER.pack(msg.arbitration_id, flags, len(data)) + data
        try:
            self._sock.sendto(packet, (_HOST, self.peer_port))
        except (BlockingIOError, ConnectionRefusedError):
            pass  # nobody listening (yet) or the buffer full: a lost frame, as on a bus
        except OSError as exc:
            raise can.CanOperationError(f"udp send failed: {exc}") from exc

    def _read(self) -> tuple[bytes, float]:
        """One datagram and its kernel receive time (wall clock, s)."""
        if not self._stamped:
            return self._sock.recv(64), time.time()
        packet, ancillary, _, _ = self._sock.recvmsg(64, 64)
        for level, kind, value in ancillary:
            if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS:
                sec, nsec = _TIMESPEC.unpack_from(value)
                return packet, sec + nsec * 1e-9
        return packet, time.time()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        try:
            packet, stamp = self._read()
        except BlockingIOError:
            ready, _, _ = select.select([self._sock], [], [], timeout)
            if not ready:
                return None, False
            try:
                packet, stamp = self._read()
            except (BlockingIOError, ConnectionRefusedError):
                return None, False
        except ConnectionRefusedError:
            return None, False
        if len(packet) < _HEADER.size:
            self.malformed += 1
            return None, False
        arb_id, flags, dlc = _HEADER.unpack_from(packet)
        data = packet[_HEADER.size :]
        if dlc != len(data) or dlc > 64:
            self.malformed += 1
            return None, False
        msg = can.Message(
            timestamp=stamp,
            arbitration_id=arb_id,
            is_extended_id=bool(flags & 1),
            is_remote_frame=bool(flags & 2),
            is_error_frame=bool(flags & 4),
            dlc=dlc,
            data=data,
            channel=self.channel_info,
        )
        return msg, False

    def shutdown(self) -> None:
        super().shutdown()
        self._sock.close()


def open_bus(interface: str, channel: str, **kwargs: Any) -> can.BusABC:
    """A python-can bus, or the loopback UDP bus for ``interface == "udp"``."""
    if interface == "udp":
        return LoopbackUdpBus(channel)
    return can.Bus(interface=interface, channel=channel, **kwargs)
