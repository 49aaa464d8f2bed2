"""The bridge's logic without a bus and without ROS: frames in, samples and frames out.

:class:`BridgeCore` is what ``daq_bridge`` runs between python-can and rclpy:

* **Sensors**: received frames pass :class:`~elhs_daq_bridge.frames.FrameChecker`
  (length, CRC, alive counter; refusals counted by reason), then the sequence window
  on ``SampleSeq`` (:class:`elhs_core.streams.SeqGuard`, the topics' rule, on the
  16-bit counter unwrapped): a frame behind the last sample (a replay, a late frame)
  or more than ``bridge.sensor_seq_window`` ahead is refused and counted, never
  replaces a good sample and holds nothing back; ``bridge.sensor_resync_samples``
  consecutive samples of a new sequence (a DAQ restart) are adopted, logged. Used
  frames are calibrated (:class:`~elhs_daq_bridge.frames.Calibration`) and assembled
  by ``SampleSeq``; a sample is published when both sensor frames of it are in, or,
  if one never comes, when the next sample starts, with the missing channels NaN and
  flagged. ``seq`` counts published samples.
* **Plausibility**: each sample passes the topics' rules
  (:class:`elhs_core.plausibility.StateChecker` on ``limits.*``: range, a pressure
  above the model's supply plus ``limits.supply_margin_pa``, the rod's speed and
  acceleration, the pressure rate); an implausible channel is published NaN-free
  with its FLAG_*_INVALID bit (the controller answers it with the safe command) and
  counted by reason; ``bridge.implausible_samples_max`` invalid samples in a row
  while armed latch a fault.
* **Watchdogs** run on the frames' arrival time (the receive timestamp, not the time
  a frame is processed), so a queue of old frames does not look fresh, and only used
  frames feed the sensor watchdog: a stream of refused frames is a silent sensor.
* **Valve**: commands go through the valve side's rules
  (:class:`elhs_core.valve_side.ValveSide`, the same as ``plant_sim``'s), then the
  output limits: clamp to ``bridge.max_command_v``, slew rate, soft stroke limits
  (near an end a command that pushes further is cut to 0).
* **Arming**: starts disarmed (valve frame: 0 V, ``Enable`` 0, ``HydraulicEnable``
  0). :meth:`arm` checks the preconditions (fresh, valid sensor frames, pressures
  below the trip, position in the soft stroke, no estop); :meth:`disarm`,
  :meth:`estop` and every fault stop at once. Faults latch until the next successful
  :meth:`arm`: command watchdog, sensor watchdog, over-pressure, implausible samples,
  bus fault.
* **Stop categories** (IEC 60204-1, :class:`elhs_core.valve_side.StopCategory`): a
  fault of the commands (the command watchdog, no command after arming, a foreign
  publisher) while the position is trusted is a category 2 stop: every sample is
  answered by the valve side's position hold (``safe_stop.*``, ``Enable`` 1,
  ``FLAG_SAFE_HOLD``), without the controller, until the operator acts. Every other
  stop, and a hold whose position stops being trusted (an invalid or stale position),
  is category 0: 0 V, ``Enable`` 0, ``HydraulicEnable`` 0 (pump or blocking valve off).
  A sample whose position the DAQ could not measure (its frame in, the value outside
  the calibrated range: a broken wire) while armed is a fault at once.
* **The DAQ's output watchdog, tested** (commissioning, :meth:`start_watchdog_test`):
  armed at 0 V, no valve frame goes out for three watchdog times; ``DAQ_STATUS`` must
  report the output off within the DAQ's configured time (:attr:`watchdog_test`). The
  test ends in a latched fault (category 0), so nothing resumes by itself.
* **Transitions** are appended to :attr:`events` once each, with their cause, for
  ``/rosout``, ``bridge_status`` and ``/diagnostics``.

Lockstep (``lockstep=True``, the emulator steps sample k+1 only on the valve frame
for sample k): while disarmed the bridge withholds the valve frame, so simulated time
does not run away; :meth:`arm` answers the current sample at once.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from elhs_core.flags import (
    FLAG_P1_INVALID,
    FLAG_P2_INVALID,
    FLAG_POSITION_INVALID,
    FLAG_SAFE_COMMAND_ACTIVE,
    FLAG_SAFE_HOLD,
    FLAG_SENSOR_FAULT,
    FLAG_SUPPLY_INVALID,
)
from elhs_core.params import LimitsParams
from elhs_core.plausibility import StateChecker
from elhs_core.streams import SeqGuard, SeqVerdict
from elhs_core.valve_side import SAFE_COMMAND_V, Applied, StopCategory, ValveSide
from elhs_daq_bridge.arming import ArmRefusal, PreArmCheck, Refusal
from elhs_daq_bridge.frames import (
    CONFIG,
    SENSORS_A,
    SENSORS_B,
    SETPOINT,
    SETPOINT_COUNTER_MOD,
    STATUS,
    Calibration,
    Codec,
    FrameChecker,
)

__all__ = [
    "ARMED",
    "DISARMED",
    "FAULT",
    "BridgeCore",
    "BridgeState",
    "BusState",
    "Frame",
    "Sample",
]


class BridgeState(enum.IntEnum):
    """The bridge's state: the values of elhs_msgs/BridgeStatus.STATE_*."""

    DISARMED = 0
    ARMED = 1
    FAULT = 2


