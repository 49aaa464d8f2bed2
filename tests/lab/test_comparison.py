"""A short `make compare`: the ranking on one experiment, and the tuning machinery."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from elhs_core.metrics import TrackingMetrics
from elhs_core.params import SuiteParams
from elhs_core.runner import RunResult
from elhs_lab.comparison import tuning
from elhs_lab.comparison.compare import render_results, run_one
from elhs_lab.comparison.experiments import (
    COMPARED,
    EXPERIMENTS,
    experiment_params,
    load_tuned_gains,
)
from elhs_lab.comparison.tuning import (
    BOUNDS,
    DIVERGED_COST_MM,
    TUNABLE,
    evaluate,
    start_values,
    tune,
)


@pytest.fixture(scope="module")
def tuned() -> dict[str, dict[str, float]]:
    gains = load_tuned_gains()
    assert set(TUNABLE) <= set(gains), "config/tuned_gains.yaml misses a controller: make tune"
    return gains


def test_gismc_ppc_ranks_first_on_the_sine_against_the_tuned_baselines(
    tuned: dict[str, dict[str, float]],
) -> None:
    results = {}
    for controller in COMPARED:
        overrides = {**tuned.get(controller, {}), "loop.duration_s": 6.0}
        metrics, _ = run_one("sine", controller, overrides)
        results[controller] = metrics
    ours = results["gismc_ppc"]
    assert not ours["diverged"]
    for controller, m in results.items():
        if controller == "gismc_ppc" or m["diverged"]:
            continue
        assert ours["rmse_mm"] < m["rmse_mm"], controller
        assert ours["max_abs_error_mm"] < m["max_abs_error_mm"], controller
    # and it stays inside the PPF after its transient (the PPF is rho(t) from t = 0)
    assert ours["time_outside_ppf_s"] == 0.0


def test_experiments_are_the_four_of_the_issue() -> None:
    assert tuple(EXPERIMENTS) == ("square", "sine", "eq38", "chirp")
    square = experiment_params("square", "pid")
    assert square.trajectory.transition_s > 0.0  # pre-filtered reference
    assert square.preset == "bench" and square.plant.position_noise_m == 1e-6


def test_tuning_searches_the_documented_bounds_and_spends_its_budget() -> None:
    # the published gains are reported beside the result, not searched from
    assert start_values("pidff") == {
        "controller.pidff.kp": 50.0,
        "controller.pidff.ki": 10.0,
        "controller.pidff.kd": 0.1,
        "controller.pidff.kv": 60.0,
    }
    result = tune("pid", budget=6, scale=0.05)
    assert result.evaluations == 6 == len(result.history)
    assert math.isfinite(result.cost_mm) and result.cost_mm == min(result.history)
    assert all(BOUNDS[k][0] <= v <= BOUNDS[k][1] for k, v in result.gains.items())
    assert math.isfinite(result.start_cost_mm)


def _runs_cut_at(fraction: float | None) -> Callable[..., RunResult]:
    """A stand-in for run_closed_loop: every run ends at ``fraction`` of its samples,
    reported diverged (``None``: runs to the end with 1 mm of error, not diverged)."""

    def run(params: SuiteParams, **_: Any) -> RunResult:
        n = round(params.loop.duration_s * params.loop.rate_hz)
        k = n if fraction is None else int(fraction * n)
        error = 1e-3 if fraction is None else math.nan
        metrics = TrackingMetrics(error, error, error, 0.0, 0.1, 0.0, k / n, fraction is not None)
        series = {"t_s": np.arange(k) / params.loop.rate_hz}
        return RunResult(params, series, metrics, wall_time_s=1.0)

    return run


def test_a_diverging_gain_set_costs_more_the_earlier_it_diverges(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Table 2's ASMC diverges on the bench plant: a real evaluation costs at least the
    # diverged cost
    assert evaluate("asmc", start_values("asmc"), scale=0.1) >= DIVERGED_COST_MM
    # the same evaluation with every run diverging at 10 %, 50 %, 90 % of its samples
    costs = []
    for fraction in (0.1, 0.5, 0.9, None):
        monkeypatch.setattr(tuning, "run_closed_loop", _runs_cut_at(fraction))
        costs.append(evaluate("asmc", start_values("asmc")))
    early, middle, late, stable = costs
    assert early > middle > late >= DIVERGED_COST_MM > stable


def test_results_page_marks_diverged_runs_and_bolds_the_best() -> None:
    ok = {
        "rmse_mm": 0.1,
        "max_abs_error_mm": 0.3,
        "mean_abs_error_mm": 0.08,
        "time_outside_ppf_s": 0.0,
        "control_effort": 0.1,
        "chattering": 2.0,
        "diverged": False,
    }
    bad = {**ok, "rmse_mm": 9.0, "max_abs_error_mm": 22.0, "diverged": True}
    per = {c: (ok if c == "gismc_ppc" else bad) for c in COMPARED}
    results = {"tuned": {"sine": per}, "paper": {"sine": per}}
    page = render_results(results, {}, 1.0)
    assert "**0.100**" in page and "(div.)" in page
