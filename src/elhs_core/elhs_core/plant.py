"""Valve-controlled double-rod cylinder (eq. 1-3, Table 1), fixed-step RK4.

Two hydraulic models share one integrator:

* ``load_pressure``: eq. 1 as printed, states x, v, P_L with the load flow
  Q_L = k_t u sqrt(P_s - sign(u) P_L) and constant control volume V_c.
* ``two_chamber``: the same valve and cylinder with separate chamber pressures,
  V1 = V0 + A (x - x_c), V2 = V0 - A (x - x_c), V0 = V_c / 2, per-port orifice
  flows to supply and return, both pressures kept within [P_r, P_s]. With equal
  volumes, P_r = 0 and P1 + P2 = P_s it reduces exactly to eq. 1 (per-port
  coefficient sqrt(2) k_t).

Realism terms (each switchable, see :class:`PlantParams`): servo-valve spool
dynamics (second order, integrated exactly per sub-step), the valve's null region
(spool overlap, threshold, hysteresis, null bias), DAC quantisation and I/O
latency of the command, Coulomb/Stribeck friction, an external load force and a
load impulse, inelastic end stops, sensor noise and ADC quantisation. The hydraulic
natural frequency of Table 1 is about 274 Hz, so the integrator takes ``substeps``
RK4 steps per control period (explicit Euler at 1 ms diverges).
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, fields
from typing import ClassVar, NamedTuple

from elhs_core import checks, schema
from elhs_core import plant_kernel as K  # noqa: N812
from elhs_core.errors import ParameterError
from elhs_core.flags import FLAG_END_STOP
from elhs_core.model import ModelParams, nominal_g, nominal_h
from elhs_core.schema import param
from elhs_core.valve import second_order_zoh

__all__ = [
    "HYDRAULIC_MODELS",
    "GroundTruth",
    "Measurement",
    "Plant",
    "PlantParams",
]

HYDRAULIC_MODELS = ("load_pressure", "two_chamber")


@dataclass(frozen=True)
class PlantParams:
    """Plant parameters, SI units. Defaults are Table 1 with every realism term off."""

    SECTION: ClassVar[str] = "plant"

    # model and integration
    hydraulic_model: str = param(
        "load_pressure",
        "load_pressure: eq. 1 as printed; two_chamber: P1 and P2 integrated apart",
        choices=HYDRAULIC_MODELS,
    )
    substeps: int = param(10, "RK4 sub-steps per control period", ge=1)
    initial_position_m: float = param(0.0, "piston position at t = 0", "m")
    # the simulated cylinder may differ from the nominal model (Table 1) the
    # controllers use: true value = nominal value * scale
    valve_gain_scale: float = param(1.0, "true valve flow gain / model.valve_gain", gt=0)
    bulk_modulus_scale: float = param(1.0, "true bulk modulus / model.bulk_modulus", gt=0)
    mass_scale: float = param(1.0, "true moving mass / model.mass_kg", gt=0)
    # valve: command range and spool dynamics (MOOG D633 class, second order)
    rated_voltage_v: float = param(
        10.0, "valve rated input; a command beyond +-this is refused", "V", gt=0
    )
    spool_dynamics: bool = param(False, "second-order spool dynamics (else spool = command)")
    spool_natural_frequency_hz: float = param(60.0, "spool natural frequency", "Hz", gt=0)
    spool_damping_ratio: float = param(0.7, "spool damping ratio", gt=0)
    # the valve's null region (D633-class estimates, docs/comparison.md): the command
    # passes a null bias, a threshold and a hysteresis (play) before the spool, and
    # the spool's overlap (dead band) meters no flow
    valve_null: bool = param(
        False, "null region of the valve: overlap, threshold, hysteresis, null bias"
    )
    valve_overlap_v: float = param(
        0.02, "spool overlap (dead band) in command volts: no flow below it", "V", ge=0
    )
    valve_threshold_v: float = param(
        0.01, "threshold: a command change smaller than this does not move the spool", "V", ge=0
    )
    valve_hysteresis_v: float = param(
        0.005, "hysteresis (width of the play between command and spool)", "V", ge=0
    )
    valve_null_bias_v: float = param(0.02, "null bias added to the command", "V")
    # the DAQ's output side: DAC quantisation and I/O latency of the command
    dac_bits: int = param(
        0, "DAC resolution of the command over +-rated (0: none)", ge=8, zero_or=True
    )
    io_latency_samples: int = param(
        0, "control periods between a command and the valve receiving it", ge=0
    )
    # friction beyond the viscous term of eq. 1 (Coulomb + Stribeck, tanh-smoothed)
    friction: bool = param(False, "Coulomb and Stribeck friction beyond eq. 1's viscous term")
    coulomb_friction_n: float = param(30.0, "Coulomb friction force", "N", ge=0)
    static_friction_n: float = param(50.0, "static (breakaway) friction force", "N", ge=0)
    stribeck_velocity_m_s: float = param(0.005, "Stribeck velocity", "m/s", gt=0)
    friction_smoothing_m_s: float = param(0.002, "tanh smoothing velocity of sign(v)", "m/s", gt=0)
    # external load force F = F0 + F1 sin(2 pi f t), opposing positive x
    load: bool = param(False, "external load F0 + F1 sin(2 pi f t), opposing positive x")
    load_force_n: float = param(100.0, "constant part F0 of the load", "N")
    load_amplitude_n: float = param(200.0, "amplitude F1 of the load", "N", ge=0)
    load_frequency_hz: float = param(0.3, "frequency f of the load", "Hz", ge=0)
    # a rectangular load impulse (an impact), opposing positive x; 0 N: none
    load_impulse_n: float = param(0.0, "force of a rectangular load impulse (0: none)", "N")
    load_impulse_start_s: float = param(0.0, "start of the load impulse", "s", ge=0)
    load_impulse_duration_s: float = param(0.0, "duration of the load impulse", "s", ge=0)
    # stroke (25 mm) and end stops; references of 0..20 mm sit 2.5 mm inside each end
    end_stops: bool = param(False, "stiff end stops at the stroke ends")
    stroke_min_m: float = param(-0.0025, "lower end of the stroke", "m")
    stroke_max_m: float = param(0.0225, "upper end of the stroke", "m")
    # sensors
    position_noise_m: float = param(0.0, "position sensor noise (1 sigma)", "m", ge=0)
    pressure_noise_pa: float = param(0.0, "pressure transducer noise (1 sigma)", "Pa", ge=0)
    adc_bits: int = param(0, "ADC resolution of every sensor channel (0: none)", ge=8, zero_or=True)
    position_range_m: float = param(0.5, "position sensor span (ADC full scale)", "m", gt=0)
    pressure_range_pa: float = param(
        30.0e6, "pressure transducer span (ADC full scale)", "Pa", gt=0
    )
    noise_seed: int = param(1, "seed of the sensor noise", ge=0)

    def __post_init__(self) -> None:
        schema.validate(self)
        p = "plant."
        if self.stroke_min_m >= self.stroke_max_m:
            raise ParameterError(
                p + "stroke_min_m",
                self.stroke_min_m,
                f"must be < plant.stroke_max_m ({self.stroke_max_m})",
            )
        if self.static_friction_n < self.coulomb_friction_n:
            raise ParameterError(
                p + "static_friction_n",
                self.static_friction_n,
                f"must be >= plant.coulomb_friction_n ({self.coulomb_friction_n})",
            )
        if not self.stroke_min_m <= self.initial_position_m <= self.stroke_max_m:
            raise ParameterError(
                p + "initial_position_m",
                self.initial_position_m,
                f"must be within the stroke [{self.stroke_min_m}, {self.stroke_max_m}]",
            )

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


class Measurement(NamedTuple):
    """What the sensors report at one sample (noisy and quantised when enabled)."""

    seq: int
    t_s: float
    position_m: float
    p1_pa: float
    p2_pa: float
    supply_pressure_pa: float
    flags: int


class GroundTruth(NamedTuple):
    """The simulator's true state at one sample, for scoring observers."""

    seq: int
    t_s: float
    position_m: float
    velocity_m_s: float
    acceleration_m_s2: float
    p1_pa: float
    p2_pa: float
    load_pressure_pa: float
    spool_position: float
    valve_command_applied_v: float
    load_force_n: float
    friction_force_n: float
    disturbance_force_n: float
    lumped_disturbance_m_s3: float