DISARMED, ARMED, FAULT = BridgeState.DISARMED, BridgeState.ARMED, BridgeState.FAULT


class BusState(enum.StrEnum):
    """The CAN interface as the bridge sees it (``BridgeStatus.bus_state``)."""

    ACTIVE = "active"
    ERROR_PASSIVE = "error_passive"
    BUS_OFF = "bus_off"
    DISCONNECTED = "disconnected"  # the interface vanished (unplugged, link down)
    CLOSED = "closed"  # closed on purpose (the lifecycle's cleanup)


_BUS_UNUSABLE = (BusState.BUS_OFF, BusState.DISCONNECTED, BusState.CLOSED)
ARM_COMMAND_TIMEOUT_S = 1.0  # armed, and no command at all for this long: a fault
_SEQ_MOD = 1 << 16
_SENT_KEPT = 256  # valve frames remembered for the DAQ's SetpointCounter (256 ms at 1 kHz)
WATCHDOG_TEST_MAX_V = 0.05  # the DAQ output watchdog test starts only from 0 V (+- this)
_INVALID = FLAG_POSITION_INVALID | FLAG_P1_INVALID | FLAG_P2_INVALID | FLAG_SENSOR_FAULT


@dataclass(frozen=True)
class Frame:
    """A frame to send: id and payload."""

    frame_id: int
    data: bytes


@dataclass
class Sample:
    """One published state sample, SI units (NaN + flag for a missing channel)."""

    seq: int
    daq_seq: int
    position_m: float
    p1_pa: float
    p2_pa: float
    supply_pa: float
    flags: int
    valve_command_v: float  # what the valve was given over the period ending here


@dataclass
class _WatchdogTest:
    last_setpoint_t: float  # the last valve frame sent before the silence
    until: float
    cut_t: float | None = None  # the first DAQ_STATUS with the output off


@dataclass
class _Pending:
    daq_seq: int
    a: dict[str, float] | None = None
    b: dict[str, float] | None = None
    t_first: float = 0.0
    sample_index: int = 0  # SampleSeq unwrapped (the plausibility rules' time base)


