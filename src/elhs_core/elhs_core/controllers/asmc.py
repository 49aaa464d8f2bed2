"""Adaptive sliding mode control, ASMC (section IV, C1, after [6]; Table 2).

s = S_c (X - X_d), S_c = [lambda^2, 2 lambda, 1], X = [x, x', x'']:
u = (S_c B)^{-1} [S_c X_d' - S_c A X - k_s sgn(s)] - Delta_hat, with the
canonical model of eq. 3 (S_c B = g, the third row of A X is h).

Section IV names k1 and k3 in Table 2 without defining them. Our reading:
k1 is the adaptation rate of the input-side disturbance estimate,
Delta_hat' = k1 s (from V = s^2/2 + g Delta~^2 / (2 k1)), and k3 is a linear
reaching term -k3 s added to -k_s sgn(s). X comes from the differentiator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from elhs_core import schema
from elhs_core.controllers.base import LawInputs, LawOutput
from elhs_core.model import ModelParams, nominal_g, nominal_h
from elhs_core.ppf import PrescribedPerformance
from elhs_core.schema import param

__all__ = ["AsmcGains", "AsmcLaw"]


@dataclass(frozen=True)
class AsmcGains:
    """Table 2: k1 = 5, k_s = 45, k3 = 10, lambda = 10 (SI units)."""

    SECTION: ClassVar[str] = "controller.asmc"

    k1: float = param(5.0, "surface weight k1 of the position error", "1/s", ge=0, runtime=True)
    ks: float = param(45.0, "reaching gain k_s", "1/s", gt=0, runtime=True)
    k3: float = param(10.0, "surface weight k3 of the integral", "1/s^2", ge=0, runtime=True)
    lam: float = param(10.0, "adaptation rate lambda", gt=0, runtime=True)

    def __post_init__(self) -> None:
        schema.validate(self)


class AsmcLaw:
    def __init__(self, model: ModelParams, gains: AsmcGains, dt_s: float) -> None:
        self.model = model
        self.gains = gains
        self.dt_s = dt_s
        self.reset()

    def reset(self) -> None:
        self.delta_hat = 0.0

    def step(self, x: LawInputs, ppf: PrescribedPerformance) -> LawOutput:
        g = self.gains
        lam = g.lam
        e0 = x.position_m - x.r
        e1 = x.velocity_m_s - x.r_dot
        e2 = x.acceleration_m_s2 - x.r_ddot
        s = lam * lam * e0 + 2.0 * lam * e1 + e2
        h = nominal_h(self.model, x.velocity_m_s, x.acceleration_m_s2, x.load_pressure_pa)
        num = x.r_dddot - lam * lam * e1 - 2.0 * lam * e2 - h - g.ks * math.copysign(1.0, s)
        num -= g.k3 * s
        u = num / nominal_g(self.model, num, x.load_pressure_pa) - self.delta_hat
        self.delta_hat += self.dt_s * g.k1 * s
        return LawOutput(u, sliding_variable=s)

    def applied(self, command_v: float) -> None:
        pass
