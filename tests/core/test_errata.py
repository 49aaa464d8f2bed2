"""Each claim of docs/paper-errata.md, computed (not asserted from memory)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from elhs_core.assembly import make_controller, make_estimator, make_plant
from elhs_core.controllers.base import Controller
from elhs_core.controllers.gismc_ppc import GismcLaw
from elhs_core.model import ModelParams
from elhs_core.observer import EdoState
from elhs_core.params import from_mapping, preset
from elhs_core.ppf import PpfParams, PrescribedPerformance
from elhs_core.runner import run_closed_loop


def surface_polynomial(kappa0: float, rho: float) -> np.ndarray:
    """Error dynamics on s = 0 of eq. 26, z1 ~ e / rho: e''' + (2 k0 / rho) e' + (k0^2 / rho) e."""
    return np.array([1.0, 0.0, 2.0 * kappa0 / rho, kappa0**2 / rho])


@pytest.mark.parametrize("kappa0", [0.5, 5.0, 50.0])
@pytest.mark.parametrize("rho", [1.5e-3, 14.07e-3, 1.5])
def test_eq26_surface_has_no_damping_term_and_is_unstable_for_any_positive_gain(
    kappa0: float, rho: float
) -> None:
    roots = np.roots(surface_polynomial(kappa0, rho))
    # no lambda^2 term: the roots sum to zero; the real root is negative, so the
    # complex pair has a positive real part (Routh-Hurwitz fails for every gain)
    assert abs(np.sum(roots)) < 1e-6 * np.max(np.abs(roots))
    assert np.max(roots.real) > 0.0


def test_eq26_gains_mean_something_else_in_mm() -> None:
    # z1 is dimensionless but eps3_hat is an acceleration: in mm the same kappa0 gives
    # other closed-loop frequencies (82 rad/s in SI, 3 rad/s in mm), so Table 2's
    # numbers fix no design by themselves
    si = np.roots(surface_polynomial(5.0, 1.5e-3))
    mm = np.roots(surface_polynomial(5.0, 1.5))
    assert np.max(np.abs(si.imag)) == pytest.approx(81.6, abs=0.5)
    assert np.max(np.abs(si.imag)) / np.max(np.abs(mm.imag)) > 20.0


def test_paper_law_with_true_states_settles_into_a_limit_cycle_near_13_hz() -> None:
    # the surface's unstable pair at about sqrt(2 kappa0 / rho_inf) = 82 rad/s shows up
    # as a sustained oscillation even with oracle states at 10 kHz
    params = from_mapping(
        {
            "preset": "paper",
            "controller.name": "gismc_ppc_paper",
            "trajectory.name": "sine",
            "loop.duration_s": 6.0,
            "loop.rate_hz": 10000.0,
        }
    )
    s = run_closed_loop(params, oracle=True).series
    tail = s["t_s"] > 3.0
    e = s["error_m"][tail] - np.mean(s["error_m"][tail])
    freqs = np.fft.rfftfreq(len(e), 1e-4)
    spectrum = np.abs(np.fft.rfft(e))
    band = (freqs > 5.0) & (freqs < 30.0)
    peak = freqs[band][np.argmax(spectrum[band])]
    assert 10.0 < peak < 15.0
    assert np.max(spectrum[band]) > 5.0 * np.median(spectrum[band])


def test_table2_kv_is_about_19_times_the_flow_feed_forward() -> None:
    ff = ModelParams().flow_feedforward_v_s_m
    assert ff == pytest.approx(3.125)
    assert preset("paper").controller.pidff.kv / ff == pytest.approx(19.2, abs=0.1)


def test_eq16_adaptive_gain_stays_orders_of_magnitude_below_the_eq15_bound() -> None:
    params = from_mapping({"preset": "bench", "controller.name": "pid", "loop.duration_s": 4.0})
    plant = make_plant(params)
    est = make_estimator(params)
    ctl = make_controller(params)
    betas, deltas = [], []
    u = 0.0
    for _ in range(4000):
        y = plant.measure()
        pl = y.p1_pa - y.p2_pa
        e = est.update(y.position_m, pl, u)
        out = ctl.compute(y.t_s, y.position_m, pl, e.diff_velocity_m_s, 0.0, e.edo)
        betas.append(e.edo.adaptive_gain_m_s4)
        deltas.append(plant.truth().lumped_disturbance_m_s3)
        u = out.command_v
        plant.step(u)
    # eq. 15: beta_d must exceed sup |Delta_d| = sup |d Delta / dt|
    d = np.asarray(deltas[1000:])
    delta_rate = np.abs(np.convolve(np.gradient(d, 1e-3), np.ones(50) / 50, mode="valid"))
    bound = float(np.max(delta_rate))
    assert bound > 10.0  # m/s^4: the bench plant's lumped disturbance does move
    assert max(betas) < 1e-4 * bound


def test_hold_not_the_states_breaks_the_h_cancelling_asmc_at_1khz() -> None:
    def rmse(rate: float) -> float:
        p = from_mapping(
            {
                "preset": "paper",
                "controller.name": "asmc",
                "trajectory.name": "sine",
                "loop.duration_s": 2.0,
                "loop.rate_hz": rate,
            }
        )
        r = run_closed_loop(p, oracle=True)
        return math.inf if r.metrics.diverged else r.metrics.rmse_m

    # same law, true states: fine at 10 kHz, ruined by the 1 ms hold
    assert rmse(10000.0) < 1e-5
    assert rmse(1000.0) > 100 * rmse(10000.0)


@pytest.mark.parametrize("name", ["asmc", "bceso", "gismc_ppc_paper"])
def test_h_cancelling_laws_fail_at_1khz_with_the_differentiator_on_the_bench_plant(
    name: str,
) -> None:
    p = from_mapping({"preset": "bench", "controller.name": name, "loop.duration_s": 4.0})
    assert run_closed_loop(p).metrics.diverged


def test_a_raw_20mm_step_cannot_stay_inside_rho() -> None:
    ppf = PrescribedPerformance(PpfParams())
    assert ppf.rho(0.0) < 0.020  # even a funnel restarted at the jump starts below 20 mm
    assert ppf.rho(2.0) == pytest.approx(1.73e-3, abs=5e-6)


# -- gismc_ppc: linearised closed-loop poles ------------------------------------


class _Ramp:
    """Rest, then a ramp of velocity v that passes x_mid at t_end: the rod is mid-stroke
    (away from the end stops) when the loop is linearised at t_end."""

    def __init__(self, x_mid: float, v: float, t_end: float) -> None:
        self.x_mid, self.v, self.t_end = x_mid, v, t_end
        self.ramp_s = min(0.5, 0.008 / abs(v)) if v else 0.0
        self.x0 = x_mid - v * self.ramp_s

    def sample(self, t: float) -> tuple[float, float, float, float]:
        if t < self.t_end - self.ramp_s:
            return (self.x0, 0.0, 0.0, 0.0)
        return (self.x_mid + self.v * (t - self.t_end), self.v, 0.0, 0.0)


PLANT_STATES = ("x", "v", "p1", "p2", "spool", "spool_rate")
LAW_STATES = ("x_hat", "d_hat", "spool", "spool_rate", "_spool_mean", "z1_integral")
SCALES = {"x": 1e-7, "v": 1e-6, "p1": 10.0, "p2": 10.0, "spool": 1e-6, "spool_rate": 1e-4}
LAW_SCALES = {
    "x_hat": 1e-7,
    "d_hat": 1e-6,
    "spool": 1e-6,
    "spool_rate": 1e-4,
    "_spool_mean": 1e-6,
    "z1_integral": 1e-6,
}


def _closed_loop(velocity: float, load: bool) -> tuple[object, Controller]:
    ramp = _Ramp(0.010, velocity, 6.0)
    params = from_mapping(
        {
            "preset": "bench",
            "controller.name": "gismc_ppc",
            "plant.position_noise_m": 0.0,
            "plant.pressure_noise_pa": 0.0,
            "plant.adc_bits": 0,
            # the smooth loop: the null region (threshold, play, overlap) has no
            # Jacobian, and the I/O latency's pipe is a state this map leaves out
            "plant.valve_null": False,
            "plant.dac_bits": 0,
            "plant.io_latency_samples": 0,
            "plant.load": load,
            "plant.load_amplitude_n": 0.0,
            "plant.initial_position_m": ramp.x0,
        }
    )
    plant = make_plant(params)
    law = GismcLaw(params.model, params.controller.gismc_ppc, params.loop.period_s)
    ppf = PrescribedPerformance(params.ppf)
    ctl = Controller("gismc_ppc", law, ramp, ppf, 10.0)
    edo = EdoState(0.0, 0.0, 0.0, 0.0, 0.0)
    # settle onto the operating point (p(t) and rho(t) decay away)
    for _ in range(6000):
        y = plant.measure()
        out = ctl.compute(y.t_s, y.position_m, y.p1_pa - y.p2_pa, 0.0, 0.0, edo)
        plant.step(out.command_v)
    # linearised mid-stroke, tracking, not against an end stop
    assert params.plant.stroke_min_m + 5e-3 < plant.x < params.plant.stroke_max_m - 5e-3
    assert abs(plant.v - velocity) < 0.2 * abs(velocity) + 1e-3
    return plant, ctl


def _step(plant: object, ctl: Controller) -> None:
    y = plant.measure()  # type: ignore[attr-defined]
    edo = EdoState(0.0, 0.0, 0.0, 0.0, 0.0)
    out = ctl.compute(y.t_s, y.position_m, y.p1_pa - y.p2_pa, 0.0, 0.0, edo)
    plant.step(out.command_v)  # type: ignore[attr-defined]


def _state(plant: object, ctl: Controller) -> np.ndarray:
    law = ctl.law
    return np.array(
        [getattr(plant, n) for n in PLANT_STATES] + [getattr(law, n) for n in LAW_STATES]
    )


def _set(plant: object, ctl: Controller, i: int, delta: float) -> None:
    if i < len(PLANT_STATES):
        name = PLANT_STATES[i]
        setattr(plant, name, getattr(plant, name) + delta)
    else:
        name = LAW_STATES[i - len(PLANT_STATES)]
        setattr(ctl.law, name, getattr(ctl.law, name) + delta)


@pytest.mark.parametrize(
    ("velocity", "load"),
    [(0.0, False), (0.0, True), (0.015, True), (-0.015, True), (0.063, True)],
    ids=["rest", "rest_loaded", "sine_peak_up", "sine_peak_down", "chirp_peak"],
)
def test_gismc_ppc_linearised_sampled_loop_is_stable(velocity: float, load: bool) -> None:
    """Jacobian of the full 1 kHz closed-loop map (plant RK4 + law), by central
    differences at the operating points of the experiments: every eigenvalue is
    inside the unit circle, i.e. every pole ln(z)/dt is in the left half-plane."""
    plant, ctl = _closed_loop(velocity, load)
    scales = [SCALES[n] for n in PLANT_STATES] + [LAW_SCALES[n] for n in LAW_STATES]
    n = len(scales)
    base_plant, base_ctl = copy.deepcopy(plant), copy.deepcopy(ctl)
    jac = np.zeros((n, n))
    for i, h in enumerate(scales):
        cols = []
        for sign in (1.0, -1.0):
            p, c = copy.deepcopy(base_plant), copy.deepcopy(base_ctl)
            _set(p, c, i, sign * h)
            _step(p, c)
            cols.append(_state(p, c))
        jac[:, i] = (cols[0] - cols[1]) / (2 * h)
    # scale to relative units so the eigenvalues are well conditioned
    d = np.diag(scales)
    eig = np.linalg.eigvals(np.linalg.inv(d) @ jac @ d)
    radius = np.max(np.abs(eig))
    assert radius < 1.0, f"spectral radius {radius:.6f}"
    poles = np.log(eig[np.abs(eig) > 1e-12].astype(complex)) / 1e-3
    assert np.max(poles.real) < 0.0