class Plant:
    """The cylinder of eq. 1 advanced one control period at a time (zero-order hold)."""

    def __init__(self, model: ModelParams, params: PlantParams, dt_s: float = 0.001) -> None:
        checks.positive("loop.period_s", dt_s)
        half = 0.5 * model.control_volume_m3
        travel = model.area_m2 * 0.5 * (params.stroke_max_m - params.stroke_min_m)
        if params.hydraulic_model == "two_chamber" and travel >= half:
            raise ParameterError(
                "model.control_volume_m3",
                model.control_volume_m3,
                f"must exceed A * stroke = {2.0 * travel:.3g} m^3 so no chamber volume "
                "reaches zero",
            )
        self.model = model
        self.params = params
        p = params
        self._two_chamber = p.hydraulic_model == "two_chamber"
        self.dt_s = dt_s
        self._h = dt_s / p.substeps
        # spool: exact discretisation of x'' = w^2 (u - x) - 2 z w x' over h/2 and h
        w = 2.0 * math.pi * p.spool_natural_frequency_hz
        self._spool_half = second_order_zoh(w, p.spool_damping_ratio, 0.5 * self._h)
        self._spool_full = second_order_zoh(w, p.spool_damping_ratio, self._h)
        self._c = K.native(_constants(model, p, self._h, self._spool_half, self._spool_full))
        # compile (or load from the cache) the kernel now, not inside the first period
        K.advance(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self._c)
        self._rng = random.Random(p.noise_seed)
        self._q_pos = p.position_range_m / 2**p.adc_bits if p.adc_bits else 0.0
        self._q_p = p.pressure_range_pa / 2**p.adc_bits if p.adc_bits else 0.0
        self._q_dac = 2.0 * p.rated_voltage_v / 2**p.dac_bits if p.dac_bits else 0.0
        self.reset()

    def reset(self) -> None:
        p = self.params
        mdl = self.model
        self.seq = 0
        self.t_s = 0.0
        self.x = p.initial_position_m
        self.v = 0.0
        mid = 0.5 * (mdl.supply_pressure_pa + mdl.return_pressure_pa)
        self.p1 = mid if self._two_chamber else 0.5 * mdl.supply_pressure_pa
        self.p2 = self.p1
        self.pl = 0.0
        self.spool = 0.0  # normalised spool position, -1..1
        self.spool_rate = 0.0
        self.u_applied = 0.0
        # valve electronics: the threshold's held command and the play's output (V)
        self._held_v = 0.0
        self._play_v = 0.0
        self._pending = deque([0.0] * p.io_latency_samples)  # commands in the DAQ's pipe
        self._rng.seed(p.noise_seed)

    # -- forces -------------------------------------------------------------
    def load_force(self, t: float) -> float:
        """External load force opposing positive x (part of d in eq. 1)."""
        return float(K.load(t, self._c))

    def friction_force(self, v: float) -> float:
        """Coulomb + Stribeck friction beyond eq. 1's viscous B v (part of d)."""
        return float(K.friction(v, self._c))

    # -- integration ----------------------------------------------------------
    def step(self, u_v: float) -> None:
        """Advance one control period with the command ``u_v`` held (eq. 1).

        A non-finite command is applied as 0 V (the valve's safe command); the
        command is limited to +- rated voltage, as the valve amplifier does.
        """
        p = self.params
        rated = p.rated_voltage_v
        if not math.isfinite(u_v):
            u_v = 0.0
        u_v = max(-rated, min(rated, u_v))
        if self._q_dac:
            u_v = round(u_v / self._q_dac) * self._q_dac
        if p.io_latency_samples:
            self._pending.append(u_v)
            u_v = self._pending.popleft()
        self.u_applied = u_v
        u_n = self._valve_electronics(u_v) / rated
        two = self._two_chamber
        pa, pb = (self.p1, self.p2) if two else (self.pl, 0.0)
        xs, rate = (self.spool, self.spool_rate) if self.params.spool_dynamics else (u_n, 0.0)
        x, v, pa, pb, xs, rate = K.advance(self.x, self.v, pa, pb, xs, rate, self.t_s, u_n, self._c)
        self.x, self.v = x, v
        if two:
            self.p1, self.p2 = pa, pb
        else:
            self.pl = pa
        self.spool, self.spool_rate = xs, rate
        self.seq += 1
        self.t_s = self.seq * self.dt_s

    def _valve_electronics(self, u_v: float) -> float:
        """The command the spool follows: null bias, then threshold, then hysteresis.

        Threshold: the valve ignores a change of its input smaller than
        ``valve_threshold_v`` (it holds the last command it moved for). Hysteresis:
        a play of width ``valve_hysteresis_v`` between that and the spool command, so
        up and down sweeps differ by that width. The overlap acts on the spool's
        metering edges (plant_kernel).
        """
        p = self.params
        if not p.valve_null:
            return u_v
        u_v += p.valve_null_bias_v
        if abs(u_v - self._held_v) >= p.valve_threshold_v:
            self._held_v = u_v
        half = 0.5 * p.valve_hysteresis_v
        if self._held_v > self._play_v + half:
            self._play_v = self._held_v - half
        elif self._held_v < self._play_v - half:
            self._play_v = self._held_v + half
        return max(-p.rated_voltage_v, min(p.rated_voltage_v, self._play_v))

    # -- outputs --------------------------------------------------------------
    @property
    def load_pressure_pa(self) -> float:
        return self.p1 - self.p2 if self._two_chamber else self.pl

    def chamber_pressures(self) -> tuple[float, float]:
        """P1, P2; for eq. 1 they are split symmetrically about P_s / 2."""
        if self._two_chamber:
            return self.p1, self.p2
        half = 0.5 * self.model.supply_pressure_pa
        return half + 0.5 * self.pl, half - 0.5 * self.pl

    def measure(self) -> Measurement:
        """Sensor reading of the current state: noise, then ADC quantisation."""
        p = self.params
        p1, p2 = self.chamber_pressures()
        x = self.x
        if p.position_noise_m > 0.0:
            x += self._rng.gauss(0.0, p.position_noise_m)
        if p.pressure_noise_pa > 0.0:
            p1 += self._rng.gauss(0.0, p.pressure_noise_pa)
            p2 += self._rng.gauss(0.0, p.pressure_noise_pa)
        if self._q_pos:
            x = round(x / self._q_pos) * self._q_pos
            p1 = round(p1 / self._q_p) * self._q_p
            p2 = round(p2 / self._q_p) * self._q_p
        at_stop = p.end_stops and (self.x <= p.stroke_min_m or self.x >= p.stroke_max_m)
        return Measurement(self.seq, self.t_s, x, p1, p2, math.nan, FLAG_END_STOP if at_stop else 0)

    def acceleration(self) -> float:
        """True acceleration from eq. 1 at the current state."""
        return self._rates()[0]

    def truth(self) -> GroundTruth:
        """Ground truth, including Delta of eq. 3 relative to the nominal eq. 1 model.

        Delta is what makes eps3' = h + g u + Delta exact for this plant: the
        jerk minus the nominal h and g u of eq. 3 (evaluated with the true P_L
        and the commanded u), so spool lag, friction, load and chamber effects
        all land in it.
        """
        p = self.params
        mdl = self.model
        acc, dpl = self._rates()
        pl = self.load_pressure_pa
        f_fric = self.friction_force(self.v)
        f_load = self.load_force(self.t_s)
        d_force = -f_fric - f_load
        # derivative of d: friction slope times acceleration plus the load's rate
        eps = 1e-7
        dfric = (self.friction_force(self.v + eps) - self.friction_force(self.v - eps)) / (2 * eps)
        dload = 0.0
        if p.load:
            w = 2.0 * math.pi * p.load_frequency_hz
            dload = p.load_amplitude_n * w * math.cos(w * self.t_s)
        jerk = (dpl * mdl.area_m2 - mdl.viscous_damping_n_s_m * acc - dfric * acc - dload) / (
            mdl.mass_kg * p.mass_scale
        )
        lumped = jerk - nominal_h(mdl, self.v, acc, pl)
        lumped -= nominal_g(mdl, self.u_applied, pl) * self.u_applied
        return GroundTruth(
            self.seq,
            self.t_s,
            self.x,
            self.v,
            acc,
            *self.chamber_pressures(),
            pl,
            self.spool,
            self.u_applied,
            f_load,
            f_fric,
            d_force,
            lumped,
        )

    def _rates(self) -> tuple[float, float]:
        """(dv/dt, dP_L/dt) at the current state, from the kernel's equations."""
        two = self._two_chamber
        pa, pb = (self.p1, self.p2) if two else (self.pl, 0.0)
        dv, da, db = K.derivatives(
            self.x, self.v, pa, pb, self.spool, self.load_force(self.t_s), self._c
        )
        return float(dv), float(da - db) if two else float(da)


