"""GISMC-PPC, the suite's proposed controller (``gismc_ppc``).

It keeps the paper's structure: an extended-state disturbance observer (eq. 8), a
global integral sliding surface with p(t) (eq. 26), the prescribed-performance
transform (eq. 22-25) and a finite-time reaching law (eq. 29). It makes three
documented changes, measured in docs/paper-errata.md:

1. **Velocity-level model.** Below the spool and hydraulic modes (60 Hz, 274 Hz), the
   valve-controlled cylinder is a flow source. Eq. 1 with the compressibility flow
   lumped in: x' = b(P_L, u) u_s + d, with b = k_t sqrt(P_s - sign(u) P_L) / A
   (m/s per V) and u_s the spool output.
   The law therefore never cancels the stiff h(eps2, eps3) of eq. 3 (omega_h^2 x')
   through a 1 ms hold. It needs no acceleration, and no velocity from the
   differentiator.
2. **Surface on z1 alone**, s = z1 + kappa0 int z1 - p(t), p(0) = z1(0) so s(0) = 0
   (global). It is dimensionless; eq. 26 adds eps3_hat (m/s^2) to z1. On s = 0,
   z1' = -kappa0 z1 + p': stable, with no missing damping term.
3. **Sampling-aware discretisation.**
   - The observer (states x, d) carries the valve's second-order model (the data
     sheet's bandwidth and damping), so the 1 ms hold and the spool lag are not
     mistaken for disturbance.
   - Its gains place both discrete poles at exp(-omega_o dt).
   - The feed-forward previews the reference by the valve's lag, tau = 2 zeta / omega_v
     + dt / 2.

4. **Funnel restart.** When e / rho reaches ``restart_threshold`` of its bound (a raw
   step, a load impact, a glitch, a re-arm away from the reference), the funnel
   restarts at the current error (rho(t_r) = |e| / (restart_fill zeta)) and the
   surface is made global again (p(t_r) = z1(t_r)); the step is flagged
   FLAG_PPF_RESTART. Without it the guard of eq. 25 pins xi at the boundary and the
   law locks into a +-3 V bang-bang limit cycle. kappa10 (5 1/s in Table 2 for
   the printed law) is 100 1/s here: p(t) sets how fast the error leaves a
   (re)start, and 5 1/s took 0.3 s to recover from a 2 mm step.

The law, with xi = e / rho, J = dz1/dxi = (1/(zeta_d + xi) + 1/(zeta_u - xi)) / 2 and
sig^a(s) = |s|^a sign(s):

    u = (1/b) [ x_d'(t + tau) - d_hat + e rho'/rho - rho (kappa0 z1 - p') / J
                - rho (kappa2 s + kappa1 sig^a(s)) ]

gives s' = J [ (d - d_hat) / rho - kappa2 s - kappa1 sig^a(s) ]. J >= 1 amplifies the
reaching law near the PPF boundary. The paper's kappa1 sign(s) becomes sig^a(s) with
a = 0.5: it is still finite-time (Lemma 1), and it does not chatter at 1 kHz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from elhs_core import schema
from elhs_core.controllers.base import LawInputs, LawOutput
from elhs_core.errors import ParameterError
from elhs_core.model import ModelParams
from elhs_core.ppf import PrescribedPerformance
from elhs_core.schema import param
from elhs_core.valve import second_order_zoh

__all__ = ["GismcGains", "GismcLaw"]


@dataclass(frozen=True)
class GismcGains:
    """Gains of ``gismc_ppc`` (SI: 1/s) and the valve model it carries."""

    SECTION: ClassVar[str] = "controller.gismc_ppc"

    kappa0: float = param(10.0, "integral weight of the surface", "1/s", gt=0, runtime=True)
    kappa1: float = param(5.0, "finite-time reaching gain", "1/s", ge=0, runtime=True)
    kappa2: float = param(60.0, "linear reaching gain", "1/s", gt=0, runtime=True)
    kappa10: float = param(
        100.0,
        "decay rate of p(t) of the global surface: the recovery rate from a (re)start",
        "1/s",
        gt=0,
        runtime=True,
    )
    reaching_exponent: float = param(
        0.5, "exponent of sig^a(s) in the reaching law (0: sign)", ge=0, le=1, runtime=True
    )
    observer_bandwidth_rad_s: float = param(
        120.0, "bandwidth of the flow-level disturbance observer", "rad/s", gt=0, runtime=True
    )
    valve_bandwidth_hz: float = param(
        60.0, "natural frequency of the valve model the observer carries", "Hz", gt=0, runtime=True
    )
    valve_damping: float = param(0.7, "damping ratio of that valve model", gt=0, runtime=True)
    preview: bool = param(True, "reference preview over the valve's lag", runtime=True)
    observer_valve_model: bool = param(True, "the observer carries the valve model", runtime=True)
    innovation_window_s: float = param(
        1.0, "time constant of the innovation statistics", "s", gt=0, runtime=True
    )
    innovation_correlation_limit: float = param(
        0.4,
        "excess lag-1 correlation of the innovation (over white noise's) that reports "
        "the model off",
        gt=0,
        lt=1,
        runtime=True,
    )
    funnel_restart: bool = param(
        True, "restart the funnel from the current error when the error reaches it", runtime=True
    )
    restart_threshold: float = param(
        0.9, "restart when e / rho reaches this fraction of its bound", gt=0, lt=1, runtime=True
    )
    restart_fill: float = param(
        0.5,
        "the restarted funnel puts the error at this fraction of its bound",
        gt=0,
        lt=1,
        runtime=True,
    )

    def __post_init__(self) -> None:
        schema.validate(self)
        if self.restart_fill >= self.restart_threshold:
            raise ParameterError(
                "controller.gismc_ppc.restart_fill",
                self.restart_fill,
                f"must be < controller.gismc_ppc.restart_threshold ({self.restart_threshold})",
            )


class GismcLaw:
    def __init__(self, model: ModelParams, gains: GismcGains, dt_s: float) -> None:
        self.model = model
        self.gains = gains
        self.dt_s = dt_s
        pole = math.exp(-gains.observer_bandwidth_rad_s * dt_s)
        self._l1 = 1.0 - pole * pole
        self._l2 = (1.0 - pole) ** 2 / dt_s
        w = 2.0 * math.pi * gains.valve_bandwidth_hz
        self._valve = second_order_zoh(w, gains.valve_damping, dt_s)
        self.tau_s = (2.0 * gains.valve_damping / w + 0.5 * dt_s) if gains.preview else 0.0
        self._b0 = model.valve_gain_m3_s_v_sqrt_pa / model.area_m2
        self._ps = model.supply_pressure_pa
        self._arg_min = 0.01 * model.supply_pressure_pa
        self._a_innov = min(1.0, dt_s / gains.innovation_window_s)
        self.innovation_correlation_white = _white_innovation_correlation(self._l1, self._l2, dt_s)
        self.reset()

    def reset(self) -> None:
        self.x_hat: float | None = None
        self.d_hat = 0.0
        self.spool = 0.0  # modelled spool output, V
        self.spool_rate = 0.0
        self._spool_mean = 0.0  # mean spool output over the last period, V
        self.z1_integral = 0.0
        self.p0: float | None = None
        self.t0 = 0.0
        self.innovation_ms = 0.0  # running mean square of the observer's innovation, m^2
        self.innovation_lag1 = 0.0  # running mean of innovation_k * innovation_k-1, m^2
        self._innovation_prev = 0.0
        self._innovation_count = 0

    def b(self, u: float, load_pressure_pa: float) -> float:
        """Flow gain b(P_L, u) = k_t sqrt(P_s - sign(u) P_L) / A, m/s per V."""
        arg = self._ps - (load_pressure_pa if u >= 0.0 else -load_pressure_pa)
        return self._b0 * math.sqrt(arg if arg > self._arg_min else self._arg_min)

    def step(self, x: LawInputs, ppf: PrescribedPerformance) -> LawOutput:
        g = self.gains
        dt = self.dt_s
        y = x.position_m
        pl = x.load_pressure_pa
        # observer: predict over the last period with the modelled spool, correct with y
        if self.x_hat is None:
            self.x_hat = y
        else:
            b_prev = self.b(self._spool_mean, pl)
            x_pred = self.x_hat + dt * (b_prev * self._spool_mean + self.d_hat)
            innovation = y - x_pred
            self.x_hat = x_pred + self._l1 * innovation
            self.d_hat += self._l2 * innovation
            a = self._a_innov
            self.innovation_ms += a * (innovation * innovation - self.innovation_ms)
            self.innovation_lag1 += a * (innovation * self._innovation_prev - self.innovation_lag1)
            self._innovation_prev = innovation
            self._innovation_count += 1
        e = y - x.r
        restarted = g.funnel_restart and self._restart_if_reached(x.t_s, e, ppf)
        rho = ppf.rho(x.t_s)
        rho_dot = ppf.rho_dot(x.t_s)
        tr = ppf.transform(x.t_s, e, 0.0)
        surface = tr.z1 + g.kappa0 * self.z1_integral
        if self.p0 is None:
            self.p0 = surface
            self.t0 = x.t_s
        p = self.p0 * math.exp(-g.kappa10 * (x.t_s - self.t0))
        p_dot = -g.kappa10 * p
        s = surface - p
        r_dot_ahead = x.r_dot + self.tau_s * x.r_ddot + 0.5 * self.tau_s**2 * x.r_dddot
        reach = g.kappa2 * s + g.kappa1 * math.copysign(abs(s) ** g.reaching_exponent, s)
        v_cmd = (
            r_dot_ahead
            - self.d_hat
            + tr.xi * rho_dot
            - rho * (g.kappa0 * tr.z1 - p_dot) / tr.dz1_dxi
            - rho * reach
        )
        u = v_cmd / self.b(v_cmd, pl)
        self.z1_integral += tr.z1 * dt
        return LawOutput(u, tr.z1, s, tr.at_boundary, restarted, self.model_mismatch)

    @property
    def innovation_rms_m(self) -> float:
        """RMS of the observer's one-step prediction error y - x_pred (m), over about
        ``innovation_window_s``: a node can report it (diagnostics)."""
        return math.sqrt(self.innovation_ms)

    @property
    def innovation_correlation(self) -> float:
        """Lag-1 correlation of the innovation over about ``innovation_window_s``."""
        return self.innovation_lag1 / self.innovation_ms if self.innovation_ms > 0.0 else 0.0

    @property
    def innovation_excess(self) -> float:
        """The innovation's lag-1 correlation minus what white sensor noise alone gives
        through this observer (``innovation_correlation_white``)."""
        return self.innovation_correlation - self.innovation_correlation_white

    @property
    def model_mismatch(self) -> bool:
        """The innovation check (docs/comparison.md). With a right model the one-step
        prediction error y - x_pred is the sensor's noise seen through the observer,
        whose lag-1 correlation follows from the observer's gains alone
        (``innovation_correlation_white``: -0.08 at 120 rad/s, -0.45 at 1000 rad/s);
        more noise does not change it. A valve slower than the model, or a flow gain
        far off, adds a predictable, correlated part. The model is reported off when
        the correlation exceeds the white-noise value by
        ``innovation_correlation_limit``, after one window. Measured in
        docs/comparison.md."""
        warm = self._innovation_count * self.dt_s >= self.gains.innovation_window_s
        return warm and self.innovation_excess > self.gains.innovation_correlation_limit

    def _restart_if_reached(self, t_s: float, e: float, ppf: PrescribedPerformance) -> bool:
        """Restart the funnel when e / rho reaches ``restart_threshold`` of its bound.

        Deviation from the paper (docs/comparison.md): eq. 22-25 assume the error
        starts and stays inside the funnel. A raw step, a load impact, a sensor
        glitch or a re-arm away from the reference puts it outside; the guard of
        eq. 25 then pins xi at the boundary, where dz1/dxi ~ 1 / (2 margin) and the
        law becomes a bang-bang limit cycle of about +-3 V (measured in
        docs/paper-errata.md). As in the prescribed-performance literature, the
        funnel is restarted at the current error: rho(t_r) = |e| / (fill * zeta),
        decaying as eq. 22 from there, and the surface is made global again
        (integral cleared, p(t_r) = z1(t_r) so s(t_r) = 0, eq. 26-27).
        """
        g = self.gains
        p = ppf.params
        xi = e / ppf.rho(t_s)
        bound = p.zeta_u if xi >= 0.0 else p.zeta_d
        if not abs(xi) >= g.restart_threshold * bound:
            return False
        ppf.restart(t_s, abs(e) / (g.restart_fill * bound))
        self.z1_integral = 0.0
        self.p0 = None
        return True

    def applied(self, command_v: float) -> None:
        """Advance the valve model with the command actually sent (after saturation)."""
        (a00, a01, a10, a11), (b0, b1) = self._valve
        s0 = self.spool
        s1 = a00 * s0 + a01 * self.spool_rate + b0 * command_v
        self.spool_rate = a10 * s0 + a11 * self.spool_rate + b1 * command_v
        self.spool = s1
        self._spool_mean = 0.5 * (s0 + s1) if self.gains.observer_valve_model else command_v


def _white_innovation_correlation(l1: float, l2: float, dt: float, n: int = 4000) -> float:
    """Lag-1 autocorrelation of the observer's innovation when the model is exact and
    the measurement noise white: the impulse response of the innovation to the noise
    (prediction error p = e + dt delta, innovation = p + v, e <- p - l1 nu,
    delta <- delta - l2 nu), correlated with itself one sample later."""
    e = delta = 0.0
    prev = num = den = 0.0
    for k in range(n):
        nu = e + dt * delta + (1.0 if k == 0 else 0.0)
        num += nu * prev
        den += nu * nu
        prev = nu
        e = e + dt * delta - l1 * nu
        delta -= l2 * nu
    return num / den
