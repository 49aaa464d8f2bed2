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

import enum
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from elhs_core.errors import ParameterError
from elhs_core.params import SuiteParams, flatten, from_mapping, to_mapping

__all__ = [
    "COMPARED",
    "EXPERIMENTS",
    "GAIN_SETS",
    "TUNED_GAINS_FILE",
    "GainSet",
    "choose_gain_set",
    "default_gain_set",
    "experiment_params",
    "gain_values",
    "load_tuned_gains",
    "parse_gain_set",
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


class GainSet(enum.Enum):
    """The gains a controller runs with: ``tuned`` (``config/tuned_gains.yaml``, from
    ``make tune`` on the bench plant, with each controller's configuration entries) or
    ``paper`` (the preset's own values: Table 2 for the baselines)."""

    TUNED = "tuned"
    PAPER = "paper"


GAIN_SETS = tuple(g.value for g in GainSet)
TUNED_GAINS_FILE = Path("config/tuned_gains.yaml")  # relative to the workspace root


def default_gain_set(preset: str) -> GainSet:
    """The tuned gains on the simulated bench presets; the paper's on its own preset."""
    return GainSet.PAPER if preset == "paper" else GainSet.TUNED


def parse_gain_set(value: str, name: str = "gains") -> GainSet:
    try:
        return GainSet(value)
    except ValueError:
        raise ParameterError(name, value, f"one of {', '.join(GAIN_SETS)}") from None


def choose_gain_set(
    requested: str | None, preset: str, from_file: bool, name: str = "--gains"
) -> GainSet | None:
    """The gain set a run applies (``make run``, ``make sim``, the launch file): the one
    ``requested``, else the preset's default; None when the parameters come from a
    file and none was requested (the file's gains are used as they are)."""
    if requested:
        return parse_gain_set(requested, name)
    return None if from_file else default_gain_set(preset)


def load_tuned_gains(path: Path = TUNED_GAINS_FILE) -> dict[str, dict[str, Any]]:
    """``{controller: {dotted parameter: value}}`` written by ``make tune``."""
    if not path.exists():
        return {}
    data = yaml.safe_load(path.read_text()) or {}
    gains = data.get("gains", {})
    return {str(k): dict(v) for k, v in gains.items()}


def gain_values(
    controller: str, gain_set: GainSet, preset: str, tuned_file: Path = TUNED_GAINS_FILE
) -> dict[str, Any]:
    """``{dotted parameter: value}`` that puts ``controller`` on ``gain_set``: the tuned
    entries, or for ``paper`` the preset's values of those same entries (so that they
    also undo tuned values already in a mapping). A controller the tuning did not
    cover (``gismc_ppc_paper``) gets nothing: its preset values."""
    tuned = load_tuned_gains(tuned_file).get(controller, {})
    if gain_set is GainSet.TUNED:
        return dict(tuned)
    base = flatten(to_mapping(from_mapping({"preset": preset, "controller.name": controller})))
    return {key: base[key] for key in tuned}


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
