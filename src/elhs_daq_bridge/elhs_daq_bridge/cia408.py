"""The CANopen backend: a proportional valve with the CiA 408 profile, the bridge's side.

Pure python-can + ``canopen``, no ROS. The master here and the emulated valve
(:class:`elhs_daq_bridge.cia408_device.ValveDevice`) share one object dictionary
(:func:`make_object_dictionary`, built in code):

* the emulated valve plays the valve (a ``canopen`` LocalNode): the device state
  machine on control word 0x6040 / status word 0x6041, set-point 0x6300 sub 1 and
  actual value 0x6301 sub 1 (INTEGER16, :data:`FULL_SCALE` = 100 % = the rated
  voltage), its heartbeat consumer (0x1016) and producer (0x1017), one RPDO (control
  word + set-point, applied at the next SYNC) with deadline monitoring (event timer
  0x1400 sub 5), one synchronous TPDO (status word + actual value, sent on every
  SYNC). A missing master heartbeat or RPDO trips the device's fault reaction: set-point
  and spool to null, state fault, an EMCY (0x8130 heartbeat, 0x8250 RPDO timeout). The
  spool follows the set-point only in the active state (operation enabled) while NMT
  is operational; in every other case the spool command is null.
* :class:`Cia408Master` is the bridge side (a ``canopen`` RemoteNode): NMT, the
  configuration of the valve's own safety at bring-up (its heartbeat consumer on our
  heartbeat and its RPDO deadline), the state machine through 0x6040 with a status
  check after each step, fault reset, and the SYNC-driven exchange: per sample one
  RPDO (set-point) and one SYNC, the valve answers with its TPDO (status, actual).
  ``safe()`` leaves the active state and sends the null set-point at once.

State machine (the CiA 402 device control, which CiA 408's device-control follows in
its essentials): not ready to switch on -> switch on disabled -> ready to switch on
(shutdown 0x06) -> switched on (switch on 0x07) -> operation enabled, the *active*
state (enable operation 0x0F); disable operation (0x07) back to switched on, disable
voltage / quick stop back to switch on disabled; a fault -> fault, left only by a
rising edge of bit 7 (fault reset) to switch on disabled.

Buses: python-can 4.6 allows one Notifier per bus and ``canopen.Network.connect()``
makes one: :func:`attach_network` puts a Network on a bus that is already open,
either owning its only notifier or sharing the one the caller has (its listener is
added to that notifier). The notifier never calls on silence: both ends have a
``check(now)`` for their timeouts, which a timer calls (``ValveDevice.start``
runs one for the emulated valve; the bridge calls the master's from its loop).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import logging
import math
import struct
import threading
import time
from collections.abc import Callable
from typing import Any

import can
import canopen
from canopen import objectdictionary as od
from canopen.network import MessageListener

__all__ = [
    "ACTIVE",
    "ACTUAL",
    "CONTROLWORD",
    "CW_ENABLE_OPERATION",
    "CW_FAULT_RESET",
    "CW_SHUTDOWN",
    "CW_SWITCH_ON",
    "EMCY_HEARTBEAT",
    "EMCY_PDO_LENGTH",
    "EMCY_RPDO_TIMEOUT",
    "FAULT",
    "FULL_SCALE",
    "HEARTBEAT_CONSUMER",
    "MASTER_NODE_ID",
    "NOT_READY",
    "READY",
    "RPDO1_COMM",
    "SETPOINT",
    "STATE_NAMES",
    "STATUSWORD",
    "STATUS_BITS",
    "STATUS_REMOTE",
    "STATUS_VOLTAGE_ENABLED",
    "SWITCHED_ON",
    "SWITCH_ON_DISABLED",
    "SYNC_COB_ID",
    "VALVE_NODE_ID",
    "Cia408Config",
    "Cia408Master",
    "Cia408Output",
    "DeviceState",
    "Feedback",
    "attach_network",
    "counts_to_volts",
    "detach_network",
    "make_object_dictionary",
    "state_of_status",
    "volts_to_counts",
]

log = logging.getLogger(__name__)

VALVE_NODE_ID = 0x20
MASTER_NODE_ID = 0x01
FULL_SCALE = 16384
"""INTEGER16 counts of 100 % (CiA 408: 0x4000 = 100 %), here = the rated voltage."""
DEVICE_TYPE = 0x00000198  # profile 408 in the low word of 0x1000

CONTROLWORD, STATUSWORD, SETPOINT, ACTUAL = 0x6040, 0x6041, 0x6300, 0x6301
HEARTBEAT_CONSUMER, HEARTBEAT_PRODUCER = 0x1016, 0x1017
RPDO1_COMM, RPDO1_MAP, TPDO1_COMM, TPDO1_MAP = 0x1400, 0x1600, 0x1800, 0x1A00
SYNC_COB_ID = 0x80

EMCY_HEARTBEAT = 0x8130  # life guard / heartbeat error
EMCY_RPDO_TIMEOUT = 0x8250  # RPDO timeout
EMCY_PDO_LENGTH = 0x8210  # PDO not processed due to length error


class DeviceState(enum.IntEnum):
    """A CiA 402/408 device state, as a status word shows it."""

    UNKNOWN = -1  # a status word that matches none of them
    NOT_READY = 0
    SWITCH_ON_DISABLED = 1
    READY = 2
    SWITCHED_ON = 3
    ACTIVE = 4
    FAULT = 5


NOT_READY, SWITCH_ON_DISABLED, READY, SWITCHED_ON, ACTIVE, FAULT = (
    DeviceState.NOT_READY,
    DeviceState.SWITCH_ON_DISABLED,
    DeviceState.READY,
    DeviceState.SWITCHED_ON,
    DeviceState.ACTIVE,
    DeviceState.FAULT,
)
STATE_NAMES: dict[int, str] = {
    NOT_READY: "not ready to switch on",
    SWITCH_ON_DISABLED: "switch on disabled",
    READY: "ready to switch on",
    SWITCHED_ON: "switched on",
    ACTIVE: "operation enabled (active)",
    FAULT: "fault",
}
STATUS_BITS: dict[int, int] = {
    NOT_READY: 0x0000,
    SWITCH_ON_DISABLED: 0x0040,
    READY: 0x0021,
    SWITCHED_ON: 0x0023,
    ACTIVE: 0x0027,
    FAULT: 0x0008,
}
STATUS_REMOTE = 0x0200  # status bit 9: controlled over the bus
STATUS_VOLTAGE_ENABLED = 0x0010

# control words
CW_DISABLE_VOLTAGE = 0x0000
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007  # also "disable operation" from the active state
CW_ENABLE_OPERATION = 0x000F
CW_FAULT_RESET = 0x0080


def state_of_status(status: int) -> DeviceState:
    """The device state a status word shows (:attr:`DeviceState.UNKNOWN`: none of them)."""
    if status & 0x4F == 0x40:
        return SWITCH_ON_DISABLED
    if status & 0x4F in (0x08, 0x0F):
        return FAULT
    if status & 0x4F == 0x00:
        return NOT_READY
    for state in (READY, SWITCHED_ON, ACTIVE):
        if status & 0x6F == STATUS_BITS[state]:
            return state
    return DeviceState.UNKNOWN


def volts_to_counts(v: float, rated_voltage_v: float) -> int:
    """Set-point counts of a voltage; NaN/Inf are null, beyond +-rated clamped."""
    if not math.isfinite(v):
        return 0
    c = round(v / rated_voltage_v * FULL_SCALE)
    return max(-FULL_SCALE, min(FULL_SCALE, c))


def counts_to_volts(c: int, rated_voltage_v: float) -> float:
    return c * rated_voltage_v / FULL_SCALE


# -- the object dictionary ---------------------------------------------------------------
def _var(
    name: str,
    index: int,
    sub: int,
    data_type: int,
    default: int,
    access: str = "rw",
    pdo_mappable: bool = False,
) -> od.ODVariable:
    v = od.ODVariable(name, index, sub)
    v.data_type = data_type
    v.access_type = access
    v.default = default
    v.pdo_mappable = pdo_mappable
    return v


def _record(name: str, index: int, subs: list[od.ODVariable]) -> od.ODRecord:
    r = od.ODRecord(name, index)
    r.add_member(_var("Highest sub-index supported", index, 0, od.UNSIGNED8, len(subs), "const"))
    for s in subs:
        r.add_member(s)
    return r


def _mapping(index: int, sub: int, bits: int) -> int:
    return (index << 16) | (sub << 8) | bits


def make_object_dictionary(node_id: int = VALVE_NODE_ID) -> od.ObjectDictionary:
    """The valve's object dictionary (the same for the LocalNode and the RemoteNode)."""
    d = od.ObjectDictionary()
    d.node_id = node_id
    d.add_object(_var("Device type", 0x1000, 0, od.UNSIGNED32, DEVICE_TYPE, "ro"))
    d.add_object(_var("Error register", 0x1001, 0, od.UNSIGNED8, 0, "ro"))
    hb = od.ODArray("Consumer heartbeat time", HEARTBEAT_CONSUMER)
    hb.add_member(_var("Highest sub-index supported", HEARTBEAT_CONSUMER, 0, od.UNSIGNED8, 1, "ro"))
    hb.add_member(_var("Consumer heartbeat time 1", HEARTBEAT_CONSUMER, 1, od.UNSIGNED32, 0))
    d.add_object(hb)
    d.add_object(_var("Producer heartbeat time", HEARTBEAT_PRODUCER, 0, od.UNSIGNED16, 0))
    rx = "RPDO 1 communication parameter"
    d.add_object(
        _record(
            rx,
            RPDO1_COMM,
            [
                _var("COB-ID used by RPDO", RPDO1_COMM, 1, od.UNSIGNED32, 0x200 + node_id),
                _var("Transmission type", RPDO1_COMM, 2, od.UNSIGNED8, 1),
                _var("Inhibit time", RPDO1_COMM, 3, od.UNSIGNED16, 0),
                _var("Compatibility entry", RPDO1_COMM, 4, od.UNSIGNED8, 0),
                _var("Event timer", RPDO1_COMM, 5, od.UNSIGNED16, 0),
            ],
        )
    )
    d.add_object(
        _record(
            "RPDO 1 mapping parameter",
            RPDO1_MAP,
            [
                _var(
                    "Mapped object 1",
                    RPDO1_MAP,
                    1,
                    od.UNSIGNED32,
                    _mapping(CONTROLWORD, 0, 16),
                    "ro",
                ),
                _var(
                    "Mapped object 2", RPDO1_MAP, 2, od.UNSIGNED32, _mapping(SETPOINT, 1, 16), "ro"
                ),
            ],
        )
    )
    d.add_object(
        _record(
            "TPDO 1 communication parameter",
            TPDO1_COMM,
            [
                _var("COB-ID used by TPDO", TPDO1_COMM, 1, od.UNSIGNED32, 0x180 + node_id),
                _var("Transmission type", TPDO1_COMM, 2, od.UNSIGNED8, 1),
            ],
        )
    )
    d.add_object(
        _record(
            "TPDO 1 mapping parameter",
            TPDO1_MAP,
            [
                _var(
                    "Mapped object 1",
                    TPDO1_MAP,
                    1,
                    od.UNSIGNED32,
                    _mapping(STATUSWORD, 0, 16),
                    "ro",
                ),
                _var("Mapped object 2", TPDO1_MAP, 2, od.UNSIGNED32, _mapping(ACTUAL, 1, 16), "ro"),
            ],
        )
    )
    d.add_object(_var("Control word", CONTROLWORD, 0, od.UNSIGNED16, 0, "rw", True))
    d.add_object(_var("Status word", STATUSWORD, 0, od.UNSIGNED16, 0, "ro", True))
    d.add_object(
        _record(
            "Set-point", SETPOINT, [_var("Set-point 1", SETPOINT, 1, od.INTEGER16, 0, "rw", True)]
        )
    )
    d.add_object(
        _record(
            "Actual value", ACTUAL, [_var("Actual value 1", ACTUAL, 1, od.INTEGER16, 0, "ro", True)]
        )
    )
    return d


