"""The emulated CiA 408 valve, for the bench emulator and the tests (the bridge ships the
master only, :mod:`elhs_daq_bridge.cia408`).

:class:`ValveDevice` plays the valve (a ``canopen`` LocalNode on the object dictionary of
:func:`elhs_daq_bridge.cia408.make_object_dictionary`): the device state machine on
control word 0x6040 / status word 0x6041, set-point 0x6300 sub 1 and actual value 0x6301
sub 1, its heartbeat consumer (0x1016) and producer (0x1017), one RPDO (control word +
set-point, applied at the next SYNC) with deadline monitoring (event timer 0x1400 sub 5),
one synchronous TPDO (status word + actual value, sent on every SYNC). A missing master
heartbeat or RPDO trips the device's fault reaction: set-point and spool to null, state
fault, an EMCY (0x8130 heartbeat, 0x8250 RPDO timeout). The spool follows the set-point
only in the active state while NMT is operational; in every other case it is null.
"""

from __future__ import annotations

import logging
import math
import struct
import threading
import time
from collections.abc import Callable
from typing import Any

import canopen

from elhs_daq_bridge.cia408 import (
    ACTIVE,
    ACTUAL,
    CONTROLWORD,
    CW_ENABLE_OPERATION,
    CW_FAULT_RESET,
    CW_SHUTDOWN,
    CW_SWITCH_ON,
    EMCY_HEARTBEAT,
    EMCY_PDO_LENGTH,
    EMCY_RPDO_TIMEOUT,
    FAULT,
    FULL_SCALE,
    HEARTBEAT_CONSUMER,
    NOT_READY,
    READY,
    RPDO1_COMM,
    SETPOINT,
    STATE_NAMES,
    STATUS_BITS,
    STATUS_REMOTE,
    STATUS_VOLTAGE_ENABLED,
    STATUSWORD,
    SWITCH_ON_DISABLED,
    SWITCHED_ON,
    SYNC_COB_ID,
    VALVE_NODE_ID,
    counts_to_volts,
    make_object_dictionary,
)

__all__ = ["ValveDevice"]

log = logging.getLogger(__name__)


