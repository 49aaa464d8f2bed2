"""The valve side's command rules (docs/safety.md): which command the valve applies, and when
it falls back to the safe command.

One module used by the plant simulator, and later by the CAN bridge and its emulator,
so the rules are the same everywhere. :class:`ValveSide` is fed with the samples the
valve side publishes (:meth:`ValveSide.published`) and the commands it receives
(:meth:`ValveSide.offer`), and answers, for each step from sample ``k`` to ``k + 1``,
the voltage to apply and the flags of the next published sample (:class:`Applied`).

Rules, in order (docs/safety.md):

* a command from a publisher that is not authorised is refused and never held;
* a command for a sample not yet published (``state_seq > k``) is refused;
* a command older than the window (``state_seq < k - seq_window``) is refused;
* a command older than the one held is ignored (reordering, not a fault);
* otherwise it becomes the command held, whatever its voltage;
* a refused command never replaces the one held, so one bogus message cannot lock
  out the real stream;
* at each step: no command held, or held for longer than the timeout, gives the safe
  command with ``FLAG_COMMAND_TIMEOUT``; a held voltage that is NaN/Inf or beyond the
  rated voltage gives the safe command with ``FLAG_COMMAND_INVALID``.

The safe stop (docs/safety.md, IEC 60204-1 stop categories): while the last
published position is trusted (:meth:`ValveSide.published` with a finite position),
every safe step is a **category 2 stop**: ``u = hold_gain_v_m * (x_hold - x)``,
clamped to ``hold_max_v``, ``x_hold`` the position when the stop began
(``FLAG_SAFE_HOLD``), so the rod comes to rest and stays there instead of drifting
on the valve's null bias into an end stop. Without a trusted position, or with
``hold_gain_v_m`` 0, it is a **category 0 stop**: :data:`SAFE_COMMAND_V`. The next
command applied ends the stop. It needs nothing but the valve side's own samples: no
controller.

No method but the constructor raises, whatever int or float it is given.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple

from elhs_core.errors import ParameterError
from elhs_core.flags import (
    FLAG_COMMAND_INVALID,
    FLAG_COMMAND_REFUSED,
    FLAG_COMMAND_TIMEOUT,
    FLAG_SAFE_COMMAND_ACTIVE,
    FLAG_SAFE_HOLD,
)
from elhs_core.flags import as_float as _as_float
from elhs_core.flags import as_int as _as_int

__all__ = [
    "FLAG_COMMAND_INVALID",
    "FLAG_COMMAND_REFUSED",
    "FLAG_COMMAND_TIMEOUT",
    "FLAG_SAFE_COMMAND_ACTIVE",
    "FLAG_SAFE_HOLD",
    "SAFE_COMMAND_V",
    "Applied",
    "StopCategory",
    "ValveSide",
]

SAFE_COMMAND_V = 0.0
"""The safe command, V: spool at null (0 V for a D633). Not a parameter."""


class StopCategory(enum.IntEnum):
    """How a safe stop stops (IEC 60204-1): category 0 removes the power at once (the
    valve at null, the hydraulics off); category 2 keeps it and holds the rod."""

    OFF = 0
    HOLD = 2


_FLAGS_MASK = 0xFFFFFFFF  # CylinderState.flags is a uint32

COUNTER_KEYS = (
    "invalid_commands",
    "future_commands",
    "old_commands",
    "foreign_commands",
    "ignored_commands",
    "malformed_commands",
    "timeout_steps",
    "safe_command_steps",
    "hold_steps",
    "fresh_command_steps",
    "stale_command_steps",
    "steps",
)


class Applied(NamedTuple):
    """What the valve applies for one step (docs/safety.md)."""

    voltage_v: float
    """What the valve gets for the next step, V."""
    flags: int
    """``FLAG_*`` bits for the next published sample."""
    fresh: bool
    """The command applied was computed from the latest published sample (seq == k)."""


class ValveSide:
    """The valve side's command state machine (docs/safety.md).

    Args:
        rated_voltage_v: rated input of the valve, V (a held voltage beyond +-this is
            invalid).
        command_timeout_s: longest time a command is applied after its receipt, s.
        seq_window: how many samples a command may lag behind the last published
            sample and still be held.
        hold_gain_v_m: gain of the category 2 stop's position hold, V/m (0: every safe
            stop is category 0).
        hold_max_v: largest command of the hold, V.

    Raises:
        ParameterError: a constructor argument is out of range.

    Attributes:
        counters: event counts, keys in :data:`COUNTER_KEYS` (``malformed_commands``
            counts commands whose seq is not an integer or whose receipt time is not
            finite; they are refused like the others).
    """

    def __init__(
        self,
        rated_voltage_v: float,
        command_timeout_s: float,
        seq_window: int,
        hold_gain_v_m: float = 0.0,
        hold_max_v: float = 0.0,
    ) -> None:
        if not (math.isfinite(rated_voltage_v) and rated_voltage_v > 0):
            raise ParameterError("rated_voltage_v", rated_voltage_v, "must be finite and > 0")
        if not (math.isfinite(command_timeout_s) and command_timeout_s > 0):
            raise ParameterError("command_timeout_s", command_timeout_s, "must be finite and > 0")
        if isinstance(seq_window, bool) or not isinstance(seq_window, int) or seq_window < 0:
            raise ParameterError("seq_window", seq_window, "must be an integer >= 0")
        if not (math.isfinite(hold_gain_v_m) and hold_gain_v_m >= 0):
            raise ParameterError("safe_stop.hold_gain_v_m", hold_gain_v_m, "must be >= 0")
        if not (math.isfinite(hold_max_v) and 0 <= hold_max_v <= rated_voltage_v):
            raise ParameterError(
                "safe_stop.hold_max_v", hold_max_v, f"must be in [0, {rated_voltage_v:g}] V"
            )
        self.hold_gain_v_m = float(hold_gain_v_m)
        self.hold_max_v = float(hold_max_v)
        self._x = math.nan  # the last published position, NaN when not trusted
        self._hold_x = math.nan  # where the current category 2 stop holds the rod
        self.rated_voltage_v = float(rated_voltage_v)
        self.command_timeout_s = float(command_timeout_s)
        self.seq_window = seq_window
        self.counters: dict[str, int] = dict.fromkeys(COUNTER_KEYS, 0)
        self._k: int | None = None  # seq of the last published sample
        self._held_v = math.nan
        self._held_seq: int | None = None
        self._held_t = math.nan
        self._held_invalid_counted = False
        self._refused_pending = False

    def published(self, seq: int, position_m: float = math.nan) -> None:
        """Record that the valve side published sample ``seq`` (commands refer to it),
        with its position when that is trusted (NaN: not trusted; the safe stop is then
        category 0).

        A seq that steps back (a restarted valve side) drops a held command that refers
        to a sample after it, so that command cannot shadow the new stream. A seq that
        is not an integer is ignored.
        """
        s = _as_int(seq)
        if s is None:
            return
        x = _as_float(position_m)
        self._x = x if math.isfinite(x) else math.nan
        self._k = s
        if self._held_seq is not None and self._held_seq > s:
            self._drop_held()

    def offer(
        self, voltage_v: float, state_seq: int, now_s: float, authorised: bool = True
    ) -> bool:
        """Offer a command received at monotonic time ``now_s``, s (docs/safety.md rules).

        Returns:
            True when it is now the command held.
        """
        if not authorised:
            return self._refuse("foreign_commands")
        s = _as_int(state_seq)
        t = _as_float(now_s)
        if s is None or not math.isfinite(t):
            return self._refuse("malformed_commands")
        if self._k is None or s > self._k:
            return self._refuse("future_commands")
        if s < self._k - self.seq_window:
            return self._refuse("old_commands")
        if self._held_seq is not None and s < self._held_seq:
            self.counters["ignored_commands"] += 1
            return False
        self._held_v = _as_float(voltage_v)
        self._held_seq = s
        self._held_t = t
        self._held_invalid_counted = False
        return True

    def pause(self, seconds: float, now_s: float) -> None:
        """The valve side did not run for ``seconds`` until monotonic time ``now_s`` (a
        stall of a simulated valve side, whose world paused with it): the command held
        does not age over the pause. Its receipt time moves on by ``seconds``, never
        past ``now_s`` (a command that came during the stall is as new as the stall's
        end). A non-finite or negative argument changes nothing."""
        d = _as_float(seconds)
        t = _as_float(now_s)
        if not (math.isfinite(d) and d > 0 and math.isfinite(t)):
            return
        if self._held_seq is not None:
            self._held_t = min(self._held_t + d, max(self._held_t, t))

    def held_seq(self) -> int | None:
        """The state seq of the command held, None when there is none."""
        return self._held_seq

    def step(self, now_s: float) -> Applied:
        """What the valve applies for the step from sample k to k + 1 (docs/safety.md).

        A held command older than the timeout at ``now_s``, s, or one whose receipt time
        lies more than the timeout after ``now_s`` (an inconsistent clock), or a
        non-finite ``now_s``, counts as no command (timeout).
        """
        self.counters["steps"] += 1
        age = _as_float(now_s) - self._held_t
        if self._held_seq is None or not abs(age) <= self.command_timeout_s:
            self.counters["timeout_steps"] += 1
            self.counters["stale_command_steps"] += 1
            return self._safe(FLAG_COMMAND_TIMEOUT, fresh=False)
        fresh = self._held_seq == self._k
        v = self._held_v
        if not (math.isfinite(v) and abs(v) <= self.rated_voltage_v):
            if not self._held_invalid_counted:
                self.counters["invalid_commands"] += 1
                self._held_invalid_counted = True
            return self._safe(FLAG_COMMAND_INVALID, fresh=fresh)
        self.counters["fresh_command_steps" if fresh else "stale_command_steps"] += 1
        self._hold_x = math.nan  # a command applied: any stop is over
        return Applied(v, self._take_refused(), fresh)

    def timeout_step(self) -> Applied:
        """Lockstep: the command for k never came in time: the safe command, timeout."""
        self.counters["steps"] += 1
        self.counters["timeout_steps"] += 1
        return self._safe(FLAG_COMMAND_TIMEOUT, fresh=False)

    def safe_step(self, reason_flags: int) -> Applied:
        """The safe command for an external reason (foreign publisher, disarmed...).

        ``reason_flags`` are OR'ed into the flags (masked to 32 bits; a value that is
        not an integer adds nothing).
        """
        self.counters["steps"] += 1
        r = _as_int(reason_flags)
        return self._safe((r or 0) & _FLAGS_MASK, fresh=False)

    def _safe(self, flags: int, *, fresh: bool) -> Applied:
        self.counters["safe_command_steps"] += 1
        flags |= FLAG_SAFE_COMMAND_ACTIVE | self._take_refused()
        v = self.hold_command(self._x)
        if v is None:
            return Applied(SAFE_COMMAND_V, flags, fresh)
        self.counters["hold_steps"] += 1
        return Applied(v, flags | FLAG_SAFE_HOLD, fresh)

    def hold_command(self, position_m: float) -> float | None:
        """The category 2 stop's command at ``position_m`` (its first call of a stop sets
        where the rod is held); None for a category 0 stop (no trusted position, or no
        hold), which also ends the hold: a later one holds where the rod is then."""
        x = _as_float(position_m)
        if self.hold_gain_v_m == 0.0 or not math.isfinite(x):
            self._hold_x = math.nan
            return None
        if math.isnan(self._hold_x):
            self._hold_x = x
        u = self.hold_gain_v_m * (self._hold_x - x)
        return max(-self.hold_max_v, min(self.hold_max_v, u))

    def end_stop(self) -> None:
        """The stop is over (the valve side applies a command again): the next one holds
        where the rod is then."""
        self._hold_x = math.nan

    def _take_refused(self) -> int:
        pending = self._refused_pending
        self._refused_pending = False
        return FLAG_COMMAND_REFUSED if pending else 0

    def _refuse(self, counter: str) -> bool:
        self.counters[counter] += 1
        self._refused_pending = True
        return False

    def _drop_held(self) -> None:
        self._held_v = math.nan
        self._held_seq = None
        self._held_t = math.nan
        self._held_invalid_counted = False
