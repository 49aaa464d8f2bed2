"""The fit on simulator bags of a plant the fit is not told: accuracy, fit %, outputs."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
import yaml

from elhs_core.paramfile import load_params_file
from elhs_core.params import from_mapping, preset
from elhs_core.runner import run_closed_loop
from elhs_lab.identification.data import load_bag
from elhs_lab.identification.fit import write_outputs
from elhs_lab.identification.model import (
    DEFAULT_FIT,
    fit_percent,
    segments,
    simulate,
    simulation_params,
)
from elhs_lab.perf.identification import truth

if TYPE_CHECKING:
    from conftest import Fitted


def _errors(f: Fitted) -> dict[str, float]:
    true = truth(f.ident.keys)
    return {k: abs(v / true[k] - 1.0) for k, v in zip(f.ident.keys, f.ident.theta, strict=True)}


def test_noiseless_estimates_within_half_a_percent(noiseless: Fitted) -> None:
    assert noiseless.ident.keys == list(DEFAULT_FIT)
    errors = _errors(noiseless)
    assert max(errors.values()) < 0.005, errors
    # the prior was far off: the data, not the start, gave these
    prior = dict(zip(noiseless.ident.keys, noiseless.ident.prior, strict=True))
    assert abs(prior["valve_hz"] / truth(["valve_hz"])["valve_hz"] - 1.0) > 0.5


def test_bench_noise_estimates_within_five_percent(noisy: Fitted) -> None:
    errors = _errors(noisy)
    assert max(errors.values()) < 0.05, errors


@pytest.mark.parametrize("which", ["noiseless", "noisy"])
def test_validation_fit_of_the_position(which: str, request: pytest.FixtureRequest) -> None:
    f: Fitted = request.getfixturevalue(which)
    assert f.ident.fit_validation[0] >= 95.0
    assert f.ident.fit_validation_free_run[0] >= 95.0
    if which == "noiseless":  # without noise the pressures fit too
        assert min(f.ident.fit_validation) >= 95.0


def test_uncertainty_and_correlations(noisy: Fitted) -> None:
    ident = noisy.ident
    assert np.all(ident.se > 0) and np.all(np.isfinite(ident.se))
    assert np.allclose(np.diag(ident.corr), 1.0)
    assert np.allclose(ident.corr, ident.corr.T)
    # every truth inside 5 standard errors (the SEs take the residuals as white)
    true = truth(ident.keys)
    z = [(v - true[k]) / s for k, v, s in zip(ident.keys, ident.theta, ident.se, strict=True)]
    assert max(abs(x) for x in z) < 5.0, z


def test_outputs_load_where_the_preset_loads(noisy: Fitted, tmp_path: Path) -> None:
    paths = write_outputs(noisy.ident, tmp_path)
    doc = yaml.safe_load(paths["json"].read_text())
    assert {e["key"] for e in doc["estimates"]} == set(DEFAULT_FIT)
    assert set(doc["fit_pct"]) == {"estimation", "validation", "validation_free_run"}
    html = paths["report"].read_text()
    assert "Estimates against the parameter file" in html and "data:image/png;base64," in html
    mapping = load_params_file(paths["params"])
    params = from_mapping(mapping, complete=True)  # a complete parameter file
    est = dict(zip(noisy.ident.keys, noisy.ident.theta, strict=True))
    assert params.model.valve_gain_m3_s_v_sqrt_pa == pytest.approx(est["flow_gain"])
    assert params.plant.valve_gain_scale == 1.0 and params.plant.bulk_modulus_scale == 1.0
    # gismc_ppc's valve model and the simulated spool: the same estimate
    g = params.controller.gismc_ppc
    assert g.valve_bandwidth_hz == params.plant.spool_natural_frequency_hz == est["valve_hz"]
    assert g.valve_damping == params.plant.spool_damping_ratio == est["valve_damping"]
    # make sim with it, gismc_ppc on the identified model
    run = run_closed_loop(from_mapping({**mapping, "loop.duration_s": 0.5}))
    assert not run.metrics.diverged


def test_a_held_out_part_starts_with_the_valve_where_it_was(bags: dict[str, Path]) -> None:
    """The last quarter of a record, simulated in free run with the true parameters: it
    fits because its lead-in (the commands before it) brings the valve's electronics and
    spool to where they were; started from rest, its first segment is off."""
    data, _ = load_bag(bags["noiseless"])
    cut = round(0.75 * data.n)
    keys = list(DEFAULT_FIT)
    true = truth(keys)
    sim = simulation_params(preset("bench"), keys, [true[k] for k in keys])
    fits = {}
    for lead_s in (0.5, 0.0):
        part = data.part(cut, data.n, "last 1/4", lead_s=lead_s)
        assert part.u_lead_v.size == round(lead_s / data.dt_s)
        y_hat = simulate(sim, part, segments(part, part.duration_s))
        fits[lead_s] = fit_percent(part.outputs, y_hat)[0]
    assert fits[0.5] >= 99.5, fits
    assert fits[0.5] > fits[0.0], fits
