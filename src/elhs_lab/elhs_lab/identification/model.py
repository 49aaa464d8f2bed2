"""The grey-box model of an identification: which parameters it fits, and its simulation.

The model is the core's plant (:class:`elhs_core.plant.Plant`, eq. 1 and the two-chamber
model with the valve, friction and load terms of the parameter file), driven by the
recorded command. Each fitted quantity is the *true* value of a schema parameter: the
flow gain is ``model.valve_gain_m3_s_v_sqrt_pa * plant.valve_gain_scale`` of the file,
and is written back as ``model.valve_gain_m3_s_v_sqrt_pa`` with the scale 1, so that
the simulator and the controllers' model read the same number.

Simulation error over a horizon: the record is cut into segments of ``horizon_s``; at
each segment's start the plant's position, velocity and chamber pressures are set from
the measurements (Savitzky-Golay smoothed; the velocity its derivative), while the
valve's electronics and spool run on through the whole record (they depend on the
command alone; a record cut from a longer one first runs the commands before it,
``IdData.u_lead_v``). A horizon as long as the record is the free-run simulation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.signal import savgol_filter

from elhs_core.params import SuiteParams, flatten, from_mapping, to_mapping
from elhs_core.plant import Plant
from elhs_lab.identification.data import IdData

__all__ = [
    "DEFAULT_FIT",
    "PARAMETERS",
    "FitParameter",
    "Segments",
    "complete_mapping",
    "fit_percent",
    "fitted_mapping",
    "prior",
    "segments",
    "simulate",
    "simulation_params",
]

F64 = npt.NDArray[np.float64]
SMOOTH_WINDOW = 11  # samples of the Savitzky-Golay fits of the segments' initial states


@dataclass(frozen=True)
class FitParameter:
    """One fitted quantity: its schema name, the scale that multiplies it in the file
    (true value = name * scale), its bounds and its size when the file's value is 0."""

    key: str
    name: str
    unit: str
    lower: float
    upper: float
    typical: float
    scale: str | None = None
    relative: bool = True  # bounds are factors of the prior value


PARAMETERS: dict[str, FitParameter] = {
    p.key: p
    for p in (
        FitParameter(
            "flow_gain",
            "model.valve_gain_m3_s_v_sqrt_pa",
            "m^3/(s V sqrt(Pa))",
            0.1,
            10.0,
            3e-8,
            "plant.valve_gain_scale",
        ),
        FitParameter(
            "bulk_modulus",
            "model.bulk_modulus_pa",
            "Pa",
            0.1,
            10.0,
            1e9,
            "plant.bulk_modulus_scale",
        ),
        FitParameter("leakage", "model.leakage_m5_n_s", "m^5/(N s)", 0.0, 100.0, 1e-11),
        FitParameter("viscous", "model.viscous_damping_n_s_m", "N s/m", 0.0, 100.0, 100.0),
        FitParameter("coulomb", "plant.coulomb_friction_n", "N", 0.0, 100.0, 10.0),
        FitParameter("static", "plant.static_friction_n", "N", 0.0, 100.0, 10.0),
        FitParameter("valve_hz", "plant.spool_natural_frequency_hz", "Hz", 0.1, 10.0, 50.0),
        FitParameter("valve_damping", "plant.spool_damping_ratio", "-", 0.05, 5.0, 0.7),
        FitParameter("overlap", "plant.valve_overlap_v", "V", 0.0, 0.5, 0.01, relative=False),
        FitParameter("null_bias", "plant.valve_null_bias_v", "V", -1.0, 1.0, 0.01, relative=False),
        FitParameter("mass", "model.mass_kg", "kg", 0.1, 10.0, 1.0, "plant.mass_scale"),
        FitParameter("load_force", "plant.load_force_n", "N", -1e4, 1e4, 10.0, relative=False),
    )
}
# the set: flow gain, bulk modulus, leakage, viscous and Coulomb (+ static)
# friction, the valve's bandwidth and damping, and its dead band; mass, null bias and the
# load's constant part only when asked (--fit)
DEFAULT_FIT = (
    "flow_gain",
    "bulk_modulus",
    "leakage",
    "viscous",
    "coulomb",
    "static",
    "valve_hz",
    "valve_damping",
    "overlap",
)


def prior(base: SuiteParams, keys: Sequence[str]) -> tuple[F64, F64, F64, F64]:
    """(prior values, normalising sizes, lower, upper bounds) of the fitted quantities,
    the true values of the parameter file ``base``."""
    flat = flatten(to_mapping(base))
    values, refs, lo, hi = [], [], [], []
    for key in keys:
        p = PARAMETERS[key]
        v = float(flat[p.name]) * (float(flat[p.scale]) if p.scale else 1.0)
        ref = abs(v) if v != 0.0 else p.typical
        values.append(v)
        refs.append(ref)
        lo.append(p.lower * ref if p.relative else p.lower)
        hi.append(p.upper * ref if p.relative else p.upper)
    return np.array(values), np.array(refs), np.array(lo), np.array(hi)


