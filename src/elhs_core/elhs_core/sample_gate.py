"""Whether a consumer (the EDO, the controller) may use a received sample.

One rule for every consumer of ``state`` (docs/safety.md), in this order:

1. its ``seq`` against the stream (:class:`elhs_core.streams.SeqGuard`): a
   duplicate or back-step is dropped; a jump beyond the window is dropped and
   counted as a fault for that sample; the stream resynchronises by itself;
2. its source: a sample received while a foreign publisher is on the topic is not
   used (the consumer answers it with the safe command);
3. its content: a FLAG_*_INVALID / FLAG_SENSOR_FAULT bit set by the valve side, or an
   implausible value (:class:`elhs_core.plausibility.StateChecker`: range and rate)
   makes it invalid: safe command at once.
"""

from __future__ import annotations

import enum
import math

from elhs_core.flags import (
    FLAG_P1_INVALID,
    FLAG_P2_INVALID,
    FLAG_POSITION_INVALID,
    FLAG_SENSOR_FAULT,
)
from elhs_core.params import LimitsParams, SuiteParams
from elhs_core.plausibility import StateChecker
from elhs_core.streams import SeqGuard, SeqVerdict

__all__ = ["INVALID_FLAGS", "Admission", "SampleGate"]

INVALID_FLAGS = FLAG_POSITION_INVALID | FLAG_P1_INVALID | FLAG_P2_INVALID | FLAG_SENSOR_FAULT
"""State flags that make a sample unusable (supply pressure is not used by the loop)."""


class Admission(enum.Enum):
    USE = "use"  # plausible, in sequence, from the named source
    DROP = "drop"  # old, duplicate or a jump: not a sample of this stream
    UNSAFE = "unsafe"  # of this stream but not usable: answer with the safe command


class SampleGate:
    """Sequence window, source and plausibility of one consumer's ``state`` stream."""

    def __init__(
        self,
        limits: LimitsParams,
        dt_s: float,
        seq_window: int,
        resync_samples: int,
        supply_pa: float = math.inf,
    ) -> None:
        self.seq = SeqGuard(seq_window, resync_samples)
        self.checker = StateChecker(limits, dt_s, supply_pa)
        self.counters: dict[str, int] = {
            "old_states": 0,
            "seq_jumps": 0,
            "untrusted_states": 0,
            "invalid_states": 0,
        }
        self.last_flags = 0  # the invalid bits of the last UNSAFE sample

    @classmethod
    def for_params(cls, params: SuiteParams, seq_window: int, resync_samples: int) -> SampleGate:
        """The gate of a run with ``params``: its limits, period and model supply."""
        return cls(
            params.limits,
            params.loop.period_s,
            seq_window,
            resync_samples,
            params.model.supply_pressure_pa,
        )

    def admit(
        self,
        seq: int,
        position_m: float,
        p1_pa: float,
        p2_pa: float,
        supply_pa: float,
        flags: int,
        trusted: bool = True,
    ) -> Admission:
        verdict = self.seq.check(seq)
        if verdict is SeqVerdict.OLD:
            self.counters["old_states"] += 1
            return Admission.DROP
        if verdict is SeqVerdict.JUMP:
            self.counters["seq_jumps"] += 1
            return Admission.DROP
        if not trusted:
            self.counters["untrusted_states"] += 1
            return Admission.UNSAFE
        bad = (flags & INVALID_FLAGS) | self.checker.check(seq, position_m, p1_pa, p2_pa, supply_pa)
        if bad & INVALID_FLAGS:
            self.counters["invalid_states"] += 1
            self.last_flags = bad
            return Admission.UNSAFE
        return Admission.USE
