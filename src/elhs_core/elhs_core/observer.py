"""Enhanced disturbance observer, EDO (eq. 7-16).

Extended state eps = [x, x', x'', eps_d] (eq. 7) observed from the measured
position with the gains 4 L1, 6 L1^2, 4 L1^3, L1^4 of eq. 8 (all four observer
poles at -L1, since M0 of eq. 12 has the characteristic polynomial (s + 1)^4),
plus the adaptive switching term beta_d sign(sigma_d) of eq. 8 and eq. 14/16.

Choices where the paper leaves a gap (see docs/paper-deviations.md):

* h(eps2, eps3) of eq. 8 needs the true velocity and acceleration. With
  ``h_source = "differentiator"`` (default) they come from the Levant
  differentiator, as Remark 3 does on the bench; with ``"observer"`` the EDO's
  own estimates are used (this closes the stiff 274 Hz loop inside the observer
  and needs ``substeps``).
* sigma_d = eta^T Z0 K0 (eq. 14) needs the scaled errors eta2..eta_d, which are
  not measurable. Only eta1 = x - x_hat is; eq. 16 uses only |eta1| for the
  gain, and we use sign(sigma_d) := sign(eta1), the same output-injection
  direction as the other gains of eq. 8.
* Discretisation: explicit Euler over ``substeps`` per control period, with the
  command held over the period (the one applied since the last sample) and
  h(eps2, eps3) taken as the mean of its values at both ends of the period.
  h is about omega_h^2 times the velocity, so an end value alone puts
  omega_h^2 a dt / 2 of false disturbance into eps_d: on eq. 3 with a constant
  Delta = 50 m/s^3 and a 0.5 Hz command, the end value left a +-28 m/s^3
  error, the mean +-0.15 m/s^3 (tests/core/test_observer_math.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np
import numpy.typing as npt

from elhs_core import checks, schema
from elhs_core.model import ModelParams, nominal_g, nominal_h
from elhs_core.schema import param

__all__ = [
    "H_SOURCES",
    "EdoState",
    "EnhancedDisturbanceObserver",
    "ObserverParams",
    "edo_error_matrices",
    "paper_z0",
]

H_SOURCES = ("differentiator", "observer")


@dataclass(frozen=True)
class ObserverParams:
    """EDO gains (Table 2: L1 = 40, alpha1 = 0.1) and discretisation."""

    SECTION: ClassVar[str] = "observer"

    l1: float = param(40.0, "EDO bandwidth L1 (eq. 8, Table 2)", "1/s", gt=0)
    alpha1: float = param(0.1, "adaptation rate alpha1 of eq. 16 (Table 2)", ge=0)
    h_source: str = param(
        "differentiator",
        "velocity in h(x) of eq. 3: the Levant differentiator's or the EDO's own",
        choices=H_SOURCES,
    )
    substeps: int = param(1, "Euler sub-steps of the EDO per control period", ge=1)

    def __post_init__(self) -> None:
        schema.validate(self)


class EdoState(NamedTuple):
    """EDO output: estimates of eq. 7's state and the adaptive gain of eq. 16."""

    position_m: float
    velocity_m_s: float
    acceleration_m_s2: float
    disturbance_m_s3: float
    adaptive_gain_m_s4: float


def edo_error_matrices() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """M0 and K0 of eq. 11-12 (scaled error dynamics eta' = L1 M0 eta + K0 delta)."""
    m0 = np.array(
        [[-4.0, 1.0, 0.0, 0.0], [-6.0, 0.0, 1.0, 0.0], [-4.0, 0.0, 0.0, 1.0], [-1.0, 0.0, 0.0, 0.0]]
    )
    k0 = np.array([[0.0], [0.0], [0.0], [1.0]])
    return m0, k0


def paper_z0() -> npt.NDArray[np.float64]:
    """Z0 as printed in eq. 13.

    The text says M0^T Z0 + Z0 M0 = -2Q with Q = I; the printed matrix in fact
    solves M0^T Z0 + Z0 M0 = -I (tests check this).
    """
    return (
        np.array(
            [
                [17.0, -4.0, -11.0, 4.0],
                [-4.0, 11.0, -4.0, -17.0],
                [-11.0, -4.0, 17.0, -4.0],
                [4.0, -17.0, -4.0, 91.0],
            ]
        )
        / 8.0
    )


