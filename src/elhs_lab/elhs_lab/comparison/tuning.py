"""The one tuning method used for every compared controller (``make tune``).

Same method, budget and search-space policy for pid, pidff, asmc, bceso and
gismc_ppc (docs/comparison.md):

* **Search space**: the tuned gains of :data:`TUNABLE`, each over the documented
  log-uniform range of :data:`BOUNDS` (about three decades, bracketing both the
  published value and the gain's physical scale). No search starts from the
  published gains or from gismc_ppc's hand-chosen defaults.
* **Global stage**: a Latin hypercube of ``GLOBAL_PER_DIM`` points per tuned gain
  (scipy.stats.qmc, seeded), in log space, all evaluated at once (in parallel).
* **Local stage**: Nelder-Mead in log space from the best point of the global
  stage, initial steps of a tenth of each range, restarted from its best point with
  half the steps whenever it converges, until the budget is spent. Points outside
  the bounds are evaluated at the nearest bound.
* **Budget**: ``budget`` closed-loop evaluations per controller, the global stage
  included. The method's sequence of evaluations does not depend on the budget, so
  a run with budget B is exactly the first B evaluations of a run with budget 2B;
  ``best_cost_at_half_budget`` of a 2B run is therefore the rerun at half budget,
  and the convergence check (2B improving no controller by more than 2 %) needs no
  second search.
* **Configuration**: each controller in its best honest configuration
  (:data:`CONFIGURATION`): BCESO's EDO computes h from its own estimates
  (``observer.h_source = observer``, 10 sub-steps); with the differentiator's
  velocity it diverges within 10 ms on the bench plant whatever its gains.

The cost is the mean over the four experiments, each shortened to half its length
(``COST_SCALE``: 6, 6, 5 and 5 s, so that ``make tune`` fits in minutes on two
cores), and two plants of RMSE + max |e| / 4 + 0.002 mm per V/s of command total
variation (chattering). Without the chattering term the search drove
``gismc_ppc``'s observer to a deadbeat design whose valve command moved 7 times
more than the PID's for a few micrometres of RMSE. The plants are the nominal
bench plant and a "margin" plant whose valve gain is 20 % higher, whose mass is
1.5 times larger and whose valve bandwidth is 45 Hz instead of 60 Hz: without it
the search drove every controller to the edge of stability. The margin is relative to
the plant tuned on: ``make tune PARAMS=identified.yaml`` tunes on the rig of that file
(:func:`rig_entries`: its model and plant sections and gismc_ppc's valve model) and its
margin plant. The runs use the
tuning noise seed (``plant.noise_seed = 2``; the comparison uses seed 1). A
diverged run costs 1000 mm, plus more the earlier it diverged.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml
from scipy.optimize import minimize
from scipy.stats import qmc

from elhs_core.params import SuiteParams, flatten, from_mapping, preset, to_mapping
from elhs_core.runner import run_closed_loop
from elhs_lab.comparison.experiments import EXPERIMENTS, experiment_params
from elhs_lab.comparison.parallel import Engine

__all__ = [
    "BOUNDS",
    "CONFIGURATION",
    "COST_SCALE",
    "TUNABLE",
    "TuningResult",
    "evaluate",
    "plants",
    "rig_entries",
    "start_values",
    "tune",
    "tune_all",
    "tuning_jobs",
    "write_tuning",
]

TUNING_SEED = 2
SEARCH_SEED = 9
DIVERGED_COST_MM = 1000.0
REFUSED_COST_MM = 10 * DIVERGED_COST_MM
CHATTER_COST_MM_PER_V_S = 0.002
COST_SCALE = 0.5
GLOBAL_PER_DIM = 10
# the margin plant, relative to the plant tuned on (the bench preset's: 1.2, 1.5, 45 Hz)
MARGIN_FACTORS = {
    "plant.valve_gain_scale": 1.2,
    "plant.mass_scale": 1.5,
    "plant.spool_natural_frequency_hz": 0.75,
}
# what ``make tune PARAMS=file`` takes from the file: the rig (model and plant sections,
# gismc_ppc's valve model), not its gains, trajectory, loop or noise seed
RIG_SECTIONS = ("model.", "plant.")
RIG_KEYS = ("controller.gismc_ppc.valve_bandwidth_hz", "controller.gismc_ppc.valve_damping")


def rig_entries(params: SuiteParams) -> dict[str, Any]:
    """The entries of a parameter set that describe the rig (``make tune PARAMS=``)."""
    flat = flatten(to_mapping(params))
    return {
        k: v
        for k, v in flat.items()
        if (k.startswith(RIG_SECTIONS) or k in RIG_KEYS) and k != "plant.noise_seed"
    }


def plants(rig: Mapping[str, Any] | None = None) -> tuple[Mapping[str, Any], ...]:
    """The two tuning plants: the rig (default the bench preset) and its margin plant."""
    rig = dict(rig or {})
    base = flatten(to_mapping(from_mapping({"preset": "bench", **rig})))
    margin = {k: f * float(base[k]) for k, f in MARGIN_FACTORS.items()}
    return (rig, {**rig, **margin})


# (low, high) of every tuned gain, SI units; searched log-uniformly
BOUNDS: dict[str, tuple[float, float]] = {
    # PID: loop gain kp * b (b ~ 0.32 m/s per V) from 10 to 1e4 1/s
    "controller.pid.kp": (30.0, 3.0e4),
    "controller.pid.ki": (1.0, 1.0e5),
    "controller.pid.kd": (1.0e-5, 3.0),
    "controller.pidff.kp": (30.0, 3.0e4),
    "controller.pidff.ki": (1.0, 1.0e5),
    "controller.pidff.kd": (1.0e-5, 3.0),
    # the flow feed-forward is 3.1 V s/m, Table 2 says 60
    "controller.pidff.kv": (0.1, 100.0),
    "controller.asmc.k1": (0.05, 50.0),
    "controller.asmc.ks": (0.01, 3000.0),
    "controller.asmc.k3": (1.0, 3000.0),
    "controller.asmc.lam": (0.3, 300.0),
    "controller.bceso.k1": (1.0, 1000.0),
    "controller.bceso.k2": (1.0, 1000.0),
    "controller.bceso.k3": (1.0, 1000.0),
    "observer.l1": (4.0, 4000.0),
    "controller.gismc_ppc.kappa0": (0.3, 300.0),
    "controller.gismc_ppc.kappa1": (0.01, 100.0),
    "controller.gismc_ppc.kappa2": (3.0, 3000.0),
    "controller.gismc_ppc.observer_bandwidth_rad_s": (3.0, 3000.0),
}

# fixed settings of a controller's best honest configuration (not searched)
CONFIGURATION: dict[str, dict[str, Any]] = {
    "bceso": {"observer.h_source": "observer", "observer.substeps": 10},
}


def _tunable() -> dict[str, tuple[str, ...]]:
    return {
        "pid": ("controller.pid.kp", "controller.pid.ki", "controller.pid.kd"),
        "pidff": (
            "controller.pidff.kp",
            "controller.pidff.ki",
            "controller.pidff.kd",
            "controller.pidff.kv",
        ),
        "asmc": (
            "controller.asmc.k1",
            "controller.asmc.ks",
            "controller.asmc.k3",
            "controller.asmc.lam",
        ),
        "bceso": (
            "controller.bceso.k1",
            "controller.bceso.k2",
            "controller.bceso.k3",
            "observer.l1",
        ),
        "gismc_ppc": (
            "controller.gismc_ppc.kappa0",
            "controller.gismc_ppc.kappa1",
            "controller.gismc_ppc.kappa2",
            "controller.gismc_ppc.observer_bandwidth_rad_s",
        ),
    }


TUNABLE: dict[str, tuple[str, ...]] = _tunable()


def start_values(controller: str) -> dict[str, float]:
    """The published gains (Table 2; gismc_ppc's defaults): reported, not searched from."""
    defaults = preset("bench")
    out: dict[str, float] = {}
    for name in TUNABLE[controller]:
        obj: Any = defaults
        for part in name.split("."):
            obj = getattr(obj, part)
        out[name] = float(obj)
    return out


def _runs(
    scale: float, rig: Mapping[str, Any] | None = None
) -> list[tuple[str, Mapping[str, Any], float]]:
    return [
        (e, plant, EXPERIMENTS[e]["loop.duration_s"] * scale)
        for e in EXPERIMENTS
        for plant in plants(rig)
    ]


def run_cost(args: tuple[str, Mapping[str, Any], str, Mapping[str, Any], float, int]) -> float:
    """The cost (mm) of one run: one experiment on one plant with one gain set."""
    controller, gains, experiment, plant, duration, seed = args
    try:
        params = experiment_params(
            experiment,
            controller,
            {**CONFIGURATION.get(controller, {}), **gains},
            {"plant.noise_seed": seed, "loop.duration_s": duration, **plant},
        )
    except ValueError:  # a gain the schema refuses (e.g. out of its range)
        return REFUSED_COST_MM
    result = run_closed_loop(params)
    m = result.metrics
    if m.diverged or not math.isfinite(m.rmse_m):
        done = len(result.series["t_s"]) / (duration * params.loop.rate_hz)
        return DIVERGED_COST_MM * (2.0 - done)
    chatter = CHATTER_COST_MM_PER_V_S * m.chattering_v / max(m.duration_s, 1e-9)
    return float(m.rmse_m * 1e3 + 0.25 * m.max_abs_error_m * 1e3 + chatter)


def tuning_jobs(
    controller: str,
    gains: Mapping[str, float],
    seed: int,
    scale: float,
    rig: Mapping[str, Any] | None = None,
) -> list[tuple[str, Mapping[str, Any], str, Mapping[str, Any], float, int]]:
    return [(controller, dict(gains), e, p, d, seed) for e, p, d in _runs(scale, rig)]


def evaluate(
    controller: str,
    gains: Mapping[str, float],
    seed: int = TUNING_SEED,
    scale: float = 1.0,
    engine: Engine | None = None,
    rig: Mapping[str, Any] | None = None,
) -> float:
    """Tuning cost of one gain set (mm): the mean of :func:`run_cost` over the
    experiments and plants. ``scale`` shortens the runs (the tuner uses
    ``COST_SCALE``); ``rig``: the plant's entries (:func:`rig_entries`), default the
    bench preset's."""
    return evaluate_many(controller, [gains], seed, scale, engine, rig)[0]


def evaluate_many(
    controller: str,
    gain_sets: Sequence[Mapping[str, float]],
    seed: int = TUNING_SEED,
    scale: float = 1.0,
    engine: Engine | None = None,
    rig: Mapping[str, Any] | None = None,
) -> list[float]:
    """:func:`evaluate` of several gain sets, every run submitted at once."""
    jobs = [job for gains in gain_sets for job in tuning_jobs(controller, gains, seed, scale, rig)]
    costs = (engine or Engine()).map(run_cost, jobs)
    n = len(_runs(scale, rig))
    # summed in a fixed order: the same float result on any engine
    return [sum(costs[i * n : (i + 1) * n]) / n for i in range(len(gain_sets))]


@dataclass
class TuningResult:
    controller: str
    start: dict[str, float]
    gains: dict[str, float]
    start_cost_mm: float  # the published gains' cost (reported for reference)
    cost_mm: float
    evaluations: int
    seed: int = SEARCH_SEED
    history: list[float] = field(default_factory=list)  # cost of each evaluation, in order

    def best_after(self, evaluations: int) -> float:
        """The best cost found in the first ``evaluations`` evaluations."""
        return min(self.history[:evaluations]) if self.history else math.inf


class _BudgetSpentError(Exception):
    pass


def tune(
    controller: str,
    budget: int = 120,
    scale: float = COST_SCALE,
    progress: Callable[[str], None] | None = None,
    engine: Engine | None = None,
    seed: int = SEARCH_SEED,
    global_per_dim: int = GLOBAL_PER_DIM,
    rig: Mapping[str, Any] | None = None,
) -> TuningResult:
    """Latin hypercube, then Nelder-Mead with restarts, ``budget`` evaluations."""
    names: Sequence[str] = TUNABLE[controller]
    lo = np.log(np.array([BOUNDS[n][0] for n in names]))
    hi = np.log(np.array([BOUNDS[n][1] for n in names]))
    dim = len(names)
    history: list[float] = []
    points: list[npt.NDArray[np.float64]] = []
    cache: dict[tuple[float, ...], float] = {}

    def gains_of(logx: npt.NDArray[np.float64]) -> dict[str, float]:
        return dict(zip(names, np.exp(np.clip(logx, lo, hi)).tolist(), strict=True))

    def record(logx: npt.NDArray[np.float64], value: float) -> None:
        if history and value < min(history) and progress is not None:
            progress(f"{controller}: eval {len(history) + 1:3d} cost {value:9.4f} mm")
        history.append(value)
        points.append(np.clip(logx, lo, hi))

    # global stage: one batch, evaluated in parallel
    offset = sum(map(ord, controller))  # a stream of its own per controller
    sample = qmc.LatinHypercube(d=dim, seed=seed * 1000 + offset).random(global_per_dim * dim)
    starts = [lo + u * (hi - lo) for u in sample][:budget]
    values = evaluate_many(
        controller, [gains_of(x) for x in starts], scale=scale, engine=engine, rig=rig
    )
    for x, value in zip(starts, values, strict=True):
        cache[tuple(np.clip(x, lo, hi).tolist())] = value
        record(x, value)

    def cost(logx: npt.NDArray[np.float64]) -> float:
        key = tuple(np.clip(logx, lo, hi).tolist())
        if key in cache:
            return cache[key]
        if len(history) >= budget:
            raise _BudgetSpentError
        value = evaluate(controller, gains_of(logx), scale=scale, engine=engine, rig=rig)
        cache[key] = value
        record(logx, value)
        return value

    # local stage: Nelder-Mead from the best point, restarted with half the steps
    step = 0.1 * (hi - lo)
    while len(history) < budget:
        best = points[int(np.argmin(history))]
        simplex = np.array([best] + [best + np.eye(dim)[i] * step[i] for i in range(dim)])
        try:
            minimize(
                cost,
                best,
                method="Nelder-Mead",
                options={
                    "maxfev": 10 * budget,
                    "initial_simplex": simplex,
                    "xatol": 1e-3,
                    "fatol": 1e-5,
                },
            )
        except _BudgetSpentError:
            break
        step = 0.5 * step
        if float(np.max(step)) < 1e-4:
            step = 0.1 * (hi - lo)  # converged to the point: start wide again
    i = int(np.argmin(history))
    start = start_values(controller)
    published = evaluate(controller, start, scale=scale, engine=engine, rig=rig)
    return TuningResult(
        controller,
        start,
        gains_of(points[i]),
        published,
        history[i],
        len(history),
        seed,
        history,
    )


def tune_all(
    controllers: Sequence[str],
    budget: int,
    engine: Engine,
    scale: float = COST_SCALE,
    progress: Callable[[str], None] | None = None,
    seed: int = SEARCH_SEED,
    rig: Mapping[str, Any] | None = None,
) -> dict[str, TuningResult]:
    """Every controller's search at once, each a sequential stream of evaluations
    submitted to ``engine`` (threads here only wait for it); serial engine: one by one."""
    lock = threading.Lock()

    def say(text: str) -> None:
        if progress is not None:
            with lock:
                progress(text)

    def one(name: str) -> TuningResult:
        return tune(name, budget, scale, say, engine, seed, rig=rig)

    if engine.client is None:
        return {n: one(n) for n in controllers}
    with ThreadPoolExecutor(max_workers=len(controllers)) as pool:
        futures = {n: pool.submit(one, n) for n in controllers}
        return {n: f.result() for n, f in futures.items()}


def write_tuning(
    results: Mapping[str, TuningResult],
    budget: int,
    gains_file: Path,
    results_dir: Path,
    docs_dir: Path,
) -> dict[str, Any]:
    """``config/tuned_gains.yaml``, ``results/tuning.json`` and the convergence figure.

    ``budget`` is B: the searches ran 2B evaluations; ``best_cost_at_half_budget``
    is the best of the first B (the run at budget B), ``improvement_pct`` what the
    second B gained.
    """
    previous: dict[str, Any] = {}
    if gains_file.exists():
        previous = (yaml.safe_load(gains_file.read_text()) or {}).get("gains", {})
    gains = {
        **previous,
        **{n: {**CONFIGURATION.get(n, {}), **r.gains} for n, r in results.items()},
    }
    report: dict[str, Any] = {}
    for n, r in results.items():
        half = r.best_after(budget)
        report[n] = {
            "best_cost": r.cost_mm,
            "evaluations": r.evaluations,
            "best_cost_at_half_budget": half,
            "improvement_pct": (half - r.cost_mm) / r.cost_mm * 100.0,
            "seed": r.seed,
            "published_gains_cost": r.start_cost_mm,
            "gains": r.gains,
            "bounds": {k: list(BOUNDS[k]) for k in TUNABLE[n]},
            "configuration": CONFIGURATION.get(n, {}),
            "history": r.history,
        }
    summary = {
        "method": "latin-hypercube + nelder-mead (log space)",
        "global_points_per_gain": GLOBAL_PER_DIM,
        "budget": 2 * budget,
        "half_budget": budget,
        "cost_scale": COST_SCALE,
        "noise_seed": TUNING_SEED,
        "converged": all(v["improvement_pct"] <= 2.0 for v in report.values()),
        "controllers": report,
    }
    header = (
        "# Tuned gains of the compared controllers, written by `make tune`\n"
        "# (elhs_lab.comparison.tuning: Latin hypercube over documented bounds, then Nelder-Mead,\n"
        f"# the same budget for every controller, noise seed {TUNING_SEED}; convergence in\n"
        "# results/tuning.json).\n"
    )
    brief = {
        n: {k: v for k, v in r.items() if k not in ("history", "gains", "bounds")}
        for n, r in report.items()
    }
    body = {"method": summary["method"], "budget": 2 * budget, "gains": gains, "report": brief}
    gains_file.write_text(header + yaml.safe_dump(body, sort_keys=True))
    results_dir.mkdir(parents=True, exist_ok=True)
    (results_dir / "tuning.json").write_text(json.dumps(summary, indent=2) + "\n")
    _plot_convergence(results, budget, docs_dir / "figures" / "tuning.png")
    return summary


def _plot_convergence(results: Mapping[str, TuningResult], budget: int, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 5))
    for n, r in results.items():
        best = np.minimum.accumulate(np.array(r.history))
        ax.semilogy(np.arange(1, len(best) + 1), best, label=f"{n} ({r.cost_mm:.4f} mm)")
    ax.axvline(budget, color="k", ls=":", lw=1, label=f"half budget ({budget})")
    ax.axvline(GLOBAL_PER_DIM * 4, color="grey", ls="--", lw=0.8, label="end of the LHS (4 gains)")
    ax.set_xlabel("closed-loop evaluations")
    ax.set_ylabel("best cost so far (mm)")
    ax.set_title("make tune: convergence (same method and budget for every controller)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
