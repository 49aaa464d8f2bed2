"""Is a measurement plausible before it is used (issue 7, section 3).

:class:`StateChecker` returns the invalid-field bits of one sample of the cylinder
state: a non-finite value, a value outside its range
(:class:`elhs_core.params.LimitsParams`) or a position step faster than the largest
physical rod speed allows. A flagged sample gives the safe command, as a sample the
acquisition flagged does.

No method but the constructor raises, whatever int or float it is given.
"""

from __future__ import annotations

import math
from typing import Protocol

from elhs_core.errors import ParameterError
from elhs_core.flags import (
    FLAG_P1_INVALID,
    FLAG_P2_INVALID,
    FLAG_POSITION_INVALID,
    FLAG_SENSOR_FAULT,
    FLAG_SUPPLY_INVALID,
)
from elhs_core.flags import as_float as _as_float
from elhs_core.flags import as_int as _as_int

__all__ = [
    "FLAG_P1_INVALID",
    "FLAG_P2_INVALID",
    "FLAG_POSITION_INVALID",
    "FLAG_SENSOR_FAULT",
    "FLAG_SUPPLY_INVALID",
    "LimitsLike",
    "StateChecker",
]

# The largest seq difference the rate bound is computed with (keeps it a finite float).
_MAX_SEQ_GAP = 10**15


class LimitsLike(Protocol):
    """The fields of :class:`elhs_core.params.LimitsParams` the checker reads."""

    @property
    def position_min_m(self) -> float: ...
    @property
    def position_max_m(self) -> float: ...
    @property
    def pressure_max_pa(self) -> float: ...
    @property
    def velocity_max_m_s(self) -> float: ...
    @property
    def glitch_tolerance_m(self) -> float: ...


class StateChecker:
    """Plausibility of the cylinder state, sample by sample (issue 7, section 3).

    Args:
        limits: :class:`elhs_core.params.LimitsParams` (or any object with its fields).
        dt_s: sample period, s (> 0).

    Raises:
        ParameterError: ``dt_s`` is not finite and > 0.

    Attributes:
        counters: ``range``, ``rate``, ``non_finite``: each invalid field of a sample
            counts once, in the category that flagged it.
    """

    def __init__(self, limits: LimitsLike, dt_s: float) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ParameterError("dt_s", dt_s, "must be finite and > 0")
        self.limits = limits
        self.dt_s = float(dt_s)
        self.counters: dict[str, int] = {"range": 0, "rate": 0, "non_finite": 0}
        self._ref_seq: int | None = None  # seq of the last plausible position
        self._ref_position_m = math.nan

    def check(
        self,
        seq: int,
        position_m: float,
        p1_pa: float,
        p2_pa: float,
        supply_pa: float = math.nan,
    ) -> int:
        """The invalid-field bits of this sample (0: plausible).

        * position, p1, p2 non-finite: their bit; supply NaN means "not measured" and
          is fine, a supply of +-Inf or outside [0, pressure_max_pa] is invalid;
        * range: position outside [position_min_m, position_max_m], p1/p2 outside
          [0, pressure_max_pa];
        * rate: ``|position - reference| > velocity_max_m_s * dt_s * (seq - ref seq)
          + glitch_tolerance_m``, the reference being the last sample whose position was
          plausible (pressure bits do not matter to it). Only a plausible position
          becomes the reference, so after an invalid stretch the allowed step has grown
          with the samples elapsed and the stream recovers by itself. A seq that does
          not increase (<= ref seq) skips the rate check; a seq that is not an integer
          skips it and does not become the reference.
        """
        lim = self.limits
        p_max = _as_float(lim.pressure_max_pa)
        flags = 0
        flags |= self._field(_as_float(p1_pa), 0.0, p_max, FLAG_P1_INVALID)
        flags |= self._field(_as_float(p2_pa), 0.0, p_max, FLAG_P2_INVALID)
        supply = _as_float(supply_pa)
        if not math.isnan(supply):
            flags |= self._field(supply, 0.0, p_max, FLAG_SUPPLY_INVALID)
        x = _as_float(position_m)
        pos_flag = self._field(
            x, _as_float(lim.position_min_m), _as_float(lim.position_max_m), FLAG_POSITION_INVALID
        )
        s = _as_int(seq)
        if pos_flag == 0 and s is not None:
            if self._ref_seq is not None and s > self._ref_seq:
                gap = min(s - self._ref_seq, _MAX_SEQ_GAP)
                allowed = _as_float(lim.velocity_max_m_s) * self.dt_s * gap + _as_float(
                    lim.glitch_tolerance_m
                )
                if not abs(x - self._ref_position_m) <= allowed:
                    self.counters["rate"] += 1
                    pos_flag = FLAG_POSITION_INVALID
            if pos_flag == 0:
                self._ref_seq = s
                self._ref_position_m = x
        return flags | pos_flag

    def reset(self) -> None:
        """Forget the rate reference (the next plausible sample starts it); counters are kept."""
        self._ref_seq = None
        self._ref_position_m = math.nan

    def _field(self, value: float, low: float, high: float, bit: int) -> int:
        if not math.isfinite(value):
            self.counters["non_finite"] += 1
            return bit
        if not low <= value <= high:
            self.counters["range"] += 1
            return bit
        return 0
