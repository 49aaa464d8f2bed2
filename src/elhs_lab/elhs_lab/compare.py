"""``make compare``: every controller on every experiment, with both gain sets.

Writes ``results/compare.json`` (tuned gains), ``results/compare_paper.json``
(Table 2 gains), ``docs/results.md`` (both tables beside the paper's Table 4) and
``docs/figures/compare_<experiment>.png`` (tuned gains). A diverged run is
reported with ``"diverged": true`` and its metrics up to where it stopped.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from elhs_core.runner import RunResult, run_closed_loop
from elhs_lab.experiments import (
    COMPARED,
    EXPERIMENTS,
    TUNED_GAINS_FILE,
    experiment_params,
    load_tuned_gains,
)

__all__ = [
    "ABLATIONS",
    "PAPER_TABLE_4",
    "ROBUSTNESS_PLANTS",
    "render_results",
    "run_ablation",
    "run_comparison",
    "run_one",
    "run_robustness",
]

# The tuned gains on simulated cylinders that differ from the nominal model.
ROBUSTNESS_PLANTS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "valve gain -20 %": {"plant.valve_gain_scale": 0.8},
    "valve gain +20 %": {"plant.valve_gain_scale": 1.2},
    "bulk modulus -30 %": {"plant.bulk_modulus_scale": 0.7},
    "mass x3": {"plant.mass_scale": 3.0},
    "valve 40 Hz (model 60 Hz)": {"plant.spool_natural_frequency_hz": 40.0},
    "valve 90 Hz (model 60 Hz)": {"plant.spool_natural_frequency_hz": 90.0},
}
ROBUSTNESS_EXPERIMENTS = ("sine", "square")

# gismc_ppc with one of its changes undone at a time (tuned gains otherwise).
ABLATIONS: dict[str, dict[str, Any]] = {
    "gismc_ppc (all changes)": {},
    "without reference preview": {"controller.gismc_ppc.preview": False},
    "observer without the valve model": {"controller.gismc_ppc.observer_valve_model": False},
    "sign(s) instead of sig^0.5(s)": {"controller.gismc_ppc.reaching_exponent": 0.0},
    "without the integral term (kappa0 -> 0.01)": {"controller.gismc_ppc.kappa0": 0.01},
}

# Table 4 of the paper (mm); experiment 3 is the chirp / eq. 38 experiment.
PAPER_TABLE_4: dict[str, dict[str, tuple[float, float]]] = {
    "Exp. 1 (square)": {
        "pid": (1.094, 4.077),
        "pidff": (1.086, 3.730),
        "asmc": (1.114, 4.046),
        "bceso": (1.105, 3.981),
        "proposed": (0.324, 1.348),
    },
    "Exp. 2 (sine)": {
        "pid": (1.184, 2.728),
        "pidff": (1.116, 2.714),
        "asmc": (1.146, 2.589),
        "bceso": (1.145, 2.442),
        "proposed": (0.669, 1.958),
    },
    "Exp. 3 (chirp / eq. 38)": {
        "pid": (1.149, 3.265),
        "pidff": (1.118, 2.686),
        "asmc": (1.156, 3.824),
        "bceso": (1.137, 2.783),
        "proposed": (0.564, 1.785),
    },
}

KEYS = (
    "rmse_mm",
    "max_abs_error_mm",
    "rmse_true_mm",
    "max_abs_error_true_mm",
    "mean_abs_error_mm",
    "time_outside_ppf_s",
    "control_effort",
    "chattering",
    "diverged",
)


def score(result: RunResult) -> dict[str, Any]:
    """The JSON-ready metrics of one run (``KEYS``).

    ``rmse_mm`` and ``max_abs_error_mm`` are on the measured position, as a bench
    sees it (eq. 21); ``rmse_true_mm`` and ``max_abs_error_true_mm`` are on the
    simulator's true position, which no bench has: below the sensor's 7.6 um LSB
    and its noise the two differ.
    """
    full = result.metrics.as_dict_mm()
    s = result.series
    e_true = s["position_true_m"] - s["reference_m"]
    finite = e_true[np.isfinite(e_true)]
    full["rmse_true_mm"] = float(np.sqrt(np.mean(finite**2)) * 1e3) if finite.size else None
    full["max_abs_error_true_mm"] = float(np.max(np.abs(finite)) * 1e3) if finite.size else None
    return {k: full[k] for k in KEYS}


def run_one(
    experiment: str, controller: str, overrides: Mapping[str, Any] | None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Metrics (JSON-ready) and the series of one run."""
    result = run_closed_loop(experiment_params(experiment, controller, overrides))
    return score(result), result.series