def _constants(
    m: ModelParams,
    p: PlantParams,
    h: float,
    half: tuple[tuple[float, float, float, float], tuple[float, float]],
    full: tuple[tuple[float, float, float, float], tuple[float, float]],
) -> tuple[float, ...]:
    rated = p.rated_voltage_v
    kt = m.valve_gain_m3_s_v_sqrt_pa * p.valve_gain_scale * rated
    beta = m.bulk_modulus_pa * p.bulk_modulus_scale
    return K.pack(
        two=p.hydraulic_model == "two_chamber",
        m_inv=1.0 / (m.mass_kg * p.mass_scale),
        area=m.area_m2,
        damp=m.viscous_damping_n_s_m,
        beta=beta,
        ps=m.supply_pressure_pa,
        pr=m.return_pressure_pa,
        c0=m.leakage_m5_n_s,
        kt=kt,
        kv=kt * math.sqrt(2.0),
        c_l=4.0 * beta / m.control_volume_m3,
        v0=0.5 * m.control_volume_m3,
        x_c=0.5 * (p.stroke_min_m + p.stroke_max_m),
        fric=p.friction,
        fc=p.coulomb_friction_n,
        fs_fc=p.static_friction_n - p.coulomb_friction_n,
        inv_vs=1.0 / p.stribeck_velocity_m_s,
        inv_veps=1.0 / p.friction_smoothing_m_s,
        spool=p.spool_dynamics,
        stops=p.end_stops,
        x_lo=p.stroke_min_m,
        x_hi=p.stroke_max_m,
        load=p.load,
        f0=p.load_force_n,
        f1=p.load_amplitude_n,
        w_load=2.0 * math.pi * p.load_frequency_hz,
        imp_f=p.load_impulse_n,
        imp_t0=p.load_impulse_start_s,
        imp_t1=p.load_impulse_start_s + p.load_impulse_duration_s,
        overlap=p.valve_overlap_v / rated if p.valve_null else 0.0,
        h=h,
        substeps=p.substeps,
        ah0=half[0][0],
        ah1=half[0][1],
        bh0=half[1][0],
        af0=full[0][0],
        af1=full[0][1],
        af2=full[0][2],
        af3=full[0][3],
        bf0=full[1][0],
        bf1=full[1][1],
    )
