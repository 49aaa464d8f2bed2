"""CAN frames of the bench (DBC file, read with cantools): encode, decode, protect.

Pure functions and small classes, no bus and no ROS, shared by the bridge node and
the bench emulator. The layout is ``config/elhs_bench.dbc``: two sensor frames per
sample (``DAQ_SENSORS_A``: position, P1; ``DAQ_SENSORS_B``: P2, supply; both with the
sample's ``SampleSeq``), the valve setpoint (``VALVE_SETPOINT``), the DAQ's
configuration (``DAQ_CONFIG``: its output watchdog) and status (``DAQ_STATUS``).

End-to-end protection of every frame, as safety-relevant CAN signals carry it: a
4-bit ``AliveCounter`` (+1 per frame of that id, mod 16) and a ``CRC`` (CRC-8 SAE
J1850 over the frame id's two bytes, little-endian, and bytes 0-6). A receiver uses
a frame only if its length, CRC and counter are right (:class:`FrameChecker`); every
refusal is counted by reason. The layout is cantools' reading of the DBC: a frame
whose signals are all plain little-endian integers (the bench's) is packed and
unpacked by a plan compiled once from cantools' signal definitions (:class:`FramePlan`:
start bit, length, sign, scale, offset, range; one integer per frame instead of
cantools' per-call checks, 4x faster, and three frames a sample), checked byte for byte
and value for value against cantools in the tests; any other frame goes through
cantools itself. Encoding is strict either way: a missing or unknown signal, or a value
outside its range, raises ``cantools.database.EncodeError``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cantools

__all__ = [
    "CONFIG",
    "SENSORS_A",
    "SENSORS_B",
    "SETPOINT",
    "SETPOINT_COUNTER_MOD",
    "STATUS",
    "Calibration",
    "ChannelCalibration",
    "Codec",
    "FrameChecker",
    "FramePlan",
    "bus_load",
    "crc8_j1850",
    "default_dbc_path",
    "frame_bits",
]

SENSORS_A = "DAQ_SENSORS_A"
SENSORS_B = "DAQ_SENSORS_B"
SETPOINT = "VALVE_SETPOINT"
CONFIG = "DAQ_CONFIG"
STATUS = "DAQ_STATUS"
_COUNTER_MOD = 16
_SEQ_MOD = 65536
SETPOINT_COUNTER_MOD = 8
"""DAQ_SENSORS_A's ``SetpointCounter``: the driving VALVE_SETPOINT's AliveCounter mod 8."""
_ADC_MAX_V = 10.0 * 65535 / 65536  # the 16-bit ADC's last count


def _crc8_step(crc: int) -> int:
    """Eight shifts of the CRC-8 register (polynomial 0x1D) for one input byte."""
    for _ in range(8):
        crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


_CRC8_TABLE = bytes(_crc8_step(i) for i in range(256))


def crc8_j1850(data: bytes) -> int:
    """CRC-8 SAE J1850: polynomial 0x1D, initial value 0xFF, final XOR 0xFF (one table
    look-up per byte: three frames per sample, so the bit loop's 72 steps showed)."""
    crc = 0xFF
    table = _CRC8_TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ 0xFF


def default_dbc_path() -> Path:
    """``config/elhs_bench.dbc`` of the workspace, else the installed copy."""
    for base in Path(__file__).resolve().parents:
        candidate = base / "config" / "elhs_bench.dbc"
        if candidate.is_file():
            return candidate
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("elhs_daq_bridge")) / "config" / "elhs_bench.dbc"
    except Exception:  # no ament index (a plain venv): the workspace copy is the one
        return Path("config/elhs_bench.dbc")


class _SignalPlan:
    """One little-endian integer signal: its bits ``(raw >> shift) & mask``."""

    __slots__ = (
        "identity",
        "length",
        "mask",
        "maximum",
        "minimum",
        "name",
        "offset",
        "scale",
        "shift",
        "signed",
        "tolerance",
    )

    def __init__(self, sig: Any) -> None:
        self.name = str(sig.name)
        self.shift = int(sig.start)
        self.length = int(sig.length)
        self.mask = (1 << self.length) - 1
        self.signed = bool(sig.is_signed)
        self.scale = sig.scale
        self.offset = sig.offset
        self.identity = sig.scale == 1 and sig.offset == 0
        self.minimum = sig.minimum
        self.maximum = sig.maximum
        self.tolerance = abs(sig.scale) * 1e-6  # cantools' range check allows this much


