"""gismc_ppc recovers when the error leaves the funnel (docs/comparison.md).

Raw reference steps of 2, 5 and 10 mm at t = 0 (a re-arm away from the reference)
and at t = 5 s (the funnel has narrowed to rho_inf = 1.5 mm), and a load impulse, on
the bench plant with the tuned gains of both laws. After each, the error must settle
inside the funnel the law reports, the command must not keep oscillating (its total
variation per second after settling stays near that of an undisturbed run), and the
recovery must take at most twice as long as PIDFF's.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from elhs_core.controllers.base import FLAG_PPF_RESTART
from elhs_core.params import from_mapping
from elhs_core.runner import run_closed_loop
from elhs_lab.comparison.experiments import load_tuned_gains

LEVEL_M = 0.005  # the rod starts here, mid-stroke
AFTER_S = 1.5  # simulated time after each event
IMPULSE_N = 5000.0  # 50 ms: about 4 mm of error, well outside rho_inf


@pytest.fixture(scope="module")
def gains() -> dict[str, dict[str, Any]]:
    tuned = load_tuned_gains()
    assert {"pidff", "gismc_ppc"} <= set(tuned), "config/tuned_gains.yaml: make tune"
    return tuned


def _run(controller: str, gains: dict[str, dict[str, Any]], **extra: Any) -> dict[str, Any]:
    mapping = {
        "preset": "bench",
        "controller.name": controller,
        "plant.initial_position_m": LEVEL_M,
        **gains.get(controller, {}),
        **extra,
    }
    result = run_closed_loop(from_mapping(mapping))
    assert not result.metrics.diverged, controller
    return result.series


def _step(controller: str, gains: dict[str, Any], size_m: float, at_s: float) -> dict[str, Any]:
    return _run(
        controller,
        gains,
        **{
            "trajectory.name": "pulse",
            "trajectory.offset_m": LEVEL_M,
            "trajectory.amplitude_m": size_m,
            "trajectory.pulse_start_s": at_s,
            "trajectory.pulse_width_s": 100.0,
            "loop.duration_s": at_s + AFTER_S,
        },
    )


def _hold(controller: str, gains: dict[str, Any], at_s: float, impulse_n: float) -> Any:
    return _run(
        controller,
        gains,
        **{
            "trajectory.name": "constant",
            "trajectory.value_m": LEVEL_M,
            "plant.load_impulse_n": impulse_n,
            "plant.load_impulse_start_s": at_s,
            "plant.load_impulse_duration_s": 0.05 if impulse_n else 0.0,
            "loop.duration_s": at_s + AFTER_S,
        },
    )


def _recovery_s(s: dict[str, Any], at_s: float, band_m: float) -> float:
    """Time from the event until |e| stays within ``band_m`` for good."""
    t, e = s["t_s"], s["error_m"]
    late = np.nonzero((t >= at_s) & (np.abs(e) > band_m))[0]
    return 0.0 if late.size == 0 else float(t[late[-1]] - at_s + 1e-3)


def _tv_per_s(s: dict[str, Any], from_s: float) -> float:
    k = s["t_s"] >= from_s
    u = s["command_v"][k]
    return float(np.sum(np.abs(np.diff(u)))) / (float(s["t_s"][k][-1]) - from_s)


def _check_recovered(
    ours: dict[str, Any], theirs: dict[str, Any], quiet: dict[str, Any], at_s: float, band: float
) -> None:
    recovery = _recovery_s(ours, at_s, band)
    reference = _recovery_s(theirs, at_s, band)
    assert recovery < AFTER_S - 0.5, "gismc_ppc did not recover"
    assert recovery <= 2.0 * max(reference, 0.01), (recovery, reference)
    settled = ours["t_s"] >= at_s + recovery
    e = ours["error_m"][settled]
    # inside the funnel the law reports, and finally inside rho_inf
    assert np.all(e <= ours["ppf_upper_m"][settled]) and np.all(e >= ours["ppf_lower_m"][settled])
    assert abs(ours["error_m"][-1]) < 1.5e-3 * 0.9
    # no lasting oscillation: the command moves as much as it does undisturbed
    after = at_s + recovery + 0.2
    assert _tv_per_s(ours, after) <= 1.5 * _tv_per_s(quiet, after) + 1.0


@pytest.mark.parametrize("at_s", [0.0, 5.0])
@pytest.mark.parametrize("size_mm", [2.0, 5.0, 10.0])
def test_raw_step_recovers_inside_the_funnel(
    gains: dict[str, dict[str, Any]], size_mm: float, at_s: float
) -> None:
    size = size_mm * 1e-3
    ours = _step("gismc_ppc", gains, size, at_s)
    theirs = _step("pidff", gains, size, at_s)
    quiet = _hold("gismc_ppc", gains, at_s, 0.0)
    _check_recovered(ours, theirs, quiet, at_s, 0.1 * size)
    if at_s > 0.0:  # the error left the narrowed funnel: the law restarted it, flagged
        flags = ours["flags"].astype(np.int64)
        assert np.any(flags & FLAG_PPF_RESTART)


def test_load_impulse_recovers_inside_the_funnel(gains: dict[str, dict[str, Any]]) -> None:
    ours = _hold("gismc_ppc", gains, 5.0, IMPULSE_N)
    theirs = _hold("pidff", gains, 5.0, IMPULSE_N)
    quiet = _hold("gismc_ppc", gains, 5.0, 0.0)
    peak = float(np.max(np.abs(theirs["error_m"][theirs["t_s"] >= 5.0])))
    assert peak > 2e-3  # the impulse does push the error out of rho_inf
    _check_recovered(ours, theirs, quiet, 5.0, 0.1 * peak)


# gismc_ppc's gains of the tuning an outside review re-ran (config/tuned_gains.yaml then)
ISSUE_9_GAINS = {
    "controller.gismc_ppc.kappa0": 9.9965,
    "controller.gismc_ppc.kappa1": 0.68236,
    "controller.gismc_ppc.kappa2": 79.104,
    "controller.gismc_ppc.observer_bandwidth_rad_s": 497.41,
}


def test_the_restart_removes_the_limit_cycle_issue_9_found() -> None:
    """The defect the review found (docs/comparison.md), with its gains: without the
    restart a raw 2 mm step at 5 s locks the law into a limit cycle; with it, it recovers."""
    restart_off = {"gismc_ppc": {**ISSUE_9_GAINS, "controller.gismc_ppc.funnel_restart": False}}
    stuck = _step("gismc_ppc", restart_off, 2e-3, 5.0)
    fixed = _step("gismc_ppc", {"gismc_ppc": ISSUE_9_GAINS}, 2e-3, 5.0)
    quiet = _hold("gismc_ppc", {"gismc_ppc": ISSUE_9_GAINS}, 5.0, 0.0)
    assert _recovery_s(stuck, 5.0, 2e-4) > AFTER_S - 0.5
    assert _tv_per_s(stuck, 5.5) > 10.0 * _tv_per_s(quiet, 5.5)
    assert _recovery_s(fixed, 5.0, 2e-4) < 0.2
    assert _tv_per_s(fixed, 5.5) <= 1.5 * _tv_per_s(quiet, 5.5) + 1.0