def fitted_mapping(keys: Sequence[str], theta: Sequence[float] | F64) -> dict[str, Any]:
    """The schema entries that set the fitted true values (scales to 1); the static
    friction is held >= the Coulomb friction, as the schema requires."""
    out: dict[str, Any] = {}
    for key, value in zip(keys, theta, strict=True):
        p = PARAMETERS[key]
        out[p.name] = float(value)
        if p.scale:
            out[p.scale] = 1.0
    return out


def complete_mapping(
    base: SuiteParams, keys: Sequence[str], theta: Sequence[float] | F64
) -> dict[str, Any]:
    """Every parameter of ``base`` with the fitted values; the static friction is held
    >= the Coulomb friction, as the schema requires."""
    mapping: dict[str, Any] = flatten(to_mapping(base))
    mapping.update(fitted_mapping(keys, theta))
    mapping["preset"] = base.preset
    fc, fs = PARAMETERS["coulomb"].name, PARAMETERS["static"].name
    mapping[fs] = max(float(mapping[fs]), float(mapping[fc]))
    return mapping


def simulation_params(
    base: SuiteParams, keys: Sequence[str], theta: Sequence[float] | F64
) -> SuiteParams:
    """``base`` with the fitted values, noiseless sensors (the simulation is the truth the
    sensors measure)."""
    mapping = complete_mapping(base, keys, theta)
    mapping.update({"plant.position_noise_m": 0.0, "plant.pressure_noise_pa": 0.0})
    mapping["plant.adc_bits"] = 0
    return from_mapping(mapping)


@dataclass(frozen=True)
class Segments:
    """Where the plant's state is set from the measurements, and to what."""

    starts: npt.NDArray[np.int64]
    x_m: F64
    v_m_s: F64
    p1_pa: F64
    p2_pa: F64


def segments(data: IdData, horizon_s: float) -> Segments:
    """Segment starts every ``horizon_s`` (moved to the next sample with every output
    measured) and the smoothed measured states there."""
    y = data.outputs
    ok = np.all(np.isfinite(y), axis=1)
    step = data.n if horizon_s >= data.duration_s else max(1, round(horizon_s / data.dt_s))
    starts = []
    for k in range(0, data.n, step):
        valid = np.flatnonzero(ok[k : k + step])
        if valid.size:
            starts.append(k + int(valid[0]))
    filled = np.column_stack([_interp(y[:, i]) for i in range(3)])
    win = min(SMOOTH_WINDOW, data.n - (1 - data.n % 2))
    smooth = savgol_filter(filled, win, 2, axis=0)
    velocity = savgol_filter(filled[:, 0], win, 2, deriv=1, delta=data.dt_s)
    idx = np.array(starts, dtype=np.int64)
    return Segments(idx, smooth[idx, 0], velocity[idx], smooth[idx, 1], smooth[idx, 2])


def _interp(values: F64) -> F64:
    ok = np.isfinite(values)
    if ok.all():
        return values
    k = np.arange(values.size)
    return np.interp(k, k[ok], values[ok])


def simulate(params: SuiteParams, data: IdData, seg: Segments) -> F64:
    """(n, 3) simulated position, P1, P2 at the record's samples (see the module
    docstring); the plant's clock follows the record's sample numbers (the load's phase)."""
    plant = Plant(params.model, params.plant, data.dt_s)
    if params.plant.hydraulic_model != "two_chamber":
        raise ValueError("the identification fits the two-chamber model (plant.hydraulic_model)")
    out = np.empty((data.n, 3))
    starts = dict(zip(seg.starts.tolist(), range(seg.starts.size), strict=True))
    u = data.u_v.tolist()
    lead = data.u_lead_v.tolist()
    seq0 = int(data.seq[0]) - len(lead)
    plant.seq = seq0
    plant.t_s = seq0 * data.dt_s
    step = plant.step
    for v in lead:  # the valve's states warm (the first segment start sets the rest)
        step(v)
    for k in range(data.n):
        i = starts.get(k)
        if i is not None:
            plant.x = float(seg.x_m[i])
            plant.v = float(seg.v_m_s[i])
            plant.p1 = float(seg.p1_pa[i])
            plant.p2 = float(seg.p2_pa[i])
        out[k, 0] = plant.x
        out[k, 1] = plant.p1
        out[k, 2] = plant.p2
        step(u[k])
    return out


def fit_percent(y: F64, y_hat: F64) -> list[float]:
    """100 (1 - ||y - y_hat|| / ||y - mean(y)||) per column, measured samples only."""
    out = []
    for i in range(y.shape[1]):
        ok = np.isfinite(y[:, i])
        a, b = y[ok, i], y_hat[ok, i]
        den = float(np.linalg.norm(a - a.mean()))
        out.append(100.0 * (1.0 - float(np.linalg.norm(a - b)) / den) if den > 0 else math.nan)
    return out