class FramePlan:
    """A frame's signals packed into and out of one little-endian integer, compiled
    from cantools' definitions (``plan_for`` gives None where they do not fit)."""

    def __init__(self, msg: Any) -> None:
        self.name = str(msg.name)
        self.length = int(msg.length)
        self.signals = tuple(_SignalPlan(s) for s in msg.signals)
        self.names = frozenset(s.name for s in self.signals)

    @classmethod
    def plan_for(cls, msg: Any) -> FramePlan | None:
        plain = (
            not msg.is_multiplexed()
            and not getattr(msg, "is_container", False)
            and msg.length <= 8
            and all(
                s.byte_order == "little_endian"
                and not s.is_float
                and not s.conversion.choices
                and type(s.conversion).__name__ in ("IdentityConversion", "LinearConversion")
                for s in msg.signals
            )
        )
        return cls(msg) if plain else None

    def decode(self, data: bytes) -> dict[str, float]:
        raw = int.from_bytes(data, "little")
        out: dict[str, float] = {}
        for s in self.signals:
            v = (raw >> s.shift) & s.mask
            if s.signed and v >> (s.length - 1):
                v -= 1 << s.length
            out[s.name] = float(v) if s.identity else v * s.scale + s.offset
        return out

    def encode(self, values: Mapping[str, float]) -> bytearray:
        if values.keys() != self.names:
            missing = sorted(self.names - values.keys())
            unknown = sorted(values.keys() - self.names)
            raise cantools.database.EncodeError(
                f"{self.name}: signals missing {missing}, unknown {unknown}"
            )
        raw = 0
        for s in self.signals:
            value = values[s.name]
            if not isinstance(value, (int, float)) or value != value:
                raise cantools.database.EncodeError(f"{self.name}.{s.name}: {value!r}")
            if (s.minimum is not None and value < s.minimum - s.tolerance) or (
                s.maximum is not None and value > s.maximum + s.tolerance
            ):
                raise cantools.database.EncodeError(
                    f"{self.name}.{s.name} = {value}: outside [{s.minimum}, {s.maximum}]"
                )
            r = round(value) if s.identity else round((value - s.offset) / s.scale)
            low, high = (
                (-(1 << (s.length - 1)), (1 << (s.length - 1)) - 1) if s.signed else (0, s.mask)
            )
            if not low <= r <= high:
                raise cantools.database.EncodeError(f"{self.name}.{s.name}: raw {r} does not fit")
            raw |= (r & s.mask) << s.shift
        return bytearray(raw.to_bytes(self.length, "little"))


