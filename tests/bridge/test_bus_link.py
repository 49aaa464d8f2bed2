"""BusLink: an interface that vanishes under a running bridge is noticed and reopened.

Real python-can buses (the loopback UDP interface) and python-can's Notifier thread;
the interface "vanishes" the way a removed USB adapter or a downed can0 does: its
socket is closed under the running receive thread, so every recv and send raises.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable

import can
import pytest

from elhs_daq_bridge.bus_link import BusLink
from elhs_daq_bridge.udp_bus import LoopbackUdpBus

pytestmark = pytest.mark.realtime  # timing is part of what is tested: run alone


def _free() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait(
    cond: Callable[[], bool], timeout_s: float, poll: Callable[[], None] = lambda: None
) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        poll()
        if cond():
            return True
        time.sleep(0.005)
    return cond()


class _Side:
    """The link under test, the events it gave, and an interface that can be missing."""

    def __init__(self, reconnect_period_s: float = 0.1) -> None:
        self.here, self.there = _free(), _free()
        self.peer = LoopbackUdpBus(f"{self.there}>{self.here}")  # the DAQ's end
        self.frames: list[int] = []
        self.lost: list[str] = []
        self.opened = 0
        self.missing = False  # the interface is gone: opening it fails
        self.attempts = 0
        self.lock = threading.Lock()
        self.link = BusLink(
            self._open,
            lambda m: self.frames.append(m.arbitration_id),
            self.lost.append,
            self._on_open,
            reconnect_period_s=reconnect_period_s,
            rx_timeout_s=0.05,
        )

    def _open(self) -> can.BusABC:
        self.attempts += 1
        if self.missing:
            raise OSError(19, "No such device")
        return LoopbackUdpBus(f"{self.here}>{self.there}")

    def _on_open(self) -> None:
        self.opened += 1

    def send_from_peer(self, arb_id: int) -> None:
        self.peer.send(can.Message(arbitration_id=arb_id, data=b"\x01", is_extended_id=False))

    def vanish(self) -> None:
        bus = self.link.bus
        assert isinstance(bus, LoopbackUdpBus)
        bus._sock.close()  # the device is gone under the receive thread

    def close(self) -> None:
        self.link.close()
        self.peer.shutdown()


def test_receive_side_failure_is_reported_once_and_the_link_comes_back() -> None:
    side = _Side()
    try:
        assert side.link.open() and side.opened == 1
        side.send_from_peer(0x101)
        assert _wait(lambda: 0x101 in side.frames, 2.0)
        side.missing = True  # it stays gone for a while
        side.vanish()
        assert _wait(lambda: bool(side.lost), 2.0), "the vanished interface was not noticed"
        assert side.lost[0].startswith("receive failed"), side.lost
        assert not side.link.up
        # sends fail quietly while it is gone (no exception into the bridge's loop)
        assert not side.link.send(can.Message(arbitration_id=0x200, data=b"", is_extended_id=False))
        # the reconnection tries every period and fails while the device is missing
        t0 = side.attempts
        _wait(lambda: side.attempts >= t0 + 3, 2.0, lambda: side.link.poll(time.monotonic()))
        assert side.attempts >= t0 + 3 and side.opened == 1
        assert "No such device" in side.link.open_error
        side.missing = False  # plugged in again
        assert _wait(lambda: side.link.up, 2.0, lambda: side.link.poll(time.monotonic()))
        assert side.opened == 2
        side.send_from_peer(0x102)
        assert _wait(lambda: 0x102 in side.frames, 2.0), "no frames after the reconnection"
        assert len(side.lost) == 1 and side.link.losses == 1  # one event for one loss
    finally:
        side.close()


def test_send_side_failure_is_reported_and_the_receive_thread_stops() -> None:
    side = _Side()
    try:
        assert side.link.open()
        notifier = side.link.notifier
        assert notifier is not None
        bus = side.link.bus
        assert isinstance(bus, LoopbackUdpBus)
        bus._sock.close()
        # whichever side notices first, the link reports one loss
        side.link.send(can.Message(arbitration_id=0x200, data=b"", is_extended_id=False))
        assert _wait(lambda: bool(side.lost), 2.0)
        assert len(side.lost) == 1
        side.link.poll(time.monotonic() + 1.0)  # due: reopen
        assert side.link.up and side.opened == 2
        # the old receive thread has ended (stopped by the reopen, not left spinning)
        threads = [t for t in notifier._readers if isinstance(t, threading.Thread)]
        assert threads and not any(t.is_alive() for t in threads)
    finally:
        side.close()