def _job(args: tuple[str, str, str, dict[str, Any] | None]) -> tuple[str, str, str, Any, Any]:
    gain_set, experiment, controller, overrides = args
    metrics, series = run_one(experiment, controller, overrides)
    return gain_set, experiment, controller, metrics, series


def run_comparison(
    tuned: Mapping[str, Mapping[str, Any]],
    workers: int = 2,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[str, dict[str, dict[str, Any]]], dict[str, Any]]:
    """Results per gain set ``{"tuned"|"paper": {experiment: {controller: metrics}}}``
    and the tuned runs' series for the figures."""
    jobs = []
    for gain_set in ("tuned", "paper"):
        for experiment in EXPERIMENTS:
            for controller in COMPARED:
                overrides = dict(tuned.get(controller, {})) if gain_set == "tuned" else None
                jobs.append((gain_set, experiment, controller, overrides))
    results: dict[str, dict[str, dict[str, Any]]] = {
        g: {e: {} for e in EXPERIMENTS} for g in ("tuned", "paper")
    }
    series: dict[str, Any] = {e: {} for e in EXPERIMENTS}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, (gain_set, experiment, controller, metrics, s) in enumerate(pool.map(_job, jobs)):
            results[gain_set][experiment][controller] = metrics
            if gain_set == "tuned":
                series[experiment][controller] = s
            if progress is not None:
                mark = "diverged" if metrics["diverged"] else f"{metrics['rmse_mm']:.4f} mm"
                progress(
                    f"[{i + 1:2d}/{len(jobs)}] {gain_set:5s} {experiment:6s} {controller:16s} "
                    f"RMSE {mark}"
                )
    return results, series


def _robust_job(args: tuple[str, str, str, dict[str, Any] | None]) -> tuple[str, str, str, Any]:
    plant, experiment, controller, overrides = args
    result = run_closed_loop(
        experiment_params(experiment, controller, overrides, ROBUSTNESS_PLANTS[plant])
    )
    return plant, experiment, controller, score(result)