def attach_network(bus: can.BusABC, notifier: can.Notifier | None = None) -> canopen.Network:
    """A canopen Network on an open bus, with the bus's one notifier.

    ``notifier`` None: the Network makes the bus's notifier (``connect()``; other
    listeners, the sensor frames', go on ``network.notifier.add_listener``). Given: the
    Network's listener is added to it (never a second notifier on one bus)."""
    network = canopen.Network(bus)
    network.NOTIFIER_CYCLE = 0.05  # its recv timeout: how long a stop may take
    if notifier is None:
        network.connect()
    else:
        for listener in network.listeners:
            notifier.add_listener(listener)
        network.notifier = notifier
    return network


def detach_network(network: canopen.Network, owned: bool) -> None:
    """Undo :func:`attach_network` without closing the bus (the caller's)."""
    notifier = network.notifier
    if notifier is None:
        return
    if owned:
        notifier.stop(1.0)
    else:
        for listener in network.listeners:
            if isinstance(listener, MessageListener):
                with contextlib.suppress(ValueError):  # never added
                    notifier.remove_listener(listener)
    network.notifier = None


SDO_ATTEMPTS = 3  # an SDO sequence of the master, tried this often (Cia408Master._sdo)
SDO_RETRY_PAUSE_S = 0.05


# -- the bridge side ----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Cia408Config:
    """The master's settings (times in ms are what goes into the valve's objects)."""

    node_id: int = VALVE_NODE_ID
    master_id: int = MASTER_NODE_ID
    rated_voltage_v: float = 10.0
    heartbeat_ms: int = 10
    """Our heartbeat period (the valve consumes it)."""
    valve_consumer_ms: int = 30
    """0x1016 sub 1: the valve trips when our heartbeat is silent this long."""
    valve_heartbeat_ms: int = 10
    """0x1017: the valve's heartbeat period."""
    valve_heartbeat_timeout_ms: int = 50
    """We report the valve lost when its heartbeat is silent this long."""
    rpdo_timeout_ms: int = 20
    """0x1400 sub 5: the valve trips when our RPDO is silent this long."""
    feedback_timeout_ms: int = 20
    """Active, exchanging, and no TPDO for this long: a fault."""
    sdo_timeout_s: float = 0.3
    step_timeout_s: float = 0.2
    """Each step of the state machine must show its state within this."""


