"""Is a measurement plausible before it is used (docs/safety.md).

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
# The speed the acceleration bound predicts with comes from two plausible positions at
# most this many samples apart (else there is no speed to predict with: rate bound only).
_SPEED_MAX_GAP = 5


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
    @property
    def acceleration_max_m_s2(self) -> float: ...
    @property
    def supply_margin_pa(self) -> float: ...
    @property
    def pressure_rate_max_pa_s(self) -> float: ...


class StateChecker:
    """Plausibility of the cylinder state, sample by sample (docs/safety.md).

    Args:
        limits: :class:`elhs_core.params.LimitsParams` (or any object with its fields).
        dt_s: sample period, s (> 0).
        supply_pa: the supply pressure of the model, Pa (inf: no bound but the range's).

    Raises:
        ParameterError: ``dt_s`` is not finite and > 0.

    Attributes:
        counters: ``range``, ``rate``, ``non_finite``: each invalid field of a sample
            counts once, in the category that flagged it.
    """

    def __init__(self, limits: LimitsLike, dt_s: float, supply_pa: float = math.inf) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ParameterError("dt_s", dt_s, "must be finite and > 0")
        self.limits = limits
        self.dt_s = float(dt_s)
        # the highest plausible pressure: the range's, or the supply plus its margin
        self.pressure_high_pa = min(
            _as_float(limits.pressure_max_pa),
            _as_float(supply_pa) + _as_float(limits.supply_margin_pa),
        )
        self.counters: dict[str, int] = {"range": 0, "rate": 0, "non_finite": 0}
        self._ref_seq: int | None = None  # seq of the last plausible position
        self._ref_position_m = math.nan
        self._prev_seq: int | None = None  # the plausible position before it
        self._prev_position_m = math.nan
        self._p_ref: dict[int, tuple[int, float]] = {}  # bit -> (seq, last plausible Pa)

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
        * range: a pressure above ``supply_pa`` (the constructor's, the model's supply)
          plus ``supply_margin_pa`` too (:attr:`pressure_high_pa`);
        * rate: ``|position - reference| > velocity_max_m_s * dt_s * (seq - ref seq)
          + glitch_tolerance_m``, the reference being the last sample whose position was
          plausible (pressure bits do not matter to it). Only a plausible position
          becomes the reference, so after an invalid stretch the allowed step has grown
          with the samples elapsed and the stream recovers by itself. A seq that does
          not increase (<= ref seq) skips the rate check; a seq that is not an integer
          skips it and does not become the reference;
        * acceleration (counted as rate): when the two last plausible positions are at
          most 5 samples apart, their speed bounds this one: it must lie between the
          reference (the rod stopped dead: an end stop decelerates it without bound)
          and ``reference + speed * T`` (carried on), widened by
          ``acceleration_max_m_s2 * T**2 / 2 + glitch_tolerance_m`` on each side, T the
          time since the reference (a rod at rest cannot be 3 mm away 1 ms later);
        * pressure rate (counted as rate): ``|p - last plausible p| >
          pressure_rate_max_pa_s * dt_s * (seq - its seq)``, for P1 and P2.
        """
        lim = self.limits
        p_max = self.pressure_high_pa
        s = _as_int(seq)
        flags = 0
        flags |= self._pressure(s, _as_float(p1_pa), p_max, FLAG_P1_INVALID)
        flags |= self._pressure(s, _as_float(p2_pa), p_max, FLAG_P2_INVALID)
        supply = _as_float(supply_pa)
        if not math.isnan(supply):
            flags |= self._field(supply, 0.0, p_max, FLAG_SUPPLY_INVALID)
        x = _as_float(position_m)
        pos_flag = self._field(
            x, _as_float(lim.position_min_m), _as_float(lim.position_max_m), FLAG_POSITION_INVALID
        )
        if pos_flag == 0 and s is not None:
            if self._ref_seq is not None and s > self._ref_seq and not self._position_ok(s, x):
                self.counters["rate"] += 1
                pos_flag = FLAG_POSITION_INVALID
            if pos_flag == 0:
                if self._ref_seq is not None and s > self._ref_seq:
                    self._prev_seq, self._prev_position_m = self._ref_seq, self._ref_position_m
                else:  # the first reference, or a restarted stream: no speed yet
                    self._prev_seq, self._prev_position_m = None, math.nan
                self._ref_seq = s
                self._ref_position_m = x
        return flags | pos_flag

    def _position_ok(self, s: int, x: float) -> bool:
        """Rate and acceleration bounds from the reference (``s`` > its seq)."""
        lim = self.limits
        ref_seq = self._ref_seq
        assert ref_seq is not None
        gap = min(s - ref_seq, _MAX_SEQ_GAP)
        tol = _as_float(lim.glitch_tolerance_m)
        v_max = _as_float(lim.velocity_max_m_s)
        if not abs(x - self._ref_position_m) <= v_max * self.dt_s * gap + tol:
            return False
        prev = self._prev_seq
        if prev is None or not 0 < ref_seq - prev <= _SPEED_MAX_GAP:
            return True
        speed = (self._ref_position_m - self._prev_position_m) / (self.dt_s * (ref_seq - prev))
        speed = max(-v_max, min(v_max, speed))
        t = self.dt_s * gap
        # between stopped dead (an end stop takes any deceleration) and carried on at
        # the last speed, widened by what the cylinder's own force can add or take
        ends = (self._ref_position_m, self._ref_position_m + speed * t)
        margin = 0.5 * _as_float(lim.acceleration_max_m_s2) * t * t + tol
        return min(ends) - margin <= x <= max(ends) + margin

    def _pressure(self, s: int | None, p: float, high: float, bit: int) -> int:
        flag = self._field(p, 0.0, high, bit)
        if flag or s is None:
            return flag
        ref = self._p_ref.get(bit)
        if ref is not None and s > ref[0]:
            gap = min(s - ref[0], _MAX_SEQ_GAP)
            if not abs(p - ref[1]) <= _as_float(self.limits.pressure_rate_max_pa_s) * (
                self.dt_s * gap
            ):
                self.counters["rate"] += 1
                return bit
        self._p_ref[bit] = (s, p)
        return 0

    def reset(self) -> None:
        """Forget the rate references (the next plausible sample starts them); counters
        are kept."""
        self._ref_seq = self._prev_seq = None
        self._ref_position_m = self._prev_position_m = math.nan
        self._p_ref.clear()

    def _field(self, value: float, low: float, high: float, bit: int) -> int:
        if not math.isfinite(value):
            self.counters["non_finite"] += 1
            return bit
        if not low <= value <= high:
            self.counters["range"] += 1
            return bit
        return 0