class ValveDevice:
    """The emulated CiA 408 valve on ``network`` (a ``canopen`` LocalNode).

    Args:
        network: the valve's side of the bus.
        node_id: its CANopen node id.
        rated_voltage_v: the input of 100 % (what :attr:`spool_command_v` scales to).
        refuse_active: fault injection: "enable operation" is never obeyed (a valve
            whose enable input is missing stays in switched on).
    """

    def __init__(
        self,
        network: canopen.Network,
        node_id: int = VALVE_NODE_ID,
        rated_voltage_v: float = 10.0,
        refuse_active: bool = False,
    ) -> None:
        self.network = network
        self.rated_voltage_v = rated_voltage_v
        self.refuse_active = refuse_active
        self.node = canopen.LocalNode(node_id, make_object_dictionary(node_id))
        network.add_node(self.node)
        self.lock = threading.RLock()
        self.state: int = NOT_READY
        self.fault_cause = ""
        self.controlword = 0
        self.setpoint = 0  # counts, as received
        self.spool = 0  # counts the spool is commanded to (null unless active)
        self.hb_consumer_ms = 0
        self.hb_master_id = 0
        self.rpdo_timeout_ms = 0
        self.last_hb_t = math.inf  # monitoring starts at the first heartbeat / RPDO
        self.last_rpdo_t = math.inf
        self._pending: tuple[int, int] | None = None  # RPDO (cw, setpoint) for the next SYNC
        self.counters = {"syncs": 0, "rpdos": 0, "tpdos": 0, "bad_pdos": 0, "trips": 0}
        self.on_change: Callable[[], None] | None = None  # the emulator's hooks
        self.on_sync: Callable[[float], None] | None = None  # spool command (V) at a SYNC
        self.node.add_read_callback(self._on_read)
        self.node.add_write_callback(self._on_write)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        # the PDO mapping is fixed (0x1600/0x1A00 read-only): decoded here, at the SYNC
        network.subscribe(0x200 + node_id, self._on_rpdo)
        network.subscribe(SYNC_COB_ID, self._on_sync)
        self._tpdo_id = 0x180 + node_id

    # -- life cycle ---------------------------------------------------------------------
    def boot(self) -> None:
        """Power on: boot-up message, pre-operational, the device in switch on disabled."""
        with self.lock:
            self.node.nmt.send_command(0x81)  # (re)initialising: the boot-up message
            self.node.nmt.send_command(0x80)  # pre-operational: heartbeat per 0x1017
            self._enter(SWITCH_ON_DISABLED)

    def start(self, period_s: float = 0.001) -> None:
        """The device's own timer: its heartbeat and RPDO deadlines (see :meth:`check`)."""
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, args=(period_s,), daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)
            self._thread = None
        self.node.nmt.stop_heartbeat()

    def _run(self, period_s: float) -> None:
        while not self._stop.wait(period_s):
            self.check(time.monotonic())

    @property
    def nmt_operational(self) -> bool:
        return self.node.nmt.state == "OPERATIONAL"

    @property
    def active(self) -> bool:
        return self.state == ACTIVE

    @property
    def status_word(self) -> int:
        sw = STATUS_BITS[self.state] | STATUS_REMOTE
        if self.state in (READY, SWITCHED_ON, ACTIVE):
            sw |= STATUS_VOLTAGE_ENABLED
        return sw

    @property
    def spool_command_v(self) -> float:
        """What the valve drives its spool to, in volts of input (0: null)."""
        with self.lock:
            if self.state != ACTIVE or not self.nmt_operational:
                return 0.0
            return counts_to_volts(self.spool, self.rated_voltage_v)

    # -- the state machine -------------------------------------------------------------
    def _enter(self, state: int) -> None:
        if state != ACTIVE:
            self.setpoint = 0  # re-entering the active state starts from null
            self.spool = 0
        if state != self.state:
            log.info("valve: %s -> %s", STATE_NAMES[self.state], STATE_NAMES[state])
        self.state = state
        if self.on_change is not None:
            self.on_change()

    def trip(self, cause: str, emcy: int) -> None:
        """The fault reaction: set-point and spool to null, fault, EMCY."""
        with self.lock:
            if self.state == FAULT:
                return
            self.counters["trips"] += 1
            self.fault_cause = cause
            self._enter(FAULT)
            self.node.data_store.setdefault(0x1001, {})[0] = b"\x11"  # generic + communication
        log.warning("valve fault: %s", cause)
        try:
            self.node.emcy.send(emcy, 0x11)
        except Exception:  # a dead bus must not stop the fault reaction
            log.exception("valve EMCY not sent")

    def _controlword(self, cw: int) -> None:
        prev, self.controlword = self.controlword, cw
        s = self.state
        if s == FAULT:
            if cw & CW_FAULT_RESET and not prev & CW_FAULT_RESET:
                self.fault_cause = ""
                self.node.data_store.setdefault(0x1001, {})[0] = b"\x00"
                self._enter(SWITCH_ON_DISABLED)
            return
        if s == NOT_READY or cw & CW_FAULT_RESET:
            return
        if not cw & 0x02 or not cw & 0x04:  # disable voltage, quick stop
            self._enter(SWITCH_ON_DISABLED)
        elif cw & 0x0F == CW_SHUTDOWN:
            if s in (SWITCH_ON_DISABLED, SWITCHED_ON, ACTIVE):
                self._enter(READY)
        elif cw & 0x0F == CW_SWITCH_ON:
            if s in (READY, ACTIVE):
                self._enter(SWITCHED_ON)
        elif cw & 0x0F == CW_ENABLE_OPERATION and s in (READY, SWITCHED_ON):
            if self.refuse_active:
                log.warning("valve: enable operation refused (fault injection)")
                self._enter(SWITCHED_ON)
            elif self.nmt_operational:
                self._enter(ACTIVE)

    # -- object dictionary access ------------------------------------------------------------
    def _on_read(self, index: int, subindex: int, od: Any) -> int | None:
        with self.lock:
            if index == STATUSWORD:
                return self.status_word
            if index == CONTROLWORD:
                return self.controlword
            if index == SETPOINT and subindex == 1:
                return self.setpoint
            if index == ACTUAL and subindex == 1:
                return self.spool if self.state == ACTIVE else 0
        return None

    def _on_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        with self.lock:
            if index == CONTROLWORD:
                self._controlword(struct.unpack("<H", data)[0])
            elif index == SETPOINT and subindex == 1:
                self._setpoint(struct.unpack("<h", data)[0])
            elif index == HEARTBEAT_CONSUMER and subindex == 1:
                word = struct.unpack("<I", data)[0]
                self.hb_master_id = (word >> 16) & 0x7F
                self.hb_consumer_ms = word & 0xFFFF
                self.last_hb_t = math.inf
                self.network.subscribe(0x700 + self.hb_master_id, self._on_heartbeat)
            elif index == RPDO1_COMM and subindex == 5:
                self.rpdo_timeout_ms = struct.unpack("<H", data)[0]
                self.last_rpdo_t = math.inf

    def _setpoint(self, counts: int) -> None:
        self.setpoint = max(-FULL_SCALE, min(FULL_SCALE, counts))
        self.spool = self.setpoint if self.state == ACTIVE else 0

    # -- bus in (notifier thread) ---------------------------------------------------------
    def _on_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if can_id == 0x700 + self.hb_master_id and len(data) >= 1:
            self.last_hb_t = time.monotonic()

    def _on_rpdo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if not self.nmt_operational:
            return  # PDOs only in NMT operational
        if len(data) != 4:
            self.counters["bad_pdos"] += 1
            self.node.emcy.send(EMCY_PDO_LENGTH, 0x10)
            return
        cw, sp = struct.unpack("<Hh", bytes(data))
        with self.lock:
            self.counters["rpdos"] += 1
            self.last_rpdo_t = time.monotonic()
            self._pending = (cw, sp)  # synchronous RPDO: applied at the next SYNC

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if not self.nmt_operational:
            return
        with self.lock:
            self.counters["syncs"] += 1
            if self._pending is not None:
                cw, sp = self._pending
                self._pending = None
                self._controlword(cw)
                self._setpoint(sp)
            payload = struct.pack(
                "<Hh", self.status_word, self.spool if self.state == ACTIVE else 0
            )
            self.counters["tpdos"] += 1
            hook = self.on_sync
        self.network.send_message(self._tpdo_id, payload)
        if hook is not None:
            hook(self.spool_command_v)

    # -- the timer --------------------------------------------------------------------------
    def check(self, now: float) -> None:
        """The deadlines at monotonic ``now``: master heartbeat, RPDO event timer."""
        with self.lock:
            if not self.nmt_operational:
                if self.state == ACTIVE:  # NMT left operational: no more PDOs, no spool
                    self._enter(SWITCHED_ON)
                return
            hb_late = self.hb_consumer_ms and now - self.last_hb_t > self.hb_consumer_ms * 1e-3
            rpdo_late = (
                self.rpdo_timeout_ms and now - self.last_rpdo_t > self.rpdo_timeout_ms * 1e-3
            )
            if hb_late:
                age = (now - self.last_hb_t) * 1e3
                self.last_hb_t = math.inf  # until the master's heartbeat comes back
                cause = f"heartbeat of node {self.hb_master_id} lost ({age:.1f} ms)"
            elif rpdo_late:
                age = (now - self.last_rpdo_t) * 1e3
                self.last_rpdo_t = math.inf
                cause = f"RPDO timeout ({age:.1f} ms > {self.rpdo_timeout_ms} ms)"
            else:
                return
        self.trip(cause, EMCY_HEARTBEAT if hb_late else EMCY_RPDO_TIMEOUT)