class Codec:
    """The bench's frames from a DBC file: ``encode`` adds counter and CRC."""

    def __init__(self, dbc: Path | None = None) -> None:
        db: Any = cantools.database.load_file(str(dbc or default_dbc_path()))
        self.db = db
        self.messages: dict[str, Any] = {m.name: m for m in db.messages}
        for name in (SENSORS_A, SENSORS_B, SETPOINT, CONFIG, STATUS):
            if name not in self.messages:
                raise ValueError(f"{dbc}: the DBC has no frame {name}")
        self.by_id: dict[int, Any] = {m.frame_id: m for m in db.messages}
        self._counters: dict[str, int] = dict.fromkeys(self.messages, 0)
        self._crc_in_last_byte = {m.frame_id for m in db.messages if _crc_is_last_byte(m)}
        # the compiled plans (None: cantools itself), by frame id
        self.plans: dict[int, FramePlan | None] = {
            m.frame_id: FramePlan.plan_for(m) for m in db.messages
        }

    def frame_id(self, name: str) -> int:
        return int(self.messages[name].frame_id)

    def has_signal(self, name: str, signal: str) -> bool:
        """Whether frame ``name`` of this DBC has ``signal`` (an optional output such as
        ``HydraulicEnable``, which an older DBC may not have)."""
        return any(s.name == signal for s in self.messages[name].signals)

    def encode(self, name: str, signals: Mapping[str, float]) -> bytes:
        """The frame's bytes with the next alive counter and the CRC (cantools, strict:
        a value outside a signal's range raises ``cantools.database.EncodeError``)."""
        msg = self.messages[name]
        counter = self._counters[name]
        self._counters[name] = (counter + 1) % _COUNTER_MOD
        return self._encode(msg, {**signals, "AliveCounter": counter})

    def last_counter(self, name: str) -> int:
        """The alive counter the last :meth:`encode` of frame ``name`` gave it."""
        return (self._counters[name] - 1) % _COUNTER_MOD

    def encode_with_counter(self, name: str, signals: Mapping[str, float], counter: int) -> bytes:
        """As :meth:`encode` with a given counter (fault injection, tests)."""
        return self._encode(self.messages[name], {**signals, "AliveCounter": counter})

    def _encode(self, msg: Any, signals: Mapping[str, float]) -> bytes:
        values = {**signals, "CRC": 0}
        plan = self.plans[msg.frame_id]
        raw = plan.encode(values) if plan else bytearray(msg.encode(values, strict=True))
        crc = crc8_j1850(_crc_input(msg.frame_id, raw))
        if msg.frame_id in self._crc_in_last_byte:
            raw[7] = crc  # what cantools packs for CRC = crc there (tests/bridge/test_frames)
            return bytes(raw)
        values["CRC"] = crc
        return bytes(plan.encode(values) if plan else msg.encode(values, strict=True))

    def decode(self, frame_id: int, data: bytes) -> tuple[str, dict[str, float]] | None:
        """(name, signals) of a frame of the DBC, None for an unknown id."""
        msg = self.by_id.get(frame_id)
        if msg is None:
            return None
        return msg.name, self.decode_signals(msg, bytes(data))

    def decode_signals(self, msg: Any, data: bytes) -> dict[str, float]:
        """Every signal of frame ``msg`` from its bytes (their length checked before)."""
        plan = self.plans[msg.frame_id]
        return plan.decode(data) if plan else _floats(msg.decode(data, decode_choices=False))


def _crc_is_last_byte(msg: Any) -> bool:
    """Whether the DBC puts the frame's ``CRC`` in its whole last byte, unsigned and
    unscaled (``config/elhs_bench.dbc`` does): then the CRC is that byte of the frame
    cantools packed with ``CRC = 0``, and one encode per frame suffices, not two."""
    sig = next((s for s in msg.signals if s.name == "CRC"), None)
    return bool(
        sig is not None
        and msg.length == 8
        and sig.start == 56
        and sig.length == 8
        and sig.byte_order == "little_endian"
        and not sig.is_signed
        and sig.scale == 1
        and sig.offset == 0
    )


def _floats(decoded: Any) -> dict[str, float]:
    return {str(k): float(v) for k, v in decoded.items()}


def _crc_input(frame_id: int, data: bytes | bytearray) -> bytes:
    return bytes((frame_id & 0xFF, (frame_id >> 8) & 0xFF)) + bytes(data[:7])


