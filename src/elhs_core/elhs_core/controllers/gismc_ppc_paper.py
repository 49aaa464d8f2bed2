"""GISMC-PPC exactly as printed (eq. 21-29), the ``gismc_ppc_paper`` controller.

e = x - x_d (eq. 21), z1 = G^{-1}(e / rho) (eq. 25),
s = eps3_hat + 2 kappa0 z1 + kappa0^2 int z1 - p(t) (eq. 26),
p(t) = p(0) e^{-kappa10 t} with p(0) making s(0) = 0,
u = (1/g)(-h - 2 kappa0 z1' - kappa0^2 z1 + p' - eps_d_hat - kappa2 s - kappa1 sign(s)) (eq. 29).

Gaps filled (docs/paper-deviations.md): kappa10 is not given in Table 2
(default 5 1/s); z1' needs e' = x' - x_d', taken from the EDO's velocity
estimate; h(eps2, eps3) is evaluated with the differentiator's velocity and
acceleration, like the EDO; g(u)'s sign(u) is the sign of the numerator
(g > 0, so it is the sign of u). Nothing else is changed: this law is reported
as it behaves (see the comparison).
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

__all__ = ["GismcPaperGains", "GismcPaperLaw"]


@dataclass(frozen=True)
class GismcPaperGains:
    """Table 2: kappa0 = 5, kappa1 = 35, kappa2 = 15 (L1 and alpha1 are observer.*)."""

    SECTION: ClassVar[str] = "controller.gismc_ppc_paper"

    kappa0: float = param(5.0, "surface gain kappa0 of eq. 26", "1/s", gt=0, runtime=True)
    kappa1: float = param(35.0, "reaching gain kappa1 of eq. 28", gt=0, runtime=True)
    kappa2: float = param(15.0, "reaching gain kappa2 of eq. 28", "1/s", gt=0, runtime=True)
    kappa10: float = param(5.0, "decay rate of p(t) of eq. 27", "1/s", gt=0, runtime=True)

    def __post_init__(self) -> None:
        schema.validate(self)


class GismcPaperLaw:
    def __init__(self, model: ModelParams, gains: GismcPaperGains, dt_s: float) -> None:
        self.model = model
        self.gains = gains
        self.dt_s = dt_s
        self.reset()

    def reset(self) -> None:
        self.z1_integral = 0.0
        self.p0: float | None = None
        self.t0 = 0.0

    def step(self, x: LawInputs, ppf: PrescribedPerformance) -> LawOutput:
        g = self.gains
        k0 = g.kappa0
        e = x.position_m - x.r
        e_dot = x.edo.velocity_m_s - x.r_dot
        tr = ppf.transform(x.t_s, e, e_dot)
        surface = x.edo.acceleration_m_s2 + 2.0 * k0 * tr.z1 + k0 * k0 * self.z1_integral
        if self.p0 is None:
            self.p0 = surface  # eq. 26: p(0) makes s(0) = 0
            self.t0 = x.t_s
        decay = math.exp(-g.kappa10 * (x.t_s - self.t0))
        p = self.p0 * decay
        p_dot = -g.kappa10 * p
        s = surface - p
        h = nominal_h(self.model, x.velocity_m_s, x.acceleration_m_s2, x.load_pressure_pa)
        sign_s = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        num = (
            -h
            - 2.0 * k0 * tr.z1_dot
            - k0 * k0 * tr.z1
            + p_dot
            - x.edo.disturbance_m_s3
            - g.kappa2 * s
            - g.kappa1 * sign_s
        )
        u = num / nominal_g(self.model, num, x.load_pressure_pa)
        self.z1_integral += tr.z1 * self.dt_s
        return LawOutput(u, tr.z1, s, tr.at_boundary)

    def applied(self, command_v: float) -> None:
        pass
