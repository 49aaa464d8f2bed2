"""The point-to-point CAN bus over UDP on 127.0.0.1 (two python-can buses, one process)."""

from __future__ import annotations

import socket
import time

import can
import pytest

from elhs_daq_bridge.udp_bus import LoopbackUdpBus, parse_channel

pytestmark = pytest.mark.realtime  # timing is part of what is tested: run alone


def _free() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_frames_cross_in_both_directions_unchanged() -> None:
    a_port, b_port = _free(), _free()
    a = LoopbackUdpBus(f"{a_port}>{b_port}")
    b = LoopbackUdpBus(f"{b_port}>{a_port}")
    try:
        sent = [
            can.Message(arbitration_id=0x110 + k, data=bytes(range(k, k + 8)), is_extended_id=False)
            for k in range(50)
        ]
        for m in sent:
            a.send(m)
        got = [b.recv(1.0) for _ in sent]
        assert all(g is not None for g in got)
        assert [(g.arbitration_id, bytes(g.data)) for g in got if g] == [
            (m.arbitration_id, bytes(m.data)) for m in sent
        ]
        b.send(can.Message(arbitration_id=0x210, data=b"\x01\x02", is_extended_id=False))
        back = a.recv(1.0)
        assert back is not None and back.arbitration_id == 0x210 and bytes(back.data) == b"\x01\x02"
        assert a.recv(0.01) is None  # nothing else: a timeout, not an error
        assert a._sock.getsockname()[0] == "127.0.0.1"  # loopback only
    finally:
        a.shutdown()
        b.shutdown()


def test_a_malformed_datagram_is_counted_and_dropped() -> None:
    port, peer = _free(), _free()
    bus = LoopbackUdpBus(f"{port}>{peer}")
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(b"\x01\x02", ("127.0.0.1", port))
            s.sendto(b"\x10\x01\x00\x00\x00\x08\x01", ("127.0.0.1", port))  # DLC 8, 1 byte
        assert bus.recv(0.5) is None and bus.recv(0.5) is None
        assert bus.malformed == 2
    finally:
        bus.shutdown()


def test_a_bad_channel_is_refused_with_what_is_allowed() -> None:
    with pytest.raises(ValueError, match="LOCAL_PORT>PEER_PORT"):
        parse_channel("can0")


def test_a_frame_carries_its_kernel_receive_time_not_its_read_time() -> None:
    """Read 50 ms after it was sent, a frame still shows when it arrived (the bridge's
    watchdogs count from it: a queue of old frames must not look fresh)."""
    a_port, b_port = _free(), _free()
    tx = LoopbackUdpBus(f"{a_port}>{b_port}")
    rx = LoopbackUdpBus(f"{b_port}>{a_port}")
    try:
        sent = time.time()
        tx.send(can.Message(arbitration_id=0x100, data=b"\x01\x02", is_extended_id=False))
        time.sleep(0.05)
        msg = rx.recv(1.0)
        assert msg is not None and bytes(msg.data) == b"\x01\x02"
        assert sent - 0.001 <= msg.timestamp <= sent + 0.010, msg.timestamp - sent
    finally:
        tx.shutdown()
        rx.shutdown()