class FrameChecker:
    """Length, CRC and alive counter of received frames; counts refusals by reason.

    ``counters``: ``received``, ``used``, ``unknown_id``, ``bad_length``, ``bad_crc``,
    ``repeated_counter``, ``counter_jump``, ``undecodable``. The first frame of an id
    (and the first after :meth:`resync`) sets its counter reference; afterwards a frame
    whose counter is not the previous + 1 (mod 16) is not used, but becomes the new
    reference, so one lost frame costs one more frame, not the stream.
    """

    def __init__(self, codec: Codec) -> None:
        self.codec = codec
        self.counters: dict[str, int] = dict.fromkeys(
            (
                "received",
                "used",
                "unknown_id",
                "bad_length",
                "bad_crc",
                "repeated_counter",
                "counter_jump",
                "undecodable",
            ),
            0,
        )
        self._last: dict[int, int] = {}

    def resync(self) -> None:
        self._last.clear()

    def check(
        self, frame_id: int, data: bytes, is_remote: bool = False
    ) -> tuple[str, dict[str, float]] | None:
        """(name, signals) of a frame that may be used; None (counted) otherwise."""
        c = self.counters
        c["received"] += 1
        msg: Any = self.codec.by_id.get(frame_id)
        if msg is None or is_remote:
            c["unknown_id"] += 1
            return None
        if len(data) != msg.length:
            c["bad_length"] += 1
            return None
        raw = bytes(data)
        try:
            signals = self.codec.decode_signals(msg, raw)
        except Exception:  # a payload cantools refuses
            c["undecodable"] += 1
            return None
        if int(signals["CRC"]) != crc8_j1850(_crc_input(frame_id, raw)):
            c["bad_crc"] += 1
            return None
        counter = int(signals["AliveCounter"])
        last = self._last.get(frame_id)
        self._last[frame_id] = counter
        if last is not None:
            if counter == last:
                c["repeated_counter"] += 1
                return None
            if counter != (last + 1) % _COUNTER_MOD:
                c["counter_jump"] += 1
                return None
        c["used"] += 1
        return str(msg.name), signals


@dataclass(frozen=True)
class ChannelCalibration:
    """Voltage -> SI of one sensor channel: ``value = gain * (volts - offset_v)``;
    a voltage outside ``[min_v, max_v]`` is a broken wire or a failed sensor."""

    offset_v: float
    gain: float
    min_v: float
    max_v: float

    def to_si(self, volts: float) -> float:
        """The SI value, NaN when the voltage is outside the channel's valid range."""
        if not (math.isfinite(volts) and self.min_v <= volts <= self.max_v):
            return math.nan
        return self.gain * (volts - self.offset_v)

    def to_volts(self, value: float) -> float:
        """The sensor's voltage for an SI value (the emulator's sensor), within the ADC's
        range (0 V to 1 count below 10 V)."""
        return min(_ADC_MAX_V, max(0.0, value / self.gain + self.offset_v))


@dataclass(frozen=True)
class Calibration:
    position: ChannelCalibration
    p1: ChannelCalibration
    p2: ChannelCalibration
    supply: ChannelCalibration

    @classmethod
    def from_params(cls, b: Any) -> Calibration:
        """From the ``bridge.*`` parameters (elhs_core.node_params.BridgeParams)."""

        def ch(prefix: str) -> ChannelCalibration:
            return ChannelCalibration(
                getattr(b, f"{prefix}_offset_v"),
                getattr(b, f"{prefix}_gain"),
                getattr(b, f"{prefix}_min_v"),
                getattr(b, f"{prefix}_max_v"),
            )

        return cls(ch("position"), ch("p1"), ch("p2"), ch("supply"))


def frame_bits(data_bytes: int, worst_case_stuffing: bool = True) -> int:
    """Bits on the wire of one classic CAN frame with an 11-bit id (interframe space
    included): 47 + 8 n, plus the stuff bits, at most one per 4 bits of the 34 + 8 n
    stuffed bits (SOF to CRC) in the worst case."""
    bits = 47 + 8 * data_bytes
    if worst_case_stuffing:
        bits += (34 + 8 * data_bytes - 1) // 4
    return bits


def bus_load(codec: Codec, bitrate: int, rate_hz: float = 1000.0) -> dict[str, float]:
    """Fraction of the bus the DBC's cyclic frames take at ``rate_hz`` samples per
    second: two sensor frames and one setpoint per sample, the status at 10 Hz and
    the configuration at 1 Hz; best case (no stuff bit) and worst case."""
    per_s = {SENSORS_A: rate_hz, SENSORS_B: rate_hz, SETPOINT: rate_hz, STATUS: 10.0, CONFIG: 1.0}
    out = {}
    for name, worst in (("best", False), ("worst", True)):
        bits = sum(n * frame_bits(codec.messages[m].length, worst) for m, n in per_s.items())
        out[name] = bits / bitrate
    return out
