"""The PPF of section IV and the guarded transform of eq. 25."""

from __future__ import annotations

import math

import pytest

from elhs_core.ppf import PpfParams, PrescribedPerformance


def test_rho_is_the_papers_function() -> None:
    ppf = PrescribedPerformance(PpfParams())
    for t in (0.0, 0.5, 2.0, 10.0):
        assert ppf.rho(t) == pytest.approx((4 * math.pi * math.exp(-2 * t) + 1.5) * 1e-3)
    assert ppf.rho(2.0) * 1e3 == pytest.approx(1.73, abs=0.005)


def test_transform_inverts_eq_23_to_24() -> None:
    ppf = PrescribedPerformance(PpfParams(zeta_u=1.0, zeta_d=0.5))
    for e in (-0.004, -0.001, 0.0, 0.002, 0.008):  # inside (-0.5 rho, rho)
        z1 = ppf.transform(0.3, e, 0.0).z1
        g = (1.0 * math.exp(z1) - 0.5 * math.exp(-z1)) / (math.exp(z1) + math.exp(-z1))
        assert ppf.rho(0.3) * g == pytest.approx(e, rel=1e-9, abs=1e-15)


def test_z1_dot_matches_a_finite_difference() -> None:
    ppf = PrescribedPerformance(PpfParams())
    e0, e_dot, t, dt = 0.001, 0.004, 0.7, 1e-7
    a = ppf.transform(t, e0, e_dot)
    b = ppf.transform(t + dt, e0 + e_dot * dt, e_dot)
    assert a.z1_dot == pytest.approx((b.z1 - a.z1) / dt, rel=1e-5)


@pytest.mark.parametrize("e", [0.5, -0.5, 1e300, -1e300, float("inf")])
def test_guard_keeps_z1_finite_and_flags_the_boundary(e: float) -> None:
    ppf = PrescribedPerformance(PpfParams())
    out = ppf.transform(5.0, e, 1.0)
    assert math.isfinite(out.z1) and math.isfinite(out.z1_dot)
    assert out.at_boundary


def test_restart_resets_the_funnel() -> None:
    ppf = PrescribedPerformance(PpfParams())
    ppf.restart(4.0)
    assert ppf.rho(4.0) == pytest.approx(PpfParams().rho0_m)


def test_restart_from_a_given_width_decays_to_rho_inf() -> None:
    p = PpfParams()
    ppf = PrescribedPerformance(p)
    ppf.restart(5.0, 0.004)
    assert ppf.rho(5.0) == pytest.approx(0.004)
    assert ppf.rho(5.5) == pytest.approx((0.004 - p.rho_inf_m) * math.exp(-1.0) + p.rho_inf_m)
    ppf.restart(6.0, 0.5 * p.rho_inf_m)  # at or below rho_inf: just above it
    assert p.rho_inf_m < ppf.rho(6.0) < p.rho_inf_m * 1.001
    ppf.restart(7.0)
    assert ppf.rho(7.0) == pytest.approx(p.rho0_m)