def run_robustness(
    tuned: Mapping[str, Mapping[str, Any]], workers: int = 2
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{plant: {experiment/controller: metrics}}`` with the tuned gains."""
    controllers = [c for c in COMPARED if c != "gismc_ppc_paper"]
    jobs = [
        (plant, e, c, dict(tuned.get(c, {})))
        for plant in ROBUSTNESS_PLANTS
        for e in ROBUSTNESS_EXPERIMENTS
        for c in controllers
    ]
    out: dict[str, dict[str, dict[str, Any]]] = {p: {} for p in ROBUSTNESS_PLANTS}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for plant, experiment, controller, metrics in pool.map(_robust_job, jobs):
            out[plant][f"{experiment}/{controller}"] = metrics
    return out


def _ablation_job(args: tuple[str, str, dict[str, Any]]) -> tuple[str, str, Any]:
    variant, experiment, overrides = args
    result = run_closed_loop(experiment_params(experiment, "gismc_ppc", overrides))
    return variant, experiment, score(result)


def run_ablation(
    tuned: Mapping[str, Mapping[str, Any]], workers: int = 2
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{variant: {experiment: metrics}}``: the measured effect of each change."""
    base = dict(tuned.get("gismc_ppc", {}))
    jobs = [(v, e, {**base, **o}) for v, o in ABLATIONS.items() for e in EXPERIMENTS]
    out: dict[str, dict[str, dict[str, Any]]] = {v: {} for v in ABLATIONS}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for variant, experiment, metrics in pool.map(_ablation_job, jobs):
            out[variant][experiment] = metrics
    return out


def _ablation_table(ablation: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> list[str]:
    lines = ["| variant | " + " | ".join(EXPERIMENTS) + " |", "|---|" + "---|" * len(EXPERIMENTS)]
    for variant, per in ablation.items():
        cells = []
        for e in EXPERIMENTS:
            m = per[e]
            cells.append(
                "div."
                if m["diverged"]
                else f"{m['rmse_mm']:.4f} / {m['max_abs_error_mm']:.3f} / {m['chattering']:.0f}"
            )
        lines.append(f"| {variant} | " + " | ".join(cells) + " |")
    return lines


def _robust_table(robust: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> list[str]:
    controllers = [c for c in COMPARED if c != "gismc_ppc_paper"]
    head = [f"{e} {c}" for e in ROBUSTNESS_EXPERIMENTS for c in controllers]
    lines = ["| plant | " + " | ".join(head) + " |", "|---|" + "---|" * len(head)]
    for plant, per in robust.items():
        cells = []
        for e in ROBUSTNESS_EXPERIMENTS:
            for c in controllers:
                m = per[f"{e}/{c}"]
                cells.append("div." if m["diverged"] else f"{m['rmse_mm']:.3f}")
        lines.append(f"| {plant} | " + " | ".join(cells) + " |")
    return lines


def _cell(metrics: Mapping[str, Any], key: str) -> str:
    value = metrics.get(key)
    if value is None:
        return "n/a"
    text = f"{value:.2f}" if key in ("time_outside_ppf_s", "chattering") else f"{value:.3f}"
    return text + (" (div.)" if metrics["diverged"] else "")


def _table(results: Mapping[str, Mapping[str, Any]]) -> list[str]:
    lines = ["| experiment | index | " + " | ".join(COMPARED) + " |"]
    lines.append("|---|---|" + "---|" * len(COMPARED))
    labels = {
        "rmse_mm": "RMSE (mm)",
        "max_abs_error_mm": "max abs e (mm)",
        "rmse_true_mm": "RMSE, true x (mm)",
        "max_abs_error_true_mm": "max abs e, true x (mm)",
        "time_outside_ppf_s": "outside PPF (s)",
        "control_effort": "RMS u (V)",
        "chattering": "TV of u (V)",
    }
    for experiment, per in results.items():
        for key, label in labels.items():
            cells = [_cell(per[c], key) for c in COMPARED]
            if key in ("rmse_mm", "max_abs_error_mm", "rmse_true_mm", "max_abs_error_true_mm"):
                finite = {
                    c: per[c][key]
                    for c in COMPARED
                    if per[c].get(key) is not None and not per[c]["diverged"]
                }
                if finite:
                    best = min(finite, key=lambda c: finite[c])
                    i = COMPARED.index(best)
                    cells[i] = f"**{cells[i]}**"
            lines.append(f"| {experiment} | {label} | " + " | ".join(cells) + " |")
    return lines


def render_results(
    results: Mapping[str, Mapping[str, Mapping[str, Any]]],
    tuned: Mapping[str, Mapping[str, Any]],
    wall_s: float,
    robust: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
    ablation: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
) -> str:
    out = [
        "# Comparison results",
        "",
        "Generated by `make compare` (`python -m elhs_lab.cli compare`); do not edit by hand.",
        f"The full comparison took {wall_s:.0f} s of wall time on this machine.",
        "The experiments, plant and gain sets are described in `docs/comparison.md`.",
        "Every run uses the `bench` plant with 1 um position noise, 16-bit",
        "quantisation and the external load, at 1 kHz control with a zero-order hold.",
        "Velocity and acceleration come from the differentiator and the observers.",
        "The best finite value in each row is in bold. `(div.)` marks a run that diverged:",
        "its error left +-50 mm or became non-finite, or, in the bench plant, the rod",
        "hit an end stop, and the run stopped there.",
        "",
        "## Tuned gains (`results/compare.json`)",
        "",
        "Every controller was tuned by the same method with the same budget",
        "(`make tune`, `elhs_lab/tuning.py`). `gismc_ppc_paper` is always the law and",
        "the gains as printed.",
        "",
        *_table(results["tuned"]),
        "",
        "## Table 2 gains (`results/compare_paper.json`)",
        "",
        "`gismc_ppc` has no Table 2 gains. It runs here with its documented defaults",
        "(the starting point of its tuning).",
        "",
        *_table(results["paper"]),
        "",
        "## The paper's Table 4 (hardware, mm)",
        "",
        "| experiment | index | PID | PIDFF | ASMC | BCESO | Proposed |",
        "|---|---|---|---|---|---|---|",
    ]
    for experiment, per in PAPER_TABLE_4.items():
        order = ("pid", "pidff", "asmc", "bceso", "proposed")
        out.append(
            f"| {experiment} | RMSE | " + " | ".join(f"{per[c][0]:.3f}" for c in order) + " |"
        )
        out.append(
            f"| {experiment} | MAE* | " + " | ".join(f"{per[c][1]:.3f}" for c in order) + " |"
        )
    out += [
        "",
        '*The paper\'s "MAE" is the maximum absolute error.',
        "",
        "## Tuned gain values (`config/tuned_gains.yaml`)",
        "",
    ]
    for controller, gains in tuned.items():
        shown = ", ".join(f"`{k}` = {v:.4g}" for k, v in gains.items())
        out.append(f"- {controller}: {shown}")
    if robust:
        out += [
            "",
            "## Robustness: the tuned gains on a cylinder unlike the model "
            "(`results/robustness.json`)",
            "",
            "The controllers keep their nominal model (Table 1, 60 Hz valve). The simulated",
            "cylinder changes as the row says. The cells give RMSE in mm, or `div.`.",
            "",
            *_robust_table(robust),
        ]
    if ablation:
        out += [
            "",
            "## What each change of gismc_ppc does (`results/ablation.json`)",
            "",
            "gismc_ppc with one change undone at a time (tuned gains otherwise). The cells",
            "give RMSE (mm) / max |e| (mm) / total variation of u (V). The velocity-level",
            "model and the dimensionless surface cannot be undone on their own: undoing",
            "both gives back the printed law, `gismc_ppc_paper`, which diverges.",
            "",
            *_ablation_table(ablation),
        ]
    out += ["", "## Figures (tuned gains)", ""]
    for experiment in results["tuned"]:
        out.append(f"![{experiment}](figures/compare_{experiment}.png)")
    out.append("")
    return "\n".join(out)


def main_compare(
    results_dir: Path,
    docs_dir: Path,
    tuned_file: Path = TUNED_GAINS_FILE,
    workers: int = 2,
) -> dict[str, Any]:
    from elhs_lab.plot import plot_runs

    tuned = load_tuned_gains(tuned_file)
    if not tuned:
        print(f"compare: {tuned_file} not found: the tuned table uses the published gains")
    start = time.perf_counter()
    results, series = run_comparison(tuned, workers=workers, progress=print)
    print("compare: robustness of the tuned gains on mismatched plants")
    robust = run_robustness(tuned, workers=workers)
    print("compare: gismc_ppc with each of its changes undone")
    ablation = run_ablation(tuned, workers=workers)
    wall = time.perf_counter() - start
    results_dir.mkdir(parents=True, exist_ok=True)
    (results_dir / "compare.json").write_text(json.dumps(results["tuned"], indent=2) + "\n")
    (results_dir / "compare_paper.json").write_text(json.dumps(results["paper"], indent=2) + "\n")
    (results_dir / "robustness.json").write_text(json.dumps(robust, indent=2) + "\n")
    (results_dir / "ablation.json").write_text(json.dumps(ablation, indent=2) + "\n")
    figures = docs_dir / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    for experiment, runs in series.items():
        plot_runs(
            [(c, runs[c]) for c in COMPARED],
            figures / f"compare_{experiment}.png",
            f"{experiment}: bench plant, tuned gains",
        )
    (docs_dir / "results.md").write_text(render_results(results, tuned, wall, robust, ablation))
    print(f"compare: wrote {results_dir}/compare.json, compare_paper.json, {docs_dir}/results.md")
    return results