@dataclasses.dataclass(frozen=True)
class Feedback:
    """One TPDO of the valve."""

    status_word: int
    state: int
    actual_counts: int
    actual_v: float
    t: float  # monotonic receipt

    @property
    def state_name(self) -> str:
        return STATE_NAMES.get(self.state, f"unknown (status {self.status_word:#06x})")


class Cia408Master:
    """The bridge's end of the valve (a ``canopen`` RemoteNode on ``network``).

    Use: :meth:`configure` at bring-up (NMT, the valve's heartbeat consumer and RPDO
    deadline, its heartbeat, the PDO mapping checked, NMT start, device to ready to
    switch on: out of the active state), :meth:`enable` to arm (switched on ->
    operation enabled, each step checked on the status word; a valve that does not get
    there is reported and left safe), then one :meth:`send` per sample (RPDO + SYNC;
    the valve's TPDO arrives as :attr:`feedback`), :meth:`check` from a timer,
    :meth:`safe` to leave the active state at once. Methods that talk SDO return ""
    on success, else the reason; none raises on a bus or device error.
    """

    def __init__(self, network: canopen.Network, config: Cia408Config | None = None) -> None:
        self.cfg = cfg = config or Cia408Config()
        self.network = network
        self.node = canopen.RemoteNode(cfg.node_id, make_object_dictionary(cfg.node_id))
        network.add_node(self.node)
        self.node.sdo.RESPONSE_TIMEOUT = cfg.sdo_timeout_s
        self.node.nmt.add_heartbeat_callback(self._on_heartbeat)
        self.node.emcy.add_callback(self._on_emcy)
        self.cond = threading.Condition()
        self.feedback: Feedback | None = None
        self.controlword = CW_DISABLE_VOLTAGE
        self.active = False  # enabled by us and not since left
        self.configured = False
        self.faults: list[str] = []
        self.events: list[str] = []
        self.counters = {"rpdos": 0, "syncs": 0, "tpdos": 0, "bad_tpdos": 0, "emcys": 0}
        self._hb_task: Any = None
        self._valve_hb_t = -math.inf
        self._valve_nmt = -1
        self._unanswered_t: float | None = None  # the oldest RPDO + SYNC not answered
        self._subscribed = False

    # -- bus in (notifier thread) ---------------------------------------------------------
    def _on_heartbeat(self, state: int) -> None:
        self._valve_hb_t = time.monotonic()
        self._valve_nmt = state

    def _on_emcy(self, err: Any) -> None:
        self.counters["emcys"] += 1
        if err.code:
            self._event(f"valve EMCY {err.code:#06x}: {err.get_desc() or 'device specific'}")

    def _on_tpdo(self, pdo_map: Any) -> None:
        data = bytes(pdo_map.data)
        if len(data) != 4:
            self.counters["bad_tpdos"] += 1
            return
        sw, actual = struct.unpack("<Hh", data)
        fb = Feedback(
            sw,
            state_of_status(sw),
            actual,
            counts_to_volts(actual, self.cfg.rated_voltage_v),
            time.monotonic(),
        )
        with self.cond:
            self.feedback = fb
            self._unanswered_t = None
            self.counters["tpdos"] += 1
            self.cond.notify_all()

    # -- transitions ------------------------------------------------------------------------
    def _event(self, text: str) -> None:
        self.events.append(text)
        log.info("cia408: %s", text)

    def _fault(self, cause: str) -> None:
        if cause not in self.faults:
            self.faults.append(cause)
            self._event(f"fault: {cause}")
        self.active = False

    def _status(self) -> int:
        return int(self.node.sdo[STATUSWORD].raw)

    def _step(self, cw: int, want: int) -> str:
        """Write the control word, then poll the status word until it shows ``want``."""
        self.controlword = cw  # the RPDOs carry the same
        self.node.sdo[CONTROLWORD].raw = cw
        deadline = time.monotonic() + self.cfg.step_timeout_s
        while True:
            sw = self._status()
            if state_of_status(sw) == want:
                return ""
            if time.monotonic() > deadline:
                got = STATE_NAMES.get(state_of_status(sw), "unknown")
                return (
                    f"control word {cw:#06x}: valve in '{got}' (status {sw:#06x}), "
                    f"not '{STATE_NAMES[want]}' after {self.cfg.step_timeout_s * 1e3:.0f} ms"
                )
            time.sleep(0.001)

    def _sdo(self, what: str, action: Callable[[], str]) -> str:
        """Run an SDO sequence (idempotent: the same writes again); "" or why it failed.

        A failed sequence is tried again, up to ``SDO_ATTEMPTS`` times, after
        ``SDO_RETRY_PAUSE_S``: garbage on the bus can leave the valve's SDO server inside
        a transfer a foreign frame began (it then aborts the next request: 0x05030000,
        toggle bit), or late answers to foreign requests in the queue (an unexpected or
        short response); found by the fuzz test on a loaded machine. A refusal of the
        state machine is an answer (a non-empty string), not retried."""
        why = ""
        for attempt in range(SDO_ATTEMPTS):
            if attempt:
                self.counters["sdo_retries"] = self.counters.get("sdo_retries", 0) + 1
                time.sleep(SDO_RETRY_PAUSE_S)
            try:
                return action()
            except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as exc:
                why = f"{what}: SDO {exc}"
            except (can.CanError, OSError) as exc:
                return f"{what}: bus {exc}"
            except Exception as exc:  # the library's own state upset by a bad frame
                why = f"{what}: {type(exc).__name__} {exc}"
        return why

    def configure(self) -> str:
        """Bring-up short of the active state; "" or why not."""
        why = self._sdo("configure", self._configure)
        self.configured = not why
        self._event("valve configured" if not why else f"valve not configured: {why}")
        return why

    def _configure(self) -> str:
        c = self.cfg
        node = self.node
        self._nmt(0x80)  # pre-operational
        device = int(node.sdo[0x1000].raw)
        if device & 0xFFFF != 408:
            return f"device type {device:#010x} is not a CiA 408 device"
        node.sdo[HEARTBEAT_PRODUCER].raw = c.valve_heartbeat_ms
        node.sdo[HEARTBEAT_CONSUMER][1].raw = (c.master_id << 16) | c.valve_consumer_ms
        node.sdo[RPDO1_COMM][5].raw = c.rpdo_timeout_ms
        node.rpdo.read()
        node.tpdo.read()
        rx = [(v.index, v.subindex) for v in node.rpdo[1].map]
        tx = [(v.index, v.subindex) for v in node.tpdo[1].map]
        if rx != [(CONTROLWORD, 0), (SETPOINT, 1)] or tx != [(STATUSWORD, 0), (ACTUAL, 1)]:
            return f"unexpected PDO mapping: RPDO1 {rx}, TPDO1 {tx}"
        if not self._subscribed:
            node.tpdo[1].add_callback(self._on_tpdo)
            self._subscribed = True
        self.start_heartbeat()
        self._nmt(0x01)  # start: operational
        if c.valve_heartbeat_ms:
            deadline = time.monotonic() + c.step_timeout_s
            while self._valve_nmt != 5:
                if time.monotonic() > deadline:
                    return (
                        f"valve not operational after NMT start (heartbeat state {self._valve_nmt})"
                    )
                time.sleep(0.001)
        if state_of_status(self._status()) == FAULT:
            why = self._fault_reset()
            if why:
                return why
        self.setpoint_zero()
        return self._step(CW_SHUTDOWN, READY)

    def _nmt(self, code: int) -> None:
        """An NMT command to the valve. Sent directly: the library's NmtMaster logs the
        state it last heard, which a malformed heartbeat can make unknown (KeyError)."""
        self.network.send_message(0, bytes([code, self.cfg.node_id]))

    def setpoint_zero(self) -> None:
        self.node.sdo[SETPOINT][1].raw = 0

    def enable(self) -> str:
        """Arm: to the active state, each step checked; "" or why not (then safe)."""
        if not self.configured:
            why = self.configure()
            if why:
                return why

        def go() -> str:
            if state_of_status(self._status()) == FAULT:
                why = self._fault_reset()
                if why:
                    return why
            self.setpoint_zero()
            for cw, want in (
                (CW_SHUTDOWN, READY),
                (CW_SWITCH_ON, SWITCHED_ON),
                (CW_ENABLE_OPERATION, ACTIVE),
            ):
                why = self._step(cw, want)
                if why:
                    return why
            return ""

        why = self._sdo("enable", go)
        if why:
            self._event(f"valve refused the active state: {why}")
            self.safe()
            return f"valve refused the active state: {why}"
        self.faults.clear()
        self.active = True
        self._unanswered_t = None
        self._event("valve active")
        return ""

    def fault_reset(self) -> str:
        return self._sdo("fault reset", self._fault_reset)

    def _fault_reset(self) -> str:
        self.controlword = CW_DISABLE_VOLTAGE
        self.node.sdo[CONTROLWORD].raw = CW_DISABLE_VOLTAGE  # bit 7 low, then the edge
        why = self._step(CW_FAULT_RESET, SWITCH_ON_DISABLED)
        self._event("valve fault reset" if not why else f"valve fault reset failed: {why}")
        return why

    # -- per sample -----------------------------------------------------------------------
    def send(self, voltage_v: float) -> None:
        """One sample: RPDO (control word, set-point; null unless active), then SYNC."""
        counts = volts_to_counts(voltage_v, self.cfg.rated_voltage_v) if self.active else 0
        pdo = self.node.rpdo[1]
        pdo.data = bytearray(struct.pack("<Hh", self.controlword, counts))
        pdo.transmit()
        self.network.sync.transmit()
        self.counters["rpdos"] += 1
        self.counters["syncs"] += 1
        if self._unanswered_t is None:
            self._unanswered_t = time.monotonic()

    def exchange(self, voltage_v: float, timeout_s: float = 0.1) -> Feedback | None:
        """:meth:`send`, then wait for the TPDO answering it (None: none came)."""
        with self.cond:
            n = self.counters["tpdos"]
        self.send(voltage_v)
        with self.cond:
            self.cond.wait_for(lambda: self.counters["tpdos"] > n, timeout_s)
            return self.feedback if self.counters["tpdos"] > n else None

    def safe(self) -> None:
        """Leave the active state (shutdown: ready to switch on) with a null set-point,
        at once over the RPDO (no SDO round trip)."""
        was = self.active
        self.active = False
        self.controlword = CW_SHUTDOWN
        try:
            self.send(0.0)
        except (can.CanError, OSError, RuntimeError) as exc:
            self._fault(f"bus: {exc}")
        if was:
            self._event("valve safe (left the active state)")

    def check(self, now: float) -> list[str]:
        """The master's deadlines at monotonic ``now`` (call it from a timer): the new
        faults (each also in :attr:`faults`); any of them makes the master safe."""
        c = self.cfg
        new: list[str] = []
        if self.configured and c.valve_heartbeat_ms:
            age = now - self._valve_hb_t
            if age > c.valve_heartbeat_timeout_ms * 1e-3:
                new.append(f"valve heartbeat lost ({age * 1e3:.0f} ms)")
            elif self._valve_nmt != 5:
                new.append(f"valve left NMT operational (state {self._valve_nmt})")
        if self.active:
            fb = self.feedback
            if fb is not None and fb.state != ACTIVE:
                new.append(f"valve left the active state: {fb.state_name}")
            since = self._unanswered_t
            if since is not None and now - since > c.feedback_timeout_ms * 1e-3:
                new.append(f"valve TPDO silent for {(now - since) * 1e3:.0f} ms")
        new = [f for f in new if f not in self.faults]
        if new:
            for f in new:
                self._fault(f)
            self.safe()
        return new

    # -- heartbeat / close ----------------------------------------------------------------
    def start_heartbeat(self) -> None:
        if self._hb_task is None and self.cfg.heartbeat_ms:
            self._hb_task = self.network.send_periodic(
                0x700 + self.cfg.master_id, bytes([5]), self.cfg.heartbeat_ms * 1e-3
            )

    def stop_heartbeat(self) -> None:
        """Silence our heartbeat (close, or a test playing a dead bridge)."""
        if self._hb_task is not None:
            self._hb_task.stop()
            self._hb_task = None

    def close(self) -> None:
        """Safe, then our heartbeat stops (the valve's consumer trips if still enabled)."""
        if self.configured:
            self.safe()
        self.stop_heartbeat()


