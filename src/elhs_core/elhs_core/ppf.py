"""Prescribed performance function and error transform (Definition 1, eq. 22-25).

rho(t) = (rho0 - rho_inf) e^{-c t} + rho_inf; section IV uses
rho(t) = (4 pi e^{-2t} + 1.5) mm, i.e. rho0 = 4 pi + 1.5 mm, rho_inf = 1.5 mm, c = 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

from elhs_core import schema
from elhs_core.errors import ParameterError
from elhs_core.schema import param

__all__ = ["PpfParams", "PrescribedPerformance", "Transformed"]


@dataclass(frozen=True)
class PpfParams:
    """PPF of section IV (all lengths in metres)."""

    SECTION: ClassVar[str] = "ppf"

    rho0_m: float = param(
        (4.0 * math.pi + 1.5) * 1e-3, "funnel width rho(0) (eq. 22)", "m", gt=0, runtime=True
    )
    rho_inf_m: float = param(1.5e-3, "final funnel width rho_inf (eq. 22)", "m", gt=0, runtime=True)
    rate_1_s: float = param(2.0, "funnel decay rate l (eq. 22)", "1/s", gt=0, runtime=True)
    zeta_u: float = param(1.0, "upper bound factor zeta_u (eq. 23)", gt=0, runtime=True)
    zeta_d: float = param(1.0, "lower bound factor zeta_d (eq. 23)", gt=0, runtime=True)
    boundary_margin: float = param(
        1e-6,
        "guard of eq. 25: xi is kept this far inside its bounds",
        ge=1e-12,
        le=0.1,
        runtime=True,
    )

    def __post_init__(self) -> None:
        schema.validate(self)
        if self.rho0_m <= self.rho_inf_m:
            raise ParameterError(
                "ppf.rho0_m", self.rho0_m, f"must be > ppf.rho_inf_m ({self.rho_inf_m})"
            )


class Transformed(NamedTuple):
    """z1 of eq. 25, its time derivative, dz1/dxi (xi = e / rho, after the guard),
    the guarded xi itself, and whether the guard clipped it."""

    z1: float
    z1_dot: float
    at_boundary: bool
    dz1_dxi: float
    xi: float


class PrescribedPerformance:
    """rho(t) and the transform z1 = G^{-1}(e / rho) of eq. 25, guarded at the boundary."""

    def __init__(self, params: PpfParams) -> None:
        self.params = params
        self.t0 = 0.0
        self.rho0_m = params.rho0_m  # width at t0: params.rho0_m, or a restart's width
        self._at = math.nan  # the last time evaluated, with its rho and rho'
        self._rho = self._rho_dot = math.nan

    def restart(self, t_s: float, rho0_m: float | None = None) -> None:
        """Start the funnel again at ``t_s``: rho(t) = (rho0 - rho_inf) e^{-l (t - t_s)} + rho_inf.

        ``rho0_m`` is the new initial width (default ``params.rho0_m``); a width at
        or below rho_inf is raised to just above it, so the funnel still narrows
        to rho_inf (eq. 22 needs rho0 > rho_inf).
        """
        p = self.params
        width = p.rho0_m if rho0_m is None else rho0_m
        if not width > p.rho_inf_m:  # also catches NaN
            width = p.rho_inf_m * (1.0 + 1e-9)
        self.t0 = t_s
        self.rho0_m = width
        self._at = math.nan

    def _evaluate(self, t_s: float) -> None:
        # one control step asks for rho(t) several times: compute it once
        if t_s != self._at:
            p = self.params
            decay = (self.rho0_m - p.rho_inf_m) * math.exp(-p.rate_1_s * (t_s - self.t0))
            self._rho = decay + p.rho_inf_m
            self._rho_dot = -p.rate_1_s * decay
            self._at = t_s

    def rho(self, t_s: float) -> float:
        self._evaluate(t_s)
        return self._rho

    def rho_dot(self, t_s: float) -> float:
        self._evaluate(t_s)
        return self._rho_dot

    def bounds(self, t_s: float) -> tuple[float, float]:
        """(upper, lower) error bounds of eq. 22: (zeta_u rho, -zeta_d rho)."""
        r = self.rho(t_s)
        return self.params.zeta_u * r, -self.params.zeta_d * r

    def transform(self, t_s: float, error_m: float, error_rate_m_s: float) -> Transformed:
        """z1 = 1/2 ln(zeta_d + e/rho) - 1/2 ln(zeta_u - e/rho) (eq. 25) and dz1/dt.

        e / rho is clipped to ``boundary_margin`` inside (-zeta_d, zeta_u), so z1
        stays finite; a clip is reported as ``at_boundary``.
        """
        p = self.params
        self._evaluate(t_s)
        rho = self._rho
        rho_dot = self._rho_dot
        xi = error_m / rho
        lo = -p.zeta_d + p.boundary_margin
        hi = p.zeta_u - p.boundary_margin
        hit = False
        if xi < lo or xi > hi or xi != xi:
            xi = lo if xi < lo or xi != xi else hi
            hit = True
            error_m = xi * rho  # z1' then stays finite too
        a = p.zeta_d + xi
        b = p.zeta_u - xi
        z1 = 0.5 * (math.log(a) - math.log(b))
        xi_dot = (error_rate_m_s * rho - error_m * rho_dot) / (rho * rho)
        jac = 0.5 * (1.0 / a + 1.0 / b)
        return Transformed(z1, xi_dot * jac, hit, jac, xi)