@dataclass
class BridgeCore:
    codec: Codec
    calibration: Calibration
    params: Any  # elhs_core.node_params.BridgeParams
    rated_voltage_v: float = 10.0
    seq_window: int = 50
    period_s: float = 1e-3
    lockstep: bool = False
    limits: LimitsParams = field(default_factory=LimitsParams)
    supply_pa: float = math.inf  # the model's supply pressure (the plausibility bound)
    hold_gain_v_m: float = 0.0  # safe_stop.*: the category 2 stop's position hold
    hold_max_v: float = 0.0
    state: int = DISARMED
    estopped: bool = False
    faults: list[str] = field(default_factory=list)
    events: list[str] = field(default_factory=list)
    notices: list[str] = field(default_factory=list)
    counters: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.checker = FrameChecker(self.codec)
        timeout = self.params.lockstep_timeout_s if self.lockstep else self.params.command_timeout_s
        self.valve = self._valve_side(timeout)
        self.stop = StopCategory.OFF  # how the current stop (disarmed or fault) stops
        # the DBC's hydraulic-enable output (pump or blocking valve); an older DBC has none
        self._hydraulic_output = self.codec.has_signal(SETPOINT, "HydraulicEnable")
        self.counters.update(
            {
                "samples": 0,
                "incomplete_samples": 0,
                "frames_sent": 0,
                "bus_error_frames": 0,
                "reconnects": 0,
                "safe_frames": 0,
                "hold_frames": 0,
            }
        )
        self._pending: _Pending | None = None
        self.last_refusal: Refusal | None = None  # of the last arm() (None: it armed)
        self.sequence = SeqGuard(
            int(self.params.sensor_seq_window), int(self.params.sensor_resync_samples)
        )
        self._refused_seq: int | None = None  # unwrapped SampleSeq of the last refused frame
        self._frames_of_last: set[str] = set()  # the frames of the last sample taken
        self.counters.update(
            {
                "repeated_sample_frames": 0,
                "old_sample_frames": 0,
                "seq_jump_frames": 0,
                "seq_resyncs": 0,
                "lost_samples": 0,
                # the DAQ drove a period with an older setpoint than the last one sent (a
                # frame that came after its tick)
                "late_setpoints": 0,
            }
        )
        self.plausibility = StateChecker(self.limits, self.period_s, self.supply_pa)
        self.counters.update(
            {
                "implausible_samples": 0,
                "implausible_range": 0,
                "implausible_rate": 0,
                "implausible_non_finite": 0,
            }
        )
        self._invalid_run = 0  # published samples in a row with an invalid channel
        self._rule_bits = 0  # of the last sample: what the plausibility rules refused
        self._last_sensor_t = {SENSORS_A: -math.inf, SENSORS_B: -math.inf}
        self._last_sample: Sample | None = None
        self._sent_v = SAFE_COMMAND_V  # setpoint of the last valve frame
        self._sent_t = -math.inf
        self._answered_daq: int | None = None  # daq seq of the last valve frame sent
        self._applied_v = SAFE_COMMAND_V
        self._applied_flags = 0
        # the last valve frames sent: (alive counter mod 8, when, setpoint, flags); the
        # newest one sent before a sample arrived with the counter its SetpointCounter
        # names drove the valve over its period (a backlog of samples, processed after
        # newer frames went out, must not take theirs)
        self._sent_frames: deque[tuple[int, float, float, int]] = deque(maxlen=_SENT_KEPT)
        self._last_command_t = -math.inf
        self._held: tuple[float, int] | None = None  # the last command while not armed
        self._ever_armed = False
        self._commanded = False  # a command was taken since the last arm
        self.accepting = True
        self._unpublished: dict[str, dict[str, float]] = {}
        self._last_received: Sample | None = None  # before accepting: for the arm check
        self.done = False  # bridge.stop_after_samples reached: disarmed, nothing published
        self._done_t = math.inf
        self.bus_state = BusState.ACTIVE
        self._last_signals: tuple[dict[str, float] | None, dict[str, float] | None] = (None, None)
        self.daq_status: dict[str, float] = {}  # the last DAQ_STATUS frame's signals
        self._wd_test: _WatchdogTest | None = None
        # the last DAQ output watchdog test: last setpoint -> output off (s; None: not
        # cut), and its outcome in words
        self.watchdog_test: tuple[float | None, str] | None = None

    # -- transitions -----------------------------------------------------------------
    def _event(self, text: str) -> None:
        """A transition (arm, disarm, fault, stop, bus): logged and the last transition."""
        self.events.append(text)

    def _notice(self, text: str) -> None:
        """Something of the sensor stream worth a log line that is not a transition
        (samples lost, a sequence resumed or resynchronised)."""
        self.notices.append(text)

    def _valve_side(self, timeout_s: float) -> ValveSide:
        return ValveSide(
            self.rated_voltage_v, timeout_s, self.seq_window, self.hold_gain_v_m, self.hold_max_v
        )

    def fault(self, cause: str, category: StopCategory = StopCategory.OFF) -> list[Frame]:
        """Latch a fault (once per cause while latched) and stop at once: ``category``
        HOLD (a fault of the commands) holds the rod while its position is trusted and
        a hold is configured; anything else, or a second fault of another kind, is a
        category 0 stop."""
        self._abort_watchdog_test(f"fault: {cause}")  # the safe frame goes out at once
        kind = cause.split(" (", 1)[0]  # "valve heartbeat lost (59 ms)": one fault
        if all(f.split(" (", 1)[0] != kind for f in self.faults):
            self.faults.append(cause)
            self._event(f"fault: {cause}")
        hold = (
            category is StopCategory.HOLD
            and (self.state == ARMED or self.stop is StopCategory.HOLD)
            and math.isfinite(self._trusted_position(self._last_sample))
            and self.hold_gain_v_m > 0
        )
        was_holding = self.state == FAULT and self.stop is StopCategory.HOLD
        self.state = FAULT
        if hold:
            if not was_holding:
                self.stop = StopCategory.HOLD
                self._event("safe stop: category 2, the rod held where it is")
            return self._hold_frames(self._sent_t)
        return self._stop_off(self._sent_t)

    def _stop_off(self, now: float) -> list[Frame]:
        """Category 0: 0 V, Enable 0, hydraulics off."""
        if self.stop is StopCategory.HOLD and self.state == FAULT:
            self._event("safe stop: category 0 (the hold ended: position not trusted)")
        self.stop = StopCategory.OFF
        self.valve.end_stop()
        return self._safe_frames(now)

    @staticmethod
    def _trusted_position(s: Sample | None) -> float:
        """The position of sample ``s`` when it may be held on, NaN when not (flagged
        invalid; a stale one: the sensor watchdog ends the hold at the next tick)."""
        if s is None or s.flags & (FLAG_POSITION_INVALID | FLAG_SENSOR_FAULT):
            return math.nan
        return s.position_m

    def _hold_frames(self, now: float) -> list[Frame]:
        """Category 2: the valve side's position hold on the last (trusted) sample."""
        v = self.valve.hold_command(self._trusted_position(self._last_sample))
        if v is None:
            return self._stop_off(now)
        self.counters["hold_frames"] += 1
        return self._valve_frame(
            self._clamp(v), enable=True, flags=FLAG_SAFE_COMMAND_ACTIVE | FLAG_SAFE_HOLD, now=now
        )

    def arm(self, now: float) -> tuple[bool, str, list[Frame]]:
        """Arm if every pre-arm check passes: (ok, reason, frames to send). The reason
        of a refusal is :meth:`Refusal.message` (also in :attr:`last_refusal`)."""
        refused = self.last_refusal = self._arm_refusal(now)
        if refused is not None:
            why = refused.message()
            self._event(f"arm refused: {why}")
            return False, why, []
        self.faults.clear()
        self.state = ARMED
        self._ever_armed = True
        self.valve = self._valve_side(self.valve.command_timeout_s)
        self.stop = StopCategory.OFF
        self._last_command_t = now
        self._commanded = False
        self._sent_v, self._sent_t = SAFE_COMMAND_V, now  # the slew limit starts from safe
        if self._last_sample is not None:
            self.valve.published(self._last_sample.seq)
        self._event("armed")
        frames: list[Frame] = []
        # lockstep: the current sample is answered with its command, which may have
        # come while disarmed (then now) or is still to come (then when it does)
        if self.lockstep and self._last_sample is not None and self._held is not None:
            v, seq = self._held
            if seq == self._last_sample.seq:
                self.valve.offer(v, seq, now)
                frames = self._apply(self.valve.step(now), now)
        return True, "armed", frames

    def _arm_refusal(self, now: float) -> Refusal | None:
        """The first pre-arm check that fails, with its value (None: all pass)."""
        for c in self.pre_arm_checks(now):
            if not c.passed:
                return Refusal(c.check, c.value)
        return None

    def pre_arm_checks(self, now: float) -> list[PreArmCheck]:
        """Every pre-arm check, in order, with its value (what the operator sees)."""
        checks = [
            PreArmCheck(
                ArmRefusal.ESTOP,
                not self.estopped,
                "emergency stop latched (publish false on estop first)"
                if self.estopped
                else "emergency stop clear",
            ),
            PreArmCheck(
                ArmRefusal.BUS,
                self.bus_state not in _BUS_UNUSABLE,
                f"CAN bus {self.bus_state}",
            ),
        ]
        fresh_limit = self._fresh_limit()
        ages = []
        stale = ""
        for name, t in self._last_sensor_t.items():
            age = "never received" if t == -math.inf else f"{(now - t) * 1e3:.1f} ms old"
            ages.append(f"{name} {age}")
            if now - t > fresh_limit and not stale:
                stale = f"sensor frame {name} not fresh ({age})"
        checks.append(
            PreArmCheck(
                ArmRefusal.SENSOR_STALE,
                not stale,
                stale or f"sensor frames fresh ({', '.join(ages)}; limit {fresh_limit * 1e3:g} ms)",
            )
        )
        s = self._last_sample or self._last_received
        checks.append(
            PreArmCheck(
                ArmRefusal.NO_SAMPLE,
                s is not None,
                "no sensor sample yet" if s is None else f"sample {s.daq_seq} (SampleSeq)",
            )
        )
        if s is None:
            return checks
        invalid = s.flags & _INVALID
        checks.append(
            PreArmCheck(
                ArmRefusal.SAMPLE_INVALID,
                not invalid,
                f"the last sample is invalid (flags {invalid:#x})"
                if invalid
                else "the last sample valid and plausible",
            )
        )
        b = self.params
        limit = b.over_pressure_pa / 1e6
        outside = ""
        shown = []
        for name, v in (("P1", s.p1_pa), ("P2", s.p2_pa), ("supply", s.supply_pa)):
            shown.append(f"{name} {v / 1e6:.2f}")
            if math.isfinite(v) and not 0.0 <= v <= b.over_pressure_pa and not outside:
                outside = f"{name} = {v / 1e6:.2f} MPa outside [0, {limit:g}] MPa"
        checks.append(
            PreArmCheck(
                ArmRefusal.PRESSURE,
                not outside,
                outside or f"pressures {', '.join(shown)} MPa, under the {limit:g} MPa trip",
            )
        )
        inside = b.soft_stroke_min_m <= s.position_m <= b.soft_stroke_max_m
        stroke = f"[{b.soft_stroke_min_m * 1e3:g}, {b.soft_stroke_max_m * 1e3:g}] mm"
        checks.append(
            PreArmCheck(
                ArmRefusal.POSITION,
                inside,
                f"position {s.position_m * 1e3:.2f} mm "
                + ("inside" if inside else "outside")
                + f" the soft stroke {stroke}",
            )
        )
        return checks

    def _fresh_limit(self) -> float:
        """How old the last used sensor frame may be (the sensor watchdog's time)."""
        b = self.params
        return float(b.lockstep_timeout_s if self.lockstep else b.sensor_timeout_s)

    def disarm(self, cause: str = "operator") -> list[Frame]:
        """The operator's stop: category 0, whatever held the rod before."""
        self._abort_watchdog_test(f"disarmed: {cause}")
        if self.state != DISARMED:
            self._event(f"disarmed: {cause}")
        self.state = DISARMED
        return self._stop_off(self._sent_t)

    def estop(self, active: bool) -> list[Frame]:
        if active and not self.estopped:
            self.estopped = True
            self._event("emergency stop")
            return self.fault("emergency stop")
        if not active and self.estopped:
            self.estopped = False
            self._event("emergency stop released (arm again to run)")
        return []

    # -- frames in -------------------------------------------------------------------
    def on_frame(
        self, frame_id: int, data: bytes, now: float, is_remote: bool = False
    ) -> list[Sample]:
        """A received frame; the samples it completes (usually 0 or 1)."""
        checked = self.checker.check(frame_id, data, is_remote)
        if checked is None:
            return []
        name, signals = checked
        if name == STATUS:
            self._on_daq_status(signals, now)
            return []
        if name not in (SENSORS_A, SENSORS_B):
            return []  # our own frames: nothing to assemble
        daq_seq = int(signals["SampleSeq"])
        use = self._in_sequence(daq_seq, name, now)
        if use is True or (use is None and self.lockstep):
            # a used frame is fresh; so, in lockstep, is the emulator's hold repeating
            # the sample while it waits. In real time a repeat is nothing new: not fresh
            self._last_sensor_t[name] = max(self._last_sensor_t[name], now)
        if use is not True or self.done:
            return []
        if not self.accepting:  # assembled for the arm check, not published
            self._frames_of_last.discard(name)  # so that it is published once accepting
            self._unpublished[name] = signals
            if len(self._unpublished) == 2:
                a, b = self._unpublished[SENSORS_A], self._unpublished[SENSORS_B]
                if a["SampleSeq"] == b["SampleSeq"]:
                    index = self.sequence.last or 0
                    self._last_received = self._sample(-1, _Pending(daq_seq, a, b, 0.0, index))
            return []
        out: list[Sample] = []
        p = self._pending
        if p is not None and p.daq_seq != daq_seq:
            if self._is_newer(daq_seq, p.daq_seq):
                out.append(self._publish(p, now))  # the other frame of it never came
                p = None
            else:
                return []  # a frame of an older sample: too late
        if p is None:
            p = self._pending = _Pending(daq_seq, t_first=now, sample_index=self.sequence.last or 0)
        if name == SENSORS_A:
            p.a = signals
        else:
            p.b = signals
        if p.a is not None and p.b is not None:
            out.append(self._publish(p, now))
        return out

    @staticmethod
    def _is_newer(a: int, b: int) -> bool:
        return 0 < (a - b) % _SEQ_MOD < _SEQ_MOD // 2

    def _in_sequence(self, daq_seq: int, name: str, now: float) -> bool | None:
        """The sequence window: may frame ``name`` of sample ``daq_seq``, arrived at
        ``now``, be used?

        True: use it (a new sample in the window, or the other frame of the last one).
        False: refused and counted (behind the last sample, or beyond the window). None:
        a repeat of a frame of the last sample (the lockstep hold, a DAQ re-sending),
        dropped and counted, not a refusal. A sample is checked once: the second frame
        of a refused sample is refused with it. While the stream is alive (a frame used
        within the sensor timeout) a frame outside the window cannot start a
        resynchronisation: a burst of replayed samples is not a DAQ restart, which
        silences the old stream first. After such a silence a sample ahead is taken at
        once (the DAQ counted on while its frames were lost); one behind (a restart)
        after ``sensor_resync_samples`` in sequence.
        """
        g = self.sequence
        last = g.last
        if last is None:
            unwrapped = daq_seq
        else:
            step = (daq_seq - last) % _SEQ_MOD
            unwrapped = last + (step - _SEQ_MOD if step >= _SEQ_MOD // 2 else step)
        c = self.counters
        if unwrapped == last:
            if name not in self._frames_of_last:
                self._frames_of_last.add(name)
                return True
            c["repeated_sample_frames"] += 1
            return None
        if unwrapped == self._refused_seq:
            c[
                "old_sample_frames" if last is not None and unwrapped < last else "seq_jump_frames"
            ] += 1
            return False
        silent_s = now - max(self._last_sensor_t.values())
        alive = silent_s < self._fresh_limit()
        if (
            last is not None
            and alive
            and g.window < unwrapped - last <= g.window + int(silent_s / self.period_s)
        ):
            # samples lost on the way (a receive queue that overflowed while this
            # process stalled, frames lost on the bus): the DAQ counted on for as long
            # as nothing came. A jump that the time since the last used frame explains
            # is that; one it does not (a forged future SampleSeq) is refused below
            lost = unwrapped - last - 1
            g.reset()
            g.check(unwrapped)
            self._refused_seq = None
            self._frames_of_last = {name}
            c["lost_samples"] += lost
            self._notice(
                f"sensor samples lost: {lost} (SampleSeq {daq_seq} after "
                f"{silent_s * 1e3:.1f} ms without a frame)"
            )
            return True
        if last is not None and alive and not 0 < unwrapped - last <= g.window:
            self._refused_seq = unwrapped
            c["old_sample_frames" if unwrapped < last else "seq_jump_frames"] += 1
            return False
        if last is not None and not alive and unwrapped - last > g.window:
            # after a silence the same DAQ, having counted on: its sample is new, take it
            g.reset()
            g.check(unwrapped)
            self._refused_seq = None
            self._frames_of_last = {name}
            c["seq_resyncs"] += 1
            self._notice(
                f"sensor sequence resumed at SampleSeq {daq_seq} after {silent_s * 1e3:.1f} ms "
                f"of silence ({unwrapped - last} samples on)"
            )
            return True
        verdict = g.check(unwrapped)
        if verdict is SeqVerdict.ACCEPT:
            self._refused_seq = None
            self._frames_of_last = {name}
            if g.resynced:
                c["seq_resyncs"] += 1
                was = "-" if last is None else str(last % _SEQ_MOD)
                self._notice(
                    f"sensor sequence resynchronised: SampleSeq {daq_seq} adopted after "
                    f"{g.resync_samples} consecutive samples (was {was})"
                )
            return True
        self._refused_seq = unwrapped
        c["old_sample_frames" if verdict is SeqVerdict.OLD else "seq_jump_frames"] += 1
        return False

    def _publish(self, p: _Pending, now: float) -> Sample:
        self._pending = None
        seq = self.counters["samples"]
        self.counters["samples"] += 1
        if p.a is None or p.b is None:
            self.counters["incomplete_samples"] += 1
        sample = self._sample(seq, p)
        self._last_sample = sample
        self._last_signals = (p.a, p.b)  # their volts read at status time, not per sample
        self.valve.published(seq, self._trusted_position(sample))
        n = int(self.params.stop_after_samples)
        if n and seq >= n - 1:  # the run's last sample: nothing after it is published
            self.done = True
            self._done_t = now
        for v in (sample.p1_pa, sample.p2_pa, sample.supply_pa):
            if math.isfinite(v) and v > self.params.over_pressure_pa and self.state == ARMED:
                limit = self.params.over_pressure_pa / 1e6
                self.fault(f"over-pressure: {v / 1e6:.2f} MPa > {limit:g} MPa")
        if self.state == ARMED and p.a is not None and not math.isfinite(sample.position_m):
            self.fault("position not measured (the DAQ's value outside its calibrated range)")
        # the rules' verdicts and the DAQ's fault bit; a channel missing (its frame lost)
        # is the sensor watchdog's to judge, with its own timeout
        invalid = self._rule_bits & _INVALID
        self._invalid_run = self._invalid_run + 1 if invalid else 0
        n = int(self.params.implausible_samples_max)
        if self._invalid_run >= n and self.state == ARMED:
            self.fault(f"implausible sensor samples: {n} in a row (flags {invalid:#x})")
        return sample

    def _sample(self, seq: int, p: _Pending) -> Sample:
        cal = self.calibration
        flags = 0
        x = p1 = p2 = ps = math.nan
        if p.a is not None:
            x = cal.position.to_si(p.a["PositionVoltage"])
            p1 = cal.p1.to_si(p.a["P1Voltage"])
            if p.a.get("AdcFault"):
                flags |= FLAG_SENSOR_FAULT
        if p.b is not None:
            p2 = cal.p2.to_si(p.b["P2Voltage"])
            ps = cal.supply.to_si(p.b["SupplyVoltage"])
            if p.b.get("AdcFault"):
                flags |= FLAG_SENSOR_FAULT
        if not math.isfinite(ps):
            flags |= FLAG_SUPPLY_INVALID  # not measured (its frame missing, a broken wire)
        checker = self.plausibility
        implausible = checker.check(p.sample_index, x, p1, p2, ps)
        if implausible and seq >= 0:
            c, k = self.counters, checker.counters
            c["implausible_samples"] += 1
            c["implausible_range"] = k["range"]
            c["implausible_rate"] = k["rate"]
            c["implausible_non_finite"] = k["non_finite"]
        missing = (0 if p.a is not None else FLAG_POSITION_INVALID | FLAG_P1_INVALID) | (
            0 if p.b is not None else FLAG_P2_INVALID | FLAG_SUPPLY_INVALID
        )
        self._rule_bits = (implausible & ~missing) | (flags & FLAG_SENSOR_FAULT)
        flags |= implausible
        applied_v, applied_flags = self._driven(p)
        return Sample(seq, p.daq_seq, x, p1, p2, ps, flags | applied_flags, applied_v)

    def _driven(self, p: _Pending) -> tuple[float, int]:
        """What the valve was driven with over the period that ended at this sample, as
        the DAQ tells it: the valve at null when its output was off (``OutputOff``), else
        the setpoint of the frame ``SetpointCounter`` names (a frame that came after the
        DAQ's tick left the one before it applied). Without those signals (an older
        DAQ, the CiA 408 backend), or a sample missing a frame: the last one sent."""
        a, b = p.a, p.b
        if a is None or b is None or "OutputOff" not in b or self.params.backend != "daq":
            return self._applied_v, self._applied_flags
        if b["OutputOff"]:
            return SAFE_COMMAND_V, FLAG_SAFE_COMMAND_ACTIVE
        counter = int(a["SetpointCounter"])
        newest = True
        for c, t, v, flags in reversed(self._sent_frames):
            if t > p.t_first:
                continue  # sent after this sample arrived: it cannot have driven it
            if c == counter:
                if not newest:
                    self.counters["late_setpoints"] += 1
                return v, flags
            newest = False
        return self._applied_v, self._applied_flags  # not one of the frames kept

    def sample_frames(self, sample: Sample, now: float) -> list[Frame]:
        """What goes out when a sample is published. Armed: nothing until the command
        for it arrives. Not armed: the safe frame (Enable 0), which also keeps the
        DAQ's watchdog fed; in lockstep before the first arm, nothing (the emulator
        holds its time until the bridge is armed)."""
        if self.state == ARMED or (self.lockstep and not self._ever_armed):
            return []
        if self.state == FAULT and self.stop is StopCategory.HOLD:
            return self._hold_frames(now)
        return self._safe_frames(now)

    # -- commands in -----------------------------------------------------------------
    def on_command(
        self, voltage_v: float, state_seq: int, now: float, trusted: bool
    ) -> list[Frame]:
        """A ValveCommand: the valve frame it gives (the valve side's rules, then limits)."""
        if self.state != ARMED:
            self._held = (voltage_v, state_seq)
            return []
        taken = self.valve.offer(voltage_v, state_seq, now, authorised=trusted)
        if not taken:
            return []
        self._last_command_t = now
        self._commanded = True
        if self.lockstep and self.valve.held_seq() != self._current_seq():
            return []
        return self._apply(self.valve.step(now), now)

    def _current_seq(self) -> int | None:
        return None if self._last_sample is None else self._last_sample.seq

    def _apply(self, applied: Applied, now: float) -> list[Frame]:
        v = applied.voltage_v
        flags = applied.flags
        # the valve side's own safe stop: its position hold (category 2) drives the
        # valve, within the clamp; the valve at null (category 0) does not
        hold = bool(flags & FLAG_SAFE_HOLD)
        safe = bool(flags & FLAG_SAFE_COMMAND_ACTIVE) and not hold
        if hold:
            v = self._clamp(v)
        elif not safe:
            v = self._limit(v, now)
        frames = self._valve_frame(v, enable=not safe, flags=flags, now=now)
        if self.done and frames and self.state == ARMED:
            self._finish()
        return frames

    def _finish(self) -> None:
        self.state = DISARMED
        self._event(f"disarmed: run complete ({self.params.stop_after_samples} samples)")

    def _clamp(self, v: float) -> float:
        b = self.params
        return float(max(-b.max_command_v, min(b.max_command_v, v)))

    def _limit(self, v: float, now: float) -> float:
        b = self.params
        v = self._clamp(v)
        # lockstep: one sample period per frame; real time: the wall time since the last
        dt = self.period_s if self.lockstep else now - self._sent_t
        if math.isfinite(dt):
            step = b.slew_rate_v_s * max(dt, 0.0)
            v = max(self._sent_v - step, min(self._sent_v + step, v))
        s = self._last_sample
        x = s.position_m if s is not None else math.nan
        if (x >= b.soft_stroke_max_m and v > 0) or (x <= b.soft_stroke_min_m and v < 0):
            self.counters["soft_limit_cuts"] = self.counters.get("soft_limit_cuts", 0) + 1
            v = SAFE_COMMAND_V
        return v

    def _safe_frames(self, now: float) -> list[Frame]:
        self.counters["safe_frames"] += 1
        return self._valve_frame(
            SAFE_COMMAND_V, enable=False, flags=FLAG_SAFE_COMMAND_ACTIVE, now=now
        )

    def _valve_frame(self, v: float, enable: bool, flags: int, now: float) -> list[Frame]:
        if self.muted:
            return []  # the DAQ output watchdog test's silence: no valve frame at all
        s = self._last_sample
        daq_seq = s.daq_seq if s is not None else 0
        if self.lockstep and self._answered_daq == daq_seq:
            return []  # each sample is answered once: the emulator steps on it
        signals = {"SetpointVoltage": v, "Enable": int(enable), "SampleSeq": daq_seq}
        if self._hydraulic_output:  # on while the valve is driven (armed, or a hold)
            signals["HydraulicEnable"] = int(enable)
        data = self.codec.encode(SETPOINT, signals)
        self._sent_v = v
        if math.isfinite(now):
            self._sent_t = now
        self._answered_daq = daq_seq
        self._applied_v = v
        self._applied_flags = flags & (FLAG_SAFE_COMMAND_ACTIVE | FLAG_SAFE_HOLD)
        counter = self.codec.last_counter(SETPOINT) % SETPOINT_COUNTER_MOD
        self._sent_frames.append((counter, now, v, self._applied_flags))
        self.counters["frames_sent"] += 1
        return [Frame(self.codec.frame_id(SETPOINT), data)]

    # -- the DAQ's output watchdog, tested ------------------------------------------------
    def start_watchdog_test(self, now: float) -> str:
        """Stop sending valve frames for three DAQ watchdog times (at least 100 ms),
        armed at 0 V; "" when started, else why not."""
        if self.state != ARMED:
            return "not armed: arm first (the DAQ's output must be enabled to be cut)"
        if abs(self._sent_v) > WATCHDOG_TEST_MAX_V:
            return f"the valve command is {self._sent_v:+.3f} V: command 0 V first"
        if self._wd_test is not None:
            return "a test is running"
        span = max(3e-3 * self.params.output_watchdog_ms, 0.1)
        self._wd_test = _WatchdogTest(self._sent_t, now + span)
        self._event(f"DAQ output watchdog test: no valve frame for {span * 1e3:.0f} ms")
        return ""

    @property
    def muted(self) -> bool:
        """The DAQ output watchdog test's silence: no valve frame goes out."""
        return self._wd_test is not None

    @property
    def last_volts(self) -> dict[str, float]:
        """The raw volts of the last sample published (NaN where its frame was missing)."""
        a, b = self._last_signals
        nan = math.nan
        return {
            "position": a["PositionVoltage"] if a is not None else nan,
            "p1": a["P1Voltage"] if a is not None else nan,
            "p2": b["P2Voltage"] if b is not None else nan,
            "supply": b["SupplyVoltage"] if b is not None else nan,
        }

    def _on_daq_status(self, signals: dict[str, float], now: float) -> None:
        self.daq_status = signals
        t = self._wd_test
        if t is not None and t.cut_t is None and not signals.get("OutputEnabled", 1.0):
            t.cut_t = now

    def _abort_watchdog_test(self, cause: str) -> None:
        if self._wd_test is not None:
            self._wd_test = None
            self.watchdog_test = (None, f"aborted ({cause})")

    def _end_watchdog_test(self, now: float) -> list[Frame]:
        t = self._wd_test
        if t is None or now < t.until:
            return []
        self._wd_test = None
        limit = self.params.output_watchdog_ms
        if t.cut_t is None:
            after = None
            text = f"the DAQ kept its output on for {(now - t.last_setpoint_t) * 1e3:.0f} ms "
            text += f"with no setpoint (its watchdog: {limit} ms)"
        else:
            after = t.cut_t - t.last_setpoint_t
            text = f"the DAQ cut its output {after * 1e3:.1f} ms after the last setpoint "
            text += f"(its watchdog: {limit} ms)"
        self.watchdog_test = (after, text)
        return self.fault(f"DAQ output watchdog test done: {text}")

    def config_frame(self) -> Frame:
        """DAQ_CONFIG: the DAQ's own output watchdog (the valve goes safe if we die)."""
        self.counters["frames_sent"] += 1
        data = self.codec.encode(CONFIG, {"OutputWatchdogMs": self.params.output_watchdog_ms})
        return Frame(self.codec.frame_id(CONFIG), data)

    # -- watchdogs -------------------------------------------------------------------
    def tick(self, now: float) -> list[Frame]:
        """Periodic checks (the notifier never calls on silence): command and sensor
        watchdogs while armed; the sensor watchdog while a category 2 stop holds; the end
        of a DAQ output watchdog test."""
        if self._wd_test is not None:
            ended = self._end_watchdog_test(now)
            if ended:
                return ended
        if self.state == FAULT and self.stop is StopCategory.HOLD:
            limit = self._fresh_limit()
            for name, t in self._last_sensor_t.items():
                if now - t > limit:
                    return self.fault(
                        f"sensor watchdog: {name} silent for {(now - t) * 1e3:.1f} ms"
                    )
            return []
        if self.state != ARMED:
            return []
        b = self.params
        cmd_limit = b.lockstep_timeout_s if self.lockstep else b.command_timeout_s
        # the last sample's command never came: end safely anyway (in lockstep after the
        # lockstep timeout: under load the last command took more than the real-time 5 ms
        # and the run ended one valve step short)
        if self.done and now - self._done_t > cmd_limit:
            self._finish()
            return self._safe_frames(now)
        if not self._commanded:
            # nothing drives the valve until the first command after arming (its output
            # is still the safe one), so the watchdog starts with that command
            if now - self._last_command_t > max(ARM_COMMAND_TIMEOUT_S, cmd_limit):
                return self.fault("no command within 1 s of arming", StopCategory.HOLD)
        elif now - self._last_command_t > cmd_limit:
            silent_ms = (now - self._last_command_t) * 1e3
            return self.fault(
                f"command watchdog: no valid command for {silent_ms:.1f} ms", StopCategory.HOLD
            )
        sensor_limit = b.lockstep_timeout_s if self.lockstep else b.sensor_timeout_s
        for name, t in self._last_sensor_t.items():
            if now - t > sensor_limit:
                return self.fault(f"sensor watchdog: {name} silent for {(now - t) * 1e3:.1f} ms")
        return []

    def bus_error_frame(self) -> None:
        """An error frame on the bus: counted (the bus state is the controller's)."""
        self.counters["bus_error_frames"] += 1

    def bus_error(self, state: BusState) -> list[Frame]:
        """Error-passive, bus-off or a vanished interface: a fault."""
        state = BusState(state)  # a bad name raises here, not in a status message
        if self.bus_state != state:
            self._event(f"bus {state.value}")
        self.bus_state = state
        return self.fault(f"CAN bus {state.value}")

    def bus_closed(self) -> None:
        """The interface closed on purpose (the lifecycle's cleanup): disarmed; the
        next open starts the frame checks and the sample sequence anew."""
        if self.state == ARMED:
            self.disarm("bus closed")
        self.bus_state = BusState.CLOSED

    def reconnected(self) -> None:
        self.counters["reconnects"] += 1
        self.bus_state = BusState.ACTIVE
        self.checker.resync()
        self.sequence.reset()  # the DAQ may have restarted: its next sample starts anew
        self._refused_seq = None
        self._event("bus reconnected (stays disarmed until armed)")
        if self.state == ARMED:
            self.state = FAULT
