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
from pathlib import Path
from typing import Any

import numpy as np

from elhs_core.runner import RunResult, run_closed_loop
from elhs_lab.comparison import robustness
from elhs_lab.comparison.experiments import (
    COMPARED,
    EXPERIMENTS,
    TUNED_GAINS_FILE,
    experiment_params,
    load_tuned_gains,
)
from elhs_lab.comparison.parallel import Engine, engine

__all__ = [
    "ABLATIONS",
    "PAPER_TABLE_4",
    "main_compare",
    "render_results",
    "run_ablation",
    "run_comparison",
    "run_one",
]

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
    engine: Engine,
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
    for i, (gain_set, experiment, controller, metrics, s) in enumerate(engine.map(_job, jobs)):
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


def _ablation_job(args: tuple[str, str, dict[str, Any]]) -> tuple[str, str, Any]:
    variant, experiment, overrides = args
    result = run_closed_loop(experiment_params(experiment, "gismc_ppc", overrides))
    return variant, experiment, score(result)


def run_ablation(
    tuned: Mapping[str, Mapping[str, Any]], engine: Engine
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{variant: {experiment: metrics}}``: the measured effect of each change."""
    base = dict(tuned.get("gismc_ppc", {}))
    jobs = [(v, e, {**base, **o}) for v, o in ABLATIONS.items() for e in EXPERIMENTS]
    out: dict[str, dict[str, dict[str, Any]]] = {v: {} for v in ABLATIONS}
    for variant, experiment, metrics in engine.map(_ablation_job, jobs):
        out[variant][experiment] = metrics
    return out


NULL_REGION_OFF = {
    "plant.valve_null": False,
    "plant.dac_bits": 0,
    "plant.io_latency_samples": 0,
}


def _null_job(args: tuple[str, str, dict[str, Any]]) -> tuple[str, str, Any]:
    experiment, controller, overrides = args
    result = run_closed_loop(experiment_params(experiment, controller, overrides, NULL_REGION_OFF))
    return experiment, controller, score(result)


def run_null_region_effect(
    tuned: Mapping[str, Mapping[str, Any]], engine: Engine
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{experiment: {controller: metrics}}`` of the tuned gains on the bench plant
    without its null region, DAC and I/O latency (their effect: docs/comparison.md)."""
    controllers = [c for c in COMPARED if c != "gismc_ppc_paper"]
    jobs = [(e, c, dict(tuned.get(c, {}))) for e in EXPERIMENTS for c in controllers]
    out: dict[str, dict[str, dict[str, Any]]] = {e: {} for e in EXPERIMENTS}
    for experiment, controller, metrics in engine.map(_null_job, jobs):
        out[experiment][controller] = metrics
    return out


def _null_table(
    with_null: Mapping[str, Mapping[str, Any]], without: Mapping[str, Mapping[str, Any]]
) -> list[str]:
    controllers = [c for c in COMPARED if c != "gismc_ppc_paper"]
    lines = [
        "| experiment | " + " | ".join(controllers) + " |",
        "|---|" + "---|" * len(controllers),
    ]

    def cell(m: Mapping[str, Any]) -> str:
        return "div." if m["diverged"] else f"{m['rmse_mm']:.4f}"

    for e, per in without.items():
        cells = [f"{cell(per[c])} -> {cell(with_null[e][c])}" for c in controllers]
        lines.append(f"| {e} | " + " | ".join(cells) + " |")
    return lines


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


def _tuning_table(tuning: Mapping[str, Any] | None) -> list[str]:
    if not tuning:
        return []
    half = tuning["half_budget"]
    lines = [
        "",
        f"### Convergence of the tuning (`results/tuning.json`, seed "
        f"{next(iter(tuning['controllers'].values()))['seed']})",
        "",
        f"Best tuning cost (mm) after {half} and after {tuning['budget']} evaluations; "
        "the tuning counts as converged when the second half gains at most 2 %.",
        "",
        f"| controller | published gains | best at {half} | best at {tuning['budget']} "
        "| gain of the second half |",
        "|---|---|---|---|---|",
    ]
    for c, r in tuning["controllers"].items():
        lines.append(
            f"| {c} | {r['published_gains_cost']:.4g} | {r['best_cost_at_half_budget']:.4f} "
            f"| {r['best_cost']:.4f} | {r['improvement_pct']:.2f} % |"
        )
    verdict = "converged" if tuning["converged"] else "NOT converged (see docs/comparison.md)"
    lines += ["", f"Tuning {verdict}.", "", "![tuning convergence](figures/tuning.png)"]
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
    robust: Mapping[str, Any] | None = None,
    ablation: Mapping[str, Mapping[str, Mapping[str, Any]]] | None = None,
    tuning: Mapping[str, Any] | None = None,
    null_off: Mapping[str, Mapping[str, Any]] | None = None,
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
        "(`make tune`, `elhs_lab/comparison/tuning.py`). `gismc_ppc_paper` is always the law and",
        "the gains as printed.",
        "",
        *_table(results["tuned"]),
        *_tuning_table(tuning),
        "",
        "## Table 2 gains (`results/compare_paper.json`)",
        "",
        "`gismc_ppc` has no Table 2 gains. It runs here with its documented defaults",
        "(`config/bench.yaml`; the tuning does not start from them).",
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
        shown = ", ".join(
            f"`{k}` = {v:.4g}" if isinstance(v, float) else f"`{k}` = {v}" for k, v in gains.items()
        )
        out.append(f"- {controller}: {shown}")
    if null_off:
        out += [
            "",
            "## The null region's effect (tuned gains, `results/null_region.json`)",
            "",
            "RMSE (mm) on the bench plant without its valve null region (overlap, threshold,",
            "hysteresis, null bias), DAC and I/O latency -> with them (the tables above).",
            "",
            *_null_table(results["tuned"], null_off),
        ]
    if robust:
        out += [
            "",
            "## Robustness envelope: the tuned gains on a cylinder unlike the model "
            "(`results/robustness.json`)",
            "",
            "The controllers keep their nominal model (Table 1, 60 Hz valve) and their tuned",
            "gains; the simulated bench cylinder changes along one axis at a time",
            "(`elhs_lab/comparison/robustness.py`).",
            "",
            *robustness.render(robust),
            "![robustness along each axis](figures/robustness_axes.png)",
            "",
            "![stability map, valve bandwidth x valve gain](figures/robustness_map.png)",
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
    workers: int | None = None,
) -> dict[str, Any]:
    from elhs_lab.analysis.plot import plot_runs

    tuned = load_tuned_gains(tuned_file)
    if not tuned:
        print(f"compare: {tuned_file} not found: the tuned table uses the published gains")
    start = time.perf_counter()
    with engine(workers) as eng:
        print(f"compare: {eng.description}")
        results, series = run_comparison(tuned, eng, progress=print)
        print("compare: robustness envelope of the tuned gains")
        robust = robustness.run_envelope(tuned, eng)
        print("compare: gismc_ppc with each of its changes undone")
        ablation = run_ablation(tuned, eng)
        print("compare: the tuned gains without the null region, DAC and latency")
        null_off = run_null_region_effect(tuned, eng)
    wall = time.perf_counter() - start
    results_dir.mkdir(parents=True, exist_ok=True)
    (results_dir / "compare.json").write_text(json.dumps(results["tuned"], indent=2) + "\n")
    (results_dir / "compare_paper.json").write_text(json.dumps(results["paper"], indent=2) + "\n")
    (results_dir / "robustness.json").write_text(json.dumps(robust, indent=2) + "\n")
    (results_dir / "ablation.json").write_text(json.dumps(ablation, indent=2) + "\n")
    (results_dir / "null_region.json").write_text(json.dumps(null_off, indent=2) + "\n")
    figures = docs_dir / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    robustness.plot_envelope(robust, figures)
    for experiment, runs in series.items():
        plot_runs(
            [(c, runs[c]) for c in COMPARED],
            figures / f"compare_{experiment}.png",
            f"{experiment}: bench plant, tuned gains",
        )
    tuning_file = results_dir / "tuning.json"
    tuning = json.loads(tuning_file.read_text()) if tuning_file.exists() else None
    (docs_dir / "results.md").write_text(
        render_results(results, tuned, wall, robust, ablation, tuning, null_off)
    )
    readme = docs_dir.parent / "README.md"
    if readme.exists():
        readme.write_text(with_headline(readme.read_text(), headline(results["tuned"])))
    print(f"compare: wrote {results_dir}/compare.json, compare_paper.json, {docs_dir}/results.md")
    return results


HEADLINE_BEGIN = "<!-- make compare: headline -->"
HEADLINE_END = "<!-- end of the headline -->"


def headline(tuned: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> str:
    """The measured gap, one sentence per experiment: gismc_ppc against the best tuned
    baseline (lowest RMSE among pid, pidff, asmc, bceso), both on the bench plant."""
    lines = []
    for experiment, runs in tuned.items():
        ours = runs["gismc_ppc"]
        baselines = {c: m for c, m in runs.items() if c in ("pid", "pidff", "asmc", "bceso")}
        finite = {c: m for c, m in baselines.items() if not m.get("diverged")}
        if not finite:
            continue
        best = min(finite, key=lambda c: float(finite[c]["rmse_mm"]))
        b = finite[best]
        ratio = float(b["rmse_mm"]) / float(ours["rmse_mm"])
        lines.append(
            f"- {experiment}: gismc_ppc {1e3 * float(ours['rmse_mm']):.1f} um RMSE / "
            f"{1e3 * float(ours['max_abs_error_mm']):.0f} um max against {best} "
            f"{1e3 * float(b['rmse_mm']):.1f} / {1e3 * float(b['max_abs_error_mm']):.0f} um "
            f"({ratio:.1f}x in RMSE)" + ("" if not ours.get("diverged") else "; gismc_ppc diverged")
        )
    return "\n".join(lines)


def with_headline(readme: str, text: str) -> str:
    """``readme`` with the text between the headline markers replaced (kept if absent)."""
    if HEADLINE_BEGIN not in readme or HEADLINE_END not in readme:
        return readme
    head, rest = readme.split(HEADLINE_BEGIN, 1)
    _, tail = rest.split(HEADLINE_END, 1)
    return f"{head}{HEADLINE_BEGIN}\n{text}\n{HEADLINE_END}{tail}"
