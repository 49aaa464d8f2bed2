"""Differentiator (eq. 35-36) and EDO (eq. 8-16) run together on each sample.

This is what the EDO node runs: measured position and load pressure plus the
previous command in, velocity/acceleration from the differentiator and the
EDO's estimates out. A non-finite measurement (or one the caller found invalid,
:meth:`Estimator.invalid`) is not fed to either; the estimates are held and reported
invalid, and the next valid sample starts both afresh from the measurement.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from elhs_core.differentiator import LevantDifferentiator, LevantParams
from elhs_core.model import ModelParams
from elhs_core.observer import EdoState, EnhancedDisturbanceObserver, ObserverParams

__all__ = ["Estimate", "Estimator"]


class Estimate(NamedTuple):
    """Differentiator outputs, EDO estimates, and whether this sample was used."""

    diff_position_m: float
    diff_velocity_m_s: float
    diff_acceleration_m_s2: float
    edo: EdoState
    valid: bool


class Estimator:
    def __init__(
        self,
        model: ModelParams,
        differentiator: LevantParams,
        observer: ObserverParams,
        dt_s: float,
    ) -> None:
        self.differentiator = LevantDifferentiator(differentiator)
        self.edo = EnhancedDisturbanceObserver(model, observer, dt_s)
        self._started = False
        self._last = Estimate(0.0, 0.0, 0.0, self.edo.state(), False)

    def reset(self) -> None:
        self._started = False

    def invalid(self) -> Estimate:
        """A sample that must not be used: the estimates are held and reported invalid,
        and the next valid sample re-initialises the differentiator and the EDO from
        the measurement (so an invalid stretch leaves no garbage behind)."""
        self._started = False
        self._last = self._last._replace(valid=False)
        return self._last

    @property
    def restarting(self) -> bool:
        """The next valid sample re-initialises the estimates (FLAG_RESET)."""
        return not self._started

    def update(self, position_m: float, load_pressure_pa: float, command_v: float) -> Estimate:
        """One sample; ``command_v`` is the command applied since the previous sample."""
        if not (
            math.isfinite(position_m)
            and math.isfinite(load_pressure_pa)
            and math.isfinite(command_v)
        ):
            return self.invalid()
        if not self._started:
            self.differentiator.reset(position_m)
            self.edo.reset(position_m)
            self._started = True
            z = self.differentiator.state
            est = Estimate(z[0], z[1], z[2], self.edo.state(), True)
        else:
            xd, vd, ad = self.differentiator.update(position_m)
            edo = self.edo.update(position_m, command_v, load_pressure_pa, vd, ad)
            est = Estimate(xd, vd, ad, edo, True)
        self._last = est
        return est
