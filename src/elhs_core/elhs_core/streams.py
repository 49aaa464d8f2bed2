"""Sequence windows and the state/estimate join (docs/safety.md).

* :class:`SeqGuard` decides whether a sample's seq continues the stream: accepted,
  old (duplicate or back-step, dropped, not a fault) or a jump beyond the window (a
  fault for that sample). A run of consecutive samples outside the stream makes it
  adopt the new sequence (restarted publisher, real jump), while one bogus message
  (seq + 1e6) is a single jump and cannot lock out the real stream.
* :class:`SampleJoin` pairs state k and estimate k, which arrive on two topics in any
  order, with bounded memory.

No method but the constructors raises, whatever int or float it is given.
"""

from __future__ import annotations

import enum
from typing import Generic, TypeVar

from elhs_core.errors import ParameterError
from elhs_core.flags import as_int as _as_int

__all__ = ["SampleJoin", "SeqGuard", "SeqVerdict"]

S = TypeVar("S")
E = TypeVar("E")


class SeqVerdict(enum.Enum):
    """What :meth:`SeqGuard.check` decided about a sample."""

    ACCEPT = "accept"
    """The sample continues the stream (or starts it, or completes a resync)."""
    OLD = "old"
    """Duplicate or back-step: dropped, not a fault."""
    JUMP = "jump"
    """Beyond the window (or not an integer seq): a fault for that sample."""


class SeqGuard:
    """Sequence window of one stream, with resynchronisation (docs/safety.md).

    Args:
        window: largest forward step ``seq - last`` accepted (>= 1).
        resync_samples: how many consecutive samples outside the stream
            (``seq == previous candidate + 1``) make the guard adopt their sequence
            (>= 1; 1 adopts any jump at once, so use >= 2 against bogus messages).

    Raises:
        ParameterError: an argument is out of range.

    Attributes:
        last: seq of the last accepted sample, None before the first.
        counters: ``accepted``, ``old``, ``jumps``, ``resyncs`` (a resync counts in
            ``accepted`` too; a sample of the run before the one that completes it
            counts as ``old`` or ``jumps``).
        resynced: True right after :meth:`check` adopted a new sequence.
    """

    def __init__(self, window: int, resync_samples: int) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ParameterError("window", window, "must be an integer >= 1")
        if (
            isinstance(resync_samples, bool)
            or not isinstance(resync_samples, int)
            or resync_samples < 1
        ):
            raise ParameterError("resync_samples", resync_samples, "must be an integer >= 1")
        self.window = window
        self.resync_samples = resync_samples
        self.counters: dict[str, int] = {"accepted": 0, "old": 0, "jumps": 0, "resyncs": 0}
        self.last: int | None = None
        self.resynced = False
        self._candidate: int | None = None  # last seq of the run outside the stream
        self._run = 0

    def check(self, seq: int) -> SeqVerdict:
        """Classify sample ``seq`` and update the stream (rules in the class docstring).

        A duplicate of the last accepted seq is OLD and neither starts nor breaks a
        resync run; an accepted sample ends any run. A seq that is not an integer is a
        JUMP and breaks the run.
        """
        self.resynced = False
        s = _as_int(seq)
        if s is None:
            self._candidate = None
            self._run = 0
            self.counters["jumps"] += 1
            return SeqVerdict.JUMP
        if self.last is None or 0 < s - self.last <= self.window:
            return self._accept(s)
        verdict = SeqVerdict.OLD if s <= self.last else SeqVerdict.JUMP
        if s != self.last:
            if self._candidate is not None and s == self._candidate + 1:
                self._run += 1
            else:
                self._run = 1
            self._candidate = s
            if self._run >= self.resync_samples:
                self.counters["resyncs"] += 1
                self.resynced = True
                return self._accept(s)
        self.counters["old" if verdict is SeqVerdict.OLD else "jumps"] += 1
        return verdict

    def reset(self) -> None:
        """Forget the stream (the next sample is a first one); counters are kept."""
        self.last = None
        self.resynced = False
        self._candidate = None
        self._run = 0

    def _accept(self, s: int) -> SeqVerdict:
        self.last = s
        self._candidate = None
        self._run = 0
        self.counters["accepted"] += 1
        return SeqVerdict.ACCEPT


class SampleJoin(Generic[S, E]):
    """The controller's join of state k and estimate k by seq (they arrive on two
    topics in any order), with bounded memory (docs/safety.md).

    A pair is returned, and forgotten, as soon as both halves of a seq are there; the
    caller then calls :meth:`done`. A half whose seq is <= the last done seq, or that
    replaces a pending half of the same seq, or that is evicted because more than
    ``max_pending`` halves are pending (oldest seq first), counts as ``dropped``.

    Args:
        max_pending: most halves (states plus estimates) kept waiting (>= 1).

    Raises:
        ParameterError: ``max_pending`` is out of range.
    """

    def __init__(self, max_pending: int = 100) -> None:
        if isinstance(max_pending, bool) or not isinstance(max_pending, int) or max_pending < 1:
            raise ParameterError("max_pending", max_pending, "must be an integer >= 1")
        self.max_pending = max_pending
        self.counters: dict[str, int] = {"dropped": 0}
        self._states: dict[int, S] = {}
        self._estimates: dict[int, E] = {}
        self._last_done: int | None = None

    @property
    def last_done(self) -> int | None:
        """The last seq passed to :meth:`done` (the largest), None before."""
        return self._last_done

    def pending(self) -> int:
        """How many halves are waiting for their other half."""
        return len(self._states) + len(self._estimates)

    def add_state(self, seq: int, state: S) -> tuple[S, E] | None:
        """Add state ``seq``; return (state, estimate) when the estimate of seq is there."""
        s = self._admit(seq)
        if s is None:
            return None
        if s in self._estimates:
            return state, self._estimates.pop(s)
        if s in self._states:
            self.counters["dropped"] += 1
        self._states[s] = state
        self._bound()
        return None

    def add_estimate(self, seq: int, estimate: E) -> tuple[S, E] | None:
        """Add estimate ``seq``; return (state, estimate) when the state of seq is there."""
        s = self._admit(seq)
        if s is None:
            return None
        if s in self._states:
            return self._states.pop(s), estimate
        if s in self._estimates:
            self.counters["dropped"] += 1
        self._estimates[s] = estimate
        self._bound()
        return None

    def done(self, seq: int) -> None:
        """Sample ``seq`` was used (or answered otherwise): drop it and everything older."""
        s = _as_int(seq)
        if s is None:
            return
        if self._last_done is None or s > self._last_done:
            self._last_done = s
        for halves in (self._states, self._estimates):
            old = [k for k in halves if k <= self._last_done]
            for k in old:
                del halves[k]
            self.counters["dropped"] += len(old)

    def clear(self) -> None:
        """Forget everything pending and the last done seq; counters are kept."""
        self._states.clear()
        self._estimates.clear()
        self._last_done = None

    def _admit(self, seq: int) -> int | None:
        s = _as_int(seq)
        if s is None or (self._last_done is not None and s <= self._last_done):
            self.counters["dropped"] += 1
            return None
        return s

    def _bound(self) -> None:
        excess = self.pending() - self.max_pending
        if excess <= 0:
            return
        keys = sorted({*self._states, *self._estimates})
        for k in keys:
            if excess <= 0:
                break
            for halves in (self._states, self._estimates):
                if excess > 0 and k in halves:
                    del halves[k]
                    excess -= 1
                    self.counters["dropped"] += 1
