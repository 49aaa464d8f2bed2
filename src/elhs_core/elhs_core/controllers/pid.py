"""PID and PID with velocity feed-forward (section IV, C3 and C4; Table 2).

u = Kp e + Ki int e + Kd e' (+ Kv x_d') with e = x_d - x. Section IV writes the
PID on e of eq. 21 (x - x_d); with Table 2's positive gains that is positive
feedback, so the baselines use the conventional reference-minus-measurement
error. e' uses the differentiator's velocity (Remark 3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from elhs_core import schema
from elhs_core.controllers.base import LawInputs, LawOutput
from elhs_core.ppf import PrescribedPerformance
from elhs_core.schema import param

__all__ = ["PidGains", "PidLaw", "PidffGains"]


@dataclass(frozen=True)
class PidGains:
    """Gains in SI: Kp in V/m, Ki in V/(m s), Kd in V s/m, Kv in V s/m."""

    SECTION: ClassVar[str] = "controller.pid"

    kp: float = param(50.0, "proportional gain", "V/m", gt=0, runtime=True)
    ki: float = param(10.0, "integral gain", "V/(m s)", ge=0, runtime=True)
    kd: float = param(0.1, "derivative gain", "V s/m", ge=0, runtime=True)
    kv: float = param(0.0, "velocity feed-forward of the reference", "V s/m", ge=0, runtime=True)

    def __post_init__(self) -> None:
        schema.validate(self)


@dataclass(frozen=True)
class PidffGains(PidGains):
    """Table 2's PIDFF: the PID gains plus Kv = 60 V s/m."""

    SECTION: ClassVar[str] = "controller.pidff"

    kv: float = param(60.0, "velocity feed-forward of the reference", "V s/m", ge=0, runtime=True)


class PidLaw:
    """C3 (kv = 0) and C4 (kv > 0) of section IV."""

    def __init__(self, gains: PidGains | PidffGains, dt_s: float) -> None:
        self.gains = gains
        self.dt_s = dt_s
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0

    def step(self, x: LawInputs, ppf: PrescribedPerformance) -> LawOutput:
        g = self.gains
        e = x.r - x.position_m
        e_dot = x.r_dot - x.velocity_m_s
        self.integral += e * self.dt_s
        return LawOutput(g.kp * e + g.ki * self.integral + g.kd * e_dot + g.kv * x.r_dot)

    def applied(self, command_v: float) -> None:
        pass
