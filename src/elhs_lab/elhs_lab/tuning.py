"""The one tuning method used for every compared controller (``make tune``).

Each controller's tunable gains start at their published values (Table 2; for
``gismc_ppc``, its documented defaults) and are searched in log space by
Nelder-Mead with the same budget of closed-loop evaluations for every controller.
The cost is the mean over the four experiments and two plants of RMSE +
max |e| / 4 + 0.002 mm per V/s of command total variation (chattering). Without
the chattering term the search drove ``gismc_ppc``'s observer to a deadbeat
design whose valve command moved 7 times more than the PID's (155 V against
23 V of total variation over the 12 s sine) for a few micrometres of RMSE.
The plants are the nominal bench plant and a "margin" plant
whose valve gain is 20 % higher, whose mass is 1.5 times larger and whose valve
bandwidth is 45 Hz instead of 60 Hz. Without the margin plant, the search drove
every controller to the edge of stability (measured: +20 % valve gain then made
the tuned PID and PIDFF diverge). The runs use the tuning noise seed
(``plant.noise_seed = 2``; the comparison uses seed 1), so no controller is
tuned on the noise it is scored on. A diverged run costs 1000 mm, plus more the
earlier it diverged, so the search can climb out of unstable regions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from elhs_core.params import preset
from elhs_core.runner import run_closed_loop
from elhs_lab.experiments import EXPERIMENTS, experiment_params

__all__ = ["TUNABLE", "TuningResult", "evaluate", "tune"]

TUNING_SEED = 2
DIVERGED_COST_MM = 1000.0
CHATTER_COST_MM_PER_V_S = 0.002
MARGIN_PLANT = {
    "plant.valve_gain_scale": 1.2,
    "plant.mass_scale": 1.5,
    "plant.spool_natural_frequency_hz": 45.0,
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
    """The published gains the search starts from."""
    defaults = preset("bench")
    out: dict[str, float] = {}
    for name in TUNABLE[controller]:
        obj: Any = defaults
        for part in name.split("."):
            obj = getattr(obj, part)
        out[name] = float(obj)
    return out


def evaluate(
    controller: str, gains: Mapping[str, float], seed: int = TUNING_SEED, scale: float = 1.0
) -> float:
    """Tuning cost of one gain set (mm); ``scale`` shortens the runs (tests)."""
    total = 0.0
    runs = [(e, plant) for e in EXPERIMENTS for plant in ({}, MARGIN_PLANT)]
    for experiment, plant in runs:
        duration = EXPERIMENTS[experiment]["loop.duration_s"] * scale
        params = experiment_params(
            experiment,
            controller,
            gains,
            {"plant.noise_seed": seed, "loop.duration_s": duration, **plant},
        )
        result = run_closed_loop(params)
        m = result.metrics
        if m.diverged or not math.isfinite(m.rmse_m):
            done = len(result.series["t_s"]) / (duration * params.loop.rate_hz)
            total += DIVERGED_COST_MM * (2.0 - done)
        else:
            chatter = CHATTER_COST_MM_PER_V_S * m.chattering_v / max(m.duration_s, 1e-9)
            total += m.rmse_m * 1e3 + 0.25 * m.max_abs_error_m * 1e3 + chatter
    return total / len(runs)


@dataclass
class TuningResult:
    controller: str
    start: dict[str, float]
    gains: dict[str, float]
    start_cost_mm: float
    cost_mm: float
    evaluations: int


def tune(
    controller: str,
    budget: int = 80,
    scale: float = 1.0,
    progress: Callable[[str], None] | None = None,
) -> TuningResult:
    """Nelder-Mead in log space from the published gains, ``budget`` evaluations."""
    start = start_values(controller)
    names: Sequence[str] = list(start)
    x0 = np.log(np.array([start[n] for n in names]))
    count = 0
    best: tuple[float, npt.NDArray[np.float64]] = (math.inf, x0)

    def cost(logx: npt.NDArray[np.float64]) -> float:
        nonlocal count, best
        count += 1
        gains = dict(zip(names, np.exp(logx).tolist(), strict=True))
        try:
            value = evaluate(controller, gains, scale=scale)
        except ValueError:  # a gain the schema refuses (e.g. out of its range)
            value = 10 * DIVERGED_COST_MM
        if value < best[0]:
            best = (value, logx.copy())
            if progress is not None:
                progress(f"{controller}: eval {count:3d} cost {value:9.4f} mm")
        return value

    start_cost = cost(x0)
    simplex = [x0] + [x0 + np.eye(len(x0))[i] * math.log(2.0) for i in range(len(x0))]
    minimize(
        cost,
        x0,
        method="Nelder-Mead",
        options={
            "maxfev": budget - 1,
            "initial_simplex": np.array(simplex),
            "xatol": 1e-3,
            "fatol": 1e-4,
        },
    )
    gains = dict(zip(names, np.exp(best[1]).tolist(), strict=True))
    return TuningResult(controller, start, gains, start_cost, best[0], count)
