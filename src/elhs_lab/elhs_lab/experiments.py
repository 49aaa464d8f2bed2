"""The comparison's experiments (section IV, Table 4) and the gain sets.

Every experiment runs on the ``bench`` plant: two chambers, spool dynamics,
friction, the external load, 1 um position noise and 16-bit quantisation.
Control runs at 1 kHz with a zero-order hold, and velocity and acceleration come
from the differentiator and the observers, never from the true state.

``square`` is experiment 1 with a pre-filtered reference. Each 20 mm jump is a
0.25 s polynomial move with zero velocity, acceleration and jerk at its ends. The
paper's Table 4 maximum errors of 1.3-4 mm cannot come from an ideal 20 mm jump.
The PPF is not restarted at the jumps: every controller is scored against
rho(t) from t = 0.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from elhs_core.params import SuiteParams, from_mapping

__all__ = [
    "COMPARED",
    "EXPERIMENTS",
    "GAIN_SETS",
    "TUNED_GAINS_FILE",
    "experiment_params",
    "load_tuned_gains",
]

EXPERIMENTS: dict[str, dict[str, Any]] = {
    "square": {
        "trajectory.name": "square",
        "trajectory.period_s": 4.0,
        "trajectory.transition_s": 0.25,
        "loop.duration_s": 12.0,
    },
    "sine": {"trajectory.name": "sine", "loop.duration_s": 12.0},
    "eq38": {"trajectory.name": "eq38", "loop.duration_s": 10.0},
    "chirp": {
        "trajectory.name": "chirp",
        "trajectory.chirp_f0_hz": 0.5,
        "trajectory.chirp_f1_hz": 1.0,
        "trajectory.chirp_duration_s": 10.0,
        "loop.duration_s": 10.0,
    },
}

COMPARED = ("pid", "pidff", "asmc", "bceso", "gismc_ppc", "gismc_ppc_paper")
GAIN_SETS = ("tuned", "paper")
TUNED_GAINS_FILE = Path("config/tuned_gains.yaml")  # relative to the workspace root


def load_tuned_gains(path: Path = TUNED_GAINS_FILE) -> dict[str, dict[str, Any]]:
    """``{controller: {dotted parameter: value}}`` written by ``make tune``."""
    if not path.exists():
        return {}
    data = yaml.safe_load(path.read_text()) or {}
    gains = data.get("gains", {})
    return {str(k): dict(v) for k, v in gains.items()}


def experiment_params(
    experiment: str,
    controller: str,
    overrides: Mapping[str, Any] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> SuiteParams:
    """The parameters of one comparison run (``overrides``: a controller's gain set)."""
    mapping: dict[str, Any] = {"preset": "bench", "controller.name": controller}
    mapping.update(EXPERIMENTS[experiment])
    if overrides:
        mapping.update(overrides)
    if extra:
        mapping.update(extra)
    return from_mapping(mapping)
