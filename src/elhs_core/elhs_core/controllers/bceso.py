"""Backstepping control with an extended state observer, BCESO (section IV, C2, after [39]).

e1 = x - x_d, alpha1 = x_d' - k1 e1, e2 = x2 - alpha1, alpha2 = alpha1' - e1 - k2 e2,
e3 = x3 - alpha2, and the printed law u = (1/g)(-h - Delta_hat + alpha2' - k3 e3).
x2, x3 and Delta_hat are the extended state observer's estimates; the suite's
EDO with observer.l1 = L (Table 2: L = 40) serves as that observer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from elhs_core import schema
from elhs_core.controllers.base import LawInputs, LawOutput
from elhs_core.model import ModelParams, nominal_g, nominal_h
from elhs_core.ppf import PrescribedPerformance
from elhs_core.schema import param

__all__ = ["BcesoGains", "BcesoLaw"]


@dataclass(frozen=True)
class BcesoGains:
    """Table 2: k1 = 25, k2 = 15, k3 = 10 (1/s); L = 40 is observer.l1."""

    SECTION: ClassVar[str] = "controller.bceso"

    k1: float = param(25.0, "backstepping gain k1", "1/s", gt=0, runtime=True)
    k2: float = param(15.0, "backstepping gain k2", "1/s", gt=0, runtime=True)
    k3: float = param(10.0, "backstepping gain k3", "1/s", gt=0, runtime=True)

    def __post_init__(self) -> None:
        schema.validate(self)


class BcesoLaw:
    def __init__(self, model: ModelParams, gains: BcesoGains) -> None:
        self.model = model
        self.gains = gains

    def reset(self) -> None:
        pass

    def step(self, x: LawInputs, ppf: PrescribedPerformance) -> LawOutput:
        g = self.gains
        v = x.edo.velocity_m_s
        a = x.edo.acceleration_m_s2
        e1 = x.position_m - x.r
        e1_dot = v - x.r_dot
        alpha1 = x.r_dot - g.k1 * e1
        alpha1_dot = x.r_ddot - g.k1 * e1_dot
        alpha1_ddot = x.r_dddot - g.k1 * (a - x.r_ddot)
        e2 = v - alpha1
        e2_dot = a - alpha1_dot
        alpha2 = alpha1_dot - e1 - g.k2 * e2
        alpha2_dot = alpha1_ddot - e1_dot - g.k2 * e2_dot
        e3 = a - alpha2
        h = nominal_h(self.model, v, a, x.load_pressure_pa)
        num = -h - x.edo.disturbance_m_s3 + alpha2_dot - g.k3 * e3
        return LawOutput(num / nominal_g(self.model, num, x.load_pressure_pa))

    def applied(self, command_v: float) -> None:
        pass
