"""The bridge's CAN interface: open it, receive, notice that it is gone, reopen it.

An interface can vanish under a running bridge: a USB-CAN adapter unplugged, a
``can0`` taken down (``ip link set can0 down``), a driver reset, the socket closed.
Then every ``recv`` and ``send`` of the python-can bus raises. :class:`BusLink`
turns that into one event, ``on_lost(cause)``, whichever side sees it first:

* a send that raises (:meth:`send` returns False);
* a receive that raises: python-can's Notifier hands it to the listener's
  ``on_error``; the receive thread then waits (no busy loop on a dead socket) until
  the link closes the notifier;
* a notifier whose thread died with an exception of its own (:meth:`poll`).

It then closes the bus and, every ``reconnect_period_s``, tries to open it again
(``opener``), calling ``on_open`` when it is back. It never arms anything: what the
bridge does with the events (faults, staying disarmed) is the bridge's. The Notifier
has one thread per bus and python-can 4.6 allows one Notifier per bus: other users
(the canopen Network) add their listeners to :attr:`notifier`.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable

import can

__all__ = ["BusLink"]


class _Receiver(can.Listener):
    def __init__(self, link: BusLink) -> None:
        self.link = link

    def on_message_received(self, msg: can.Message) -> None:
        self.link.on_frame(msg)

    def on_error(self, exc: Exception) -> None:
        self.link.lost(f"receive failed: {exc}")
        # the next recv would fail at once: wait here until the link stops this thread
        self.link._rx_stop.wait(1.0)


class BusLink:
    """One CAN interface, its Notifier, and the reconnection when it is lost."""

    def __init__(
        self,
        opener: Callable[[], can.BusABC],
        on_frame: Callable[[can.Message], None],
        on_lost: Callable[[str], None],
        on_open: Callable[[], None] = lambda: None,
        reconnect_period_s: float = 1.0,
        rx_timeout_s: float = 0.1,
    ) -> None:
        self.opener = opener
        self.on_frame = on_frame
        self.on_lost = on_lost
        self.on_open = on_open
        self.reconnect_period_s = reconnect_period_s
        self.rx_timeout_s = rx_timeout_s
        self.bus: can.BusABC | None = None
        self.notifier: can.Notifier | None = None
        self.open_error = ""  # why the last open failed
        self.losses = 0
        self.opens = 0
        self._lost = False
        self._next_try = 0.0
        self._rx_stop = threading.Event()
        self._lock = threading.Lock()

    @property
    def up(self) -> bool:
        return self.bus is not None and not self._lost

    def open(self) -> bool:
        """Open the interface now; False (and a retry scheduled) if it cannot be."""
        try:
            bus = self.opener()
        except Exception as exc:  # any interface error: missing device, permission...
            self.open_error = str(exc)
            self._next_try = time.monotonic() + self.reconnect_period_s
            return False
        self._rx_stop.clear()
        self.bus = bus
        self._lost = False
        self.open_error = ""
        self.notifier = can.Notifier(bus, [_Receiver(self)], timeout=self.rx_timeout_s)
        self.opens += 1
        self.on_open()
        return True

    def close(self) -> None:
        self._rx_stop.set()  # a receive thread waiting in on_error returns at once
        if self.notifier is not None:
            self.notifier.stop(timeout=1.0)
            self.notifier = None
        if self.bus is not None:
            with contextlib.suppress(Exception):  # a vanished interface may not shut down
                self.bus.shutdown()
            self.bus = None

    def lost(self, cause: str) -> None:
        """The interface failed (from any thread): report once, reopen later."""
        with self._lock:
            if self._lost:
                return
            self._lost = True
            self.losses += 1
            self._next_try = time.monotonic() + self.reconnect_period_s
        self.on_lost(cause)

    def send(self, msg: can.Message) -> bool:
        bus = self.bus
        if bus is None or self._lost:
            return False
        try:
            bus.send(msg)
        except Exception as exc:  # can.CanError, OSError of a vanished interface...
            self.lost(f"send failed: {exc}")
            return False
        return True

    def poll(self, now: float) -> None:
        """From the bridge's loop: a dead receive thread; the reconnection when due."""
        notifier = self.notifier
        if notifier is not None and notifier.exception is not None and not self._lost:
            self.lost(f"receive thread ended: {notifier.exception}")
        if (self._lost or self.bus is None) and now >= self._next_try:
            self.close()
            if not self.open():
                self._next_try = now + self.reconnect_period_s