class EnhancedDisturbanceObserver:
    """Discrete-time EDO of eq. 8 with the adaptive gain of eq. 16."""

    def __init__(self, model: ModelParams, params: ObserverParams, dt_s: float = 0.001) -> None:
        checks.positive("loop.period_s", dt_s)
        self.model = model
        self.params = params
        self.dt_s = dt_s
        l1 = params.l1
        self._gains = (4.0 * l1, 6.0 * l1 * l1, 4.0 * l1**3, l1**4, 0.5 * params.alpha1 / l1, l1)
        self._use_diff = params.h_source == "differentiator"
        self.reset(0.0)

    def reset(self, position_m: float) -> None:
        """Start at rest at ``position_m`` with zero disturbance estimate."""
        self.x1 = position_m
        self.x2 = 0.0
        self.x3 = 0.0
        self.xd = 0.0
        self.beta = 0.0
        self._abs_eta1_integral = 0.0
        self._h_prev: float | None = None

    def state(self) -> EdoState:
        return EdoState(self.x1, self.x2, self.x3, self.xd, self.beta)

    def update(
        self,
        position_m: float,
        command_v: float,
        load_pressure_pa: float,
        velocity_m_s: float,
        acceleration_m_s2: float,
    ) -> EdoState:
        """One control period of eq. 8 with the command applied over it (eq. 8, 16).

        ``velocity_m_s`` and ``acceleration_m_s2`` feed h(eps2, eps3) when
        ``h_source`` is ``"differentiator"``; they are ignored otherwise.
        """
        p = self.params
        k1, k2, k3, k4, scale, l1 = self._gains
        model = self.model
        g_u = nominal_g(model, command_v, load_pressure_pa) * command_v
        use_diff = self._use_diff
        h_now = nominal_h(model, velocity_m_s, acceleration_m_s2, load_pressure_pa)
        # h over the period [t_k-1, t_k]: the mean of its end values (trapezoid);
        # h is ~omega_h^2 times the velocity, so an end value alone is off by
        # omega_h^2 a dt / 2, tens of m/s^3 of false disturbance at 1 kHz.
        h_fixed = h_now if self._h_prev is None else 0.5 * (h_now + self._h_prev)
        self._h_prev = h_now
        n = p.substeps
        dt = self.dt_s / n
        x1, x2, x3, xd = self.x1, self.x2, self.x3, self.xd
        integral = self._abs_eta1_integral
        beta = self.beta
        for _ in range(n):
            e1 = position_m - x1
            # eq. 16: beta_d = (alpha1 / 2 L1) [ (3 / L1) |eta1| + 5 int |eta1| ]
            integral += dt * abs(e1)
            beta = scale * (3.0 / l1 * abs(e1) + 5.0 * integral)
            h = h_fixed if use_diff else nominal_h(model, x2, x3, load_pressure_pa)
            sign_sigma = 1.0 if e1 > 0.0 else (-1.0 if e1 < 0.0 else 0.0)
            d1 = x2 + k1 * e1
            d2 = x3 + k2 * e1
            d3 = h + g_u + xd + k3 * e1
            dd = k4 * e1 + beta * sign_sigma
            x1 += dt * d1
            x2 += dt * d2
            x3 += dt * d3
            xd += dt * dd
        if not (
            math.isfinite(x1) and math.isfinite(x2) and math.isfinite(x3) and math.isfinite(xd)
        ):
            # a poisoned estimate is worse than a restart; the caller sees the reset
            self.reset(position_m if math.isfinite(position_m) else self.x1)
            return self.state()
        self.x1, self.x2, self.x3, self.xd = x1, x2, x3, xd
        self.beta = beta
        self._abs_eta1_integral = integral
        return EdoState(x1, x2, x3, xd, beta)
