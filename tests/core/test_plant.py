"""The RK4 plant against an independent scipy solution (DOP853, rtol 1e-10), and its limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from elhs_core.model import ModelParams, hydraulic_natural_frequency_hz
from elhs_core.params import preset
from elhs_core.plant import Plant, PlantParams

MODEL = ModelParams()


def command(k: int) -> float:
    """A held command rich enough to excite the hydraulic mode: steps plus a sine."""
    return 0.3 * math.sin(2 * math.pi * 3.0 * k * 1e-3) + (0.2 if (k // 37) % 2 else -0.2)


def reference_rhs(plant: PlantParams, u_of_t):  # type: ignore[no-untyped-def]
    """eq. 1 / the two-chamber model written again, as plainly as possible."""
    m = MODEL
    two = plant.hydraulic_model == "two_chamber"
    kv = m.valve_gain_m3_s_v_sqrt_pa * math.sqrt(2.0)
    x_c = 0.5 * (plant.stroke_min_m + plant.stroke_max_m)
    w = 2 * math.pi * plant.spool_natural_frequency_hz

    def rhs(t: float, s: np.ndarray) -> np.ndarray:
        x, v, pa, pb, xs, xs_dot = s
        u_n = u_of_t(t) / plant.rated_voltage_v
        spool = xs if plant.spool_dynamics else u_n
        u = spool * plant.rated_voltage_v
        fric = 0.0
        if plant.friction:
            r = v / plant.stribeck_velocity_m_s
            lvl = plant.coulomb_friction_n + (
                plant.static_friction_n - plant.coulomb_friction_n
            ) * math.exp(-r * r)
            fric = lvl * math.tanh(v / plant.friction_smoothing_m_s)
        load = 0.0
        if plant.load:
            load = plant.load_force_n + plant.load_amplitude_n * math.sin(
                2 * math.pi * plant.load_frequency_hz * t
            )
        if two:
            if u >= 0:
                q1 = kv * u * math.sqrt(max(m.supply_pressure_pa - pa, 0))
                q2 = -kv * u * math.sqrt(max(pb - m.return_pressure_pa, 0))
            else:
                q1 = kv * u * math.sqrt(max(pa - m.return_pressure_pa, 0))
                q2 = -kv * u * math.sqrt(max(m.supply_pressure_pa - pb, 0))
            v1 = 0.5 * m.control_volume_m3 + m.area_m2 * (x - x_c)
            v2 = 0.5 * m.control_volume_m3 - m.area_m2 * (x - x_c)
            leak = m.leakage_m5_n_s * (pa - pb)
            dpa = m.bulk_modulus_pa / v1 * (q1 - m.area_m2 * v - leak)
            dpb = m.bulk_modulus_pa / v2 * (q2 + m.area_m2 * v + leak)
            pl = pa - pb
        else:
            ql = m.valve_gain_m3_s_v_sqrt_pa * u * math.sqrt(m.supply_pressure_pa - np.sign(u) * pa)
            dpa = (
                4
                * m.bulk_modulus_pa
                / m.control_volume_m3
                * (ql - m.leakage_m5_n_s * pa - m.area_m2 * v)
            )
            dpb = 0.0
            pl = pa
        dv = (pl * m.area_m2 - m.viscous_damping_n_s_m * v - fric - load) / m.mass_kg
        dxs_dot = w * w * (u_n - xs) - 2 * plant.spool_damping_ratio * w * xs_dot
        return np.array([v, dv, dpa, dpb, xs_dot, dxs_dot])

    return rhs


@pytest.mark.parametrize(
    "plant",
    [
        PlantParams(),
        PlantParams(hydraulic_model="two_chamber"),
        PlantParams(hydraulic_model="two_chamber", spool_dynamics=True, friction=True, load=True),
    ],
    ids=["eq1", "two_chamber", "two_chamber_spool_friction_load"],
)
def test_rk4_matches_a_tight_dop853_reference(plant: PlantParams) -> None:
    n = 200  # 0.2 s, many hydraulic periods
    sim = Plant(MODEL, plant, 1e-3)
    xs = [sim.x]
    vs = [sim.v]
    pls = [sim.load_pressure_pa]
    for k in range(n):
        sim.step(command(k))
        xs.append(sim.x)
        vs.append(sim.v)
        pls.append(sim.load_pressure_pa)
    two = plant.hydraulic_model == "two_chamber"
    s0 = [sim.params.initial_position_m, 0.0]
    mid = 0.5 * (MODEL.supply_pressure_pa + MODEL.return_pressure_pa)
    s0 += [mid, mid] if two else [0.0, 0.0]
    s0 += [0.0, 0.0]
    rhs = reference_rhs(plant, lambda t: command(min(int(t * 1e3 + 1e-9), n - 1)))
    state = np.array(s0, dtype=float)
    ref_x = [state[0]]
    ref_v = [state[1]]
    ref_pl = [state[2] - state[3] if two else state[2]]
    for k in range(n):  # integrate interval by interval: the command jumps at each sample
        sol = solve_ivp(
            rhs,
            (k * 1e-3, (k + 1) * 1e-3),
            state,
            # explicit 8th order: the model is not stiff at these steps (Radau, implicit,
            # gave the same solution within 1e-11 m at 7 times the time: 21 s a case)
            method="DOP853",
            rtol=1e-10,
            atol=[1e-12, 1e-10, 1e-2, 1e-2, 1e-12, 1e-9],
        )
        state = sol.y[:, -1]
        ref_x.append(state[0])
        ref_v.append(state[1])
        ref_pl.append(state[2] - state[3] if two else state[2])
    x_err = np.max(np.abs(np.array(xs) - ref_x))
    v_err = np.max(np.abs(np.array(vs) - ref_v))
    pl_err = np.max(np.abs(np.array(pls) - ref_pl))
    assert x_err < 1e-7  # 0.1 um over 0.2 s
    assert v_err < 1e-4 * max(1e-3, np.max(np.abs(ref_v))) * 10
    assert pl_err < 1e-4 * max(1e5, np.max(np.abs(ref_pl)))


def test_natural_frequency_of_table_1_is_about_274_hz() -> None:
    assert hydraulic_natural_frequency_hz(MODEL) == pytest.approx(274.0, abs=1.0)


def test_explicit_euler_at_1ms_would_diverge_but_the_plant_does_not() -> None:
    # the reason for sub-stepping: omega_h dt = 1.72 > 0 makes forward Euler unstable
    w = 2 * math.pi * hydraulic_natural_frequency_hz(MODEL)
    assert abs(1 + 1j * w * 1e-3) > 1.0
    sim = Plant(MODEL, PlantParams(), 1e-3)
    for k in range(2000):
        sim.step(command(k))
    assert math.isfinite(sim.x) and abs(sim.v) < 5.0


def test_command_is_limited_and_nan_is_the_safe_command() -> None:
    sim = Plant(MODEL, PlantParams(), 1e-3)
    sim.step(1e6)
    assert sim.u_applied == 10.0
    sim.step(float("nan"))
    assert sim.u_applied == 0.0


def test_end_stops_hold_the_rod_inside_the_stroke_and_pressures_stay_in_range() -> None:
    p = preset("bench").plant
    sim = Plant(MODEL, p, 1e-3)
    for _ in range(500):
        sim.step(5.0)  # drive hard into the upper stop
    assert sim.x == pytest.approx(p.stroke_max_m)
    assert MODEL.return_pressure_pa <= sim.p1 <= MODEL.supply_pressure_pa
    assert MODEL.return_pressure_pa <= sim.p2 <= MODEL.supply_pressure_pa
    assert sim.measure().flags & 16  # FLAG_END_STOP
    for _ in range(500):
        sim.step(-5.0)
    assert sim.x == pytest.approx(p.stroke_min_m)


def test_sensor_noise_is_seeded_and_quantised() -> None:
    p = preset("bench").plant
    a = Plant(MODEL, p, 1e-3)
    b = Plant(MODEL, p, 1e-3)
    ya = [a.measure().position_m for _ in range(50)]
    yb = [b.measure().position_m for _ in range(50)]
    assert ya == yb
    lsb = p.position_range_m / 2**p.adc_bits
    assert all(abs(y / lsb - round(y / lsb)) < 1e-6 for y in ya)


def test_ground_truth_lumped_disturbance_closes_eq3() -> None:
    # Delta of eq. 3 from the truth must reproduce the jerk the plant really has
    p = PlantParams(hydraulic_model="two_chamber", friction=True, load=True)
    sim = Plant(MODEL, p, 1e-3)
    for k in range(300):
        sim.step(command(k))
    a0 = sim.truth()
    acc0 = a0.acceleration_m_s2
    # numerical jerk: second-order one-sided difference over two 1 us steps
    fine = Plant(MODEL, PlantParams(**{**p.__dict__, "substeps": 10}), 1e-6)
    fine.x, fine.v, fine.p1, fine.p2 = sim.x, sim.v, sim.p1, sim.p2
    fine.seq = round(sim.t_s / 1e-6)
    fine.t_s = fine.seq * 1e-6
    accs = [acc0]
    for _ in (1, 2):
        fine.step(sim.u_applied)
        accs.append(fine.acceleration())
    jerk_num = (-3 * accs[0] + 4 * accs[1] - accs[2]) / 2e-6
    from elhs_core.model import nominal_g, nominal_h

    pl = a0.load_pressure_pa
    u = a0.valve_command_applied_v
    jerk_model = nominal_h(MODEL, a0.velocity_m_s, acc0, pl) + nominal_g(MODEL, u, pl) * u
    assert a0.lumped_disturbance_m_s3 == pytest.approx(jerk_num - jerk_model, rel=2e-2, abs=5.0)


def test_compiled_and_interpreted_kernels_agree() -> None:
    """ELHS_JIT=0 runs the same equations in CPython: the results agree to rounding."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import json, math\n"
        "from elhs_core.params import preset\n"
        "from elhs_core.plant import Plant\n"
        "from elhs_core import plant_kernel\n"
        "p = preset('bench')\n"
        "sim = Plant(p.model, p.plant, 1e-3)\n"
        "for k in range(400):\n"
        "    sim.step(0.3 * math.sin(k / 40.0))\n"
        "print(json.dumps([plant_kernel.JIT, sim.x, sim.v, sim.p1, sim.p2, sim.spool]))\n"
    )
    src = str(Path(__file__).resolve().parents[2] / "src" / "elhs_core")
    results = []
    for jit in ("0", "1"):
        env = {**os.environ, "ELHS_JIT": jit, "PYTHONPATH": src}
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        results.append(json.loads(out.stdout))
    interpreted, compiled = results
    assert interpreted[0] is False
    np.testing.assert_allclose(interpreted[1:], compiled[1:], rtol=1e-9, atol=1e-12)
