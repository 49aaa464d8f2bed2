"""The robustness envelope machinery (docs/comparison.md) and the innovation check."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from elhs_core.controllers.base import FLAG_MODEL_MISMATCH
from elhs_core.params import from_mapping
from elhs_core.runner import run_closed_loop
from elhs_lab.comparison import robustness
from elhs_lab.comparison.experiments import load_tuned_gains
from elhs_lab.comparison.parallel import Engine


def test_region_is_the_contiguous_run_around_the_nominal_value() -> None:
    values = [20.0, 30.0, 40.0, 60.0, 90.0]
    assert robustness._region(values, [False, True, True, True, False], 60.0) == [30.0, 60.0]
    assert robustness._region(values, [True, False, True, True, True], 60.0) == [40.0, 90.0]
    assert robustness._region(values, [True, True, True, False, True], 60.0) is None
    nominal = {"rmse_mm": 0.01, "diverged": False}
    assert robustness._ok({"rmse_mm": 0.02, "diverged": False}, nominal)
    assert not robustness._ok({"rmse_mm": 0.0201, "diverged": False}, nominal)
    assert not robustness._ok({"rmse_mm": 0.001, "diverged": True}, nominal)


def test_every_axis_of_the_issue_is_swept_through_its_range() -> None:
    a = robustness.AXES
    assert (min(a["valve_bandwidth_hz"]["values"]), max(a["valve_bandwidth_hz"]["values"])) == (
        20.0,
        120.0,
    )
    assert (min(a["valve_gain_scale"]["values"]), max(a["valve_gain_scale"]["values"])) == (
        0.3,
        3.0,
    )
    assert (
        a["extra_delay_samples"]["values"][0] == 0 and a["extra_delay_samples"]["values"][-1] == 5
    )
    assert robustness._setting("extra_delay_samples", 2) == {"plant.io_latency_samples": 3}
    noise = robustness._setting("position_noise_um", 50.0)["plant.position_noise_m"]
    assert noise == pytest.approx(50e-6)
    assert max(a["dead_band_v"]["values"]) == 0.2


def test_a_short_envelope_runs_renders_and_plots(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    original = robustness.experiment_params

    def short(experiment: str, controller: str, gains: Any, plant: Any) -> Any:
        return original(experiment, controller, gains, {**plant, "loop.duration_s": 0.03})

    monkeypatch.setattr(robustness, "experiment_params", short)
    env = robustness.run_envelope({}, Engine())
    assert set(env["axes"]) == set(robustness.AXES)
    per = env["axes"]["valve_gain_scale"]["controllers"]["gismc_ppc"]
    assert len(per["sine"]) == len(robustness.AXES["valve_gain_scale"]["values"])
    page = "\n".join(robustness.render(env))
    assert "valve bandwidth (Hz)" in page
    paths = robustness.plot_envelope(env, tmp_path)
    assert all(p.stat().st_size > 1000 for p in paths)


def _flags(extra: dict[str, Any]) -> np.ndarray:
    params = from_mapping(
        {
            "preset": "bench",
            "controller.name": "gismc_ppc",
            "loop.duration_s": 4.0,
            **load_tuned_gains().get("gismc_ppc", {}),
            **extra,
        }
    )
    return run_closed_loop(params).series["flags"].astype(np.int64)


def test_innovation_check_is_quiet_on_the_model_and_raised_by_a_slow_valve() -> None:
    nominal = _flags({})
    assert not np.any(nominal & FLAG_MODEL_MISMATCH)
    noisy = _flags({"plant.position_noise_m": 20e-6})  # noise alone: not a model error
    assert not np.any(noisy & FLAG_MODEL_MISMATCH)
    slow = _flags({"plant.spool_natural_frequency_hz": 30.0})  # the model says 60 Hz
    assert np.mean((slow & FLAG_MODEL_MISMATCH) > 0) > 0.2


def test_white_noise_correlation_of_the_innovation_matches_a_simulation() -> None:
    from elhs_core.controllers.gismc_ppc import GismcGains, GismcLaw
    from elhs_core.model import ModelParams

    law = GismcLaw(ModelParams(), GismcGains(observer_bandwidth_rad_s=1000.0), 1e-3)
    rng = np.random.default_rng(1)
    e = d = 0.0
    nus = []
    for v in rng.normal(0.0, 1.0, 200000):
        nu = e + 1e-3 * d + v
        e, d = e + 1e-3 * d - law._l1 * nu, d - law._l2 * nu
        nus.append(nu)
    x = np.array(nus)
    measured = float(np.mean(x[1:] * x[:-1]) / np.mean(x * x))
    assert law.innovation_correlation_white == pytest.approx(measured, abs=0.01)