class Cia408Output:
    """The bridge core's valve frames to the CiA 408 valve (the ``canopen`` backend).

    :class:`~elhs_daq_bridge.bridge_core.BridgeCore` decides, as for the DAQ backend,
    what the valve gets and when (``VALVE_SETPOINT`` frames: voltage, ``Enable``); here
    each such frame becomes one RPDO + SYNC instead of going on the bus: enabled and
    armed, the set-point; otherwise the null set-point with the device out of the
    active state. Every other frame (``DAQ_CONFIG`` to the DAQ) passes through.
    """

    def __init__(self, master: Cia408Master, codec: Any) -> None:
        self.master = master
        self.codec = codec  # elhs_daq_bridge.frames.Codec
        self.setpoint_id = codec.frame_id("VALVE_SETPOINT")

    def route(self, frames: list[Any], armed: bool) -> list[Any]:
        """Send the setpoint frames to the valve; the frames left for the bus.
        ``armed``: the core's state after the call that gave ``frames``; not armed, the
        valve leaves the active state at once even without a frame (lockstep answers
        each sample once)."""
        if not armed and self.master.active:
            self.master.safe()
        rest = []
        for f in frames:
            if f.frame_id != self.setpoint_id:
                rest.append(f)
                continue
            decoded = self.codec.decode(f.frame_id, f.data)
            signals = decoded[1] if decoded is not None else {}
            if signals.get("Enable") and self.master.active:
                self.master.send(signals["SetpointVoltage"])
            elif self.master.active:
                self.master.safe()
            else:
                self.master.send(0.0)  # feeds the valve's RPDO deadline while disarmed
        return rest

    def arm(self) -> str:
        """After the core armed: the valve to the active state ("" or why not)."""
        return self.master.enable()

    def check(self, now: float) -> list[str]:
        return self.master.check(now)
