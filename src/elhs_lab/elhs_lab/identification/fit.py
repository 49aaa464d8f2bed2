"""``elhs-identify BAG [BAG ...]``: the bench plant's parameters fitted to recorded runs.

Grey-box, simulation-error fit (docs/identification.md): the core's plant
(:mod:`elhs_lab.identification.model`) driven by the recorded command, its simulated position
and chamber pressures compared with the measured ones over a horizon, the weighted
residuals minimised by ``scipy.optimize.least_squares`` (trust-region reflective, bounds,
parameters normalised by their prior values). The friction terms start from an
equation-error estimate (force balance, linear least squares). Standard errors from the
Jacobian at the optimum, cov = s^2 (J^T J)^-1 with s^2 = SSR / (m - n); 95 % intervals
+-1.96 SE. Fit percentage 100 (1 - ||y - y_hat|| / ||y - mean(y)||) per channel on the
estimation data and on held-out data (``--validate BAG`` or the last quarter of each
bag), over the horizon and in free run.

Writes into ``--out`` (default ``results/identify``): ``identify.json``,
``identified.yaml`` (a complete ``ros__parameters`` file: the parameter file given with
``--params`` or the preset, with the estimates written in, gismc_ppc's valve model
included) and ``report.html`` with its figures.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares, nnls
from scipy.signal import savgol_filter

from elhs_core.errors import ParameterError
from elhs_core.paramfile import load_params_file, render_params
from elhs_core.params import PRESETS, SuiteParams, from_mapping
from elhs_core.plant import Plant
from elhs_lab.identification.data import IdData, RefusedDataError, check, load_bag
from elhs_lab.identification.model import (
    DEFAULT_FIT,
    PARAMETERS,
    complete_mapping,
    fit_percent,
    prior,
    segments,
    simulate,
    simulation_params,
)
from elhs_lab.identification.result import CHANNELS, Identification

__all__ = ["Identification", "identified_params", "identify", "main", "write_outputs"]

F64 = npt.NDArray[np.float64]
HORIZON_S = 1.0
VALIDATION_FRACTION = 0.25
MAX_NFEV = 40
DIFF_STEP = 1e-4  # relative finite-difference step of the normalised parameters
# samples of the equation error's derivatives: wider windows bias B and F_c (41: B +70 %)
EE_WINDOW = 7


def _weights(records: Sequence[IdData]) -> F64:
    y = np.concatenate([r.outputs for r in records])
    return np.array([float(np.nanstd(y[:, i])) or 1.0 for i in range(3)])


def friction_start(
    records: Sequence[IdData], base: SuiteParams, keys: Sequence[str], theta: F64
) -> F64:
    """Equation error for the friction terms: A (P1 - P2) - m a - F_load = B v + F_c
    tanh(v / v_eps) + (F_s - F_c) exp(-(v / v_s)^2) tanh(v / v_eps) (eq. 1 with the
    plant's friction), v and a Savitzky-Golay derivatives of the position, solved by
    non-negative least squares for those of B, F_c, F_s that are fitted."""
    wanted = [k for k in ("viscous", "coulomb", "static") if k in keys]
    if not wanted:
        return theta
    p = simulation_params(base, keys, theta)
    m = p.model.mass_kg * p.plant.mass_scale
    area, plant = p.model.area_m2, Plant(p.model, p.plant, records[0].dt_s)
    lhs, cols = [], []
    for r in records:
        y = np.column_stack(
            [
                np.nan_to_num(r.outputs[:, i], nan=float(np.nanmean(r.outputs[:, i])))
                for i in range(3)
            ]
        )
        v = savgol_filter(y[:, 0], EE_WINDOW, 3, deriv=1, delta=r.dt_s)
        a = savgol_filter(y[:, 0], EE_WINDOW, 3, deriv=2, delta=r.dt_s)
        pl = savgol_filter(y[:, 1] - y[:, 2], EE_WINDOW, 3)
        load = np.array([plant.load_force(float(k) * r.dt_s) for k in r.seq])
        sv = np.tanh(v / p.plant.friction_smoothing_m_s)
        stribeck = np.exp(-((v / p.plant.stribeck_velocity_m_s) ** 2)) * sv
        lhs.append(area * pl - m * a - load)
        cols.append(np.column_stack([v, sv, stribeck]))
    b, regressors = np.concatenate(lhs), np.concatenate(cols)
    known = {
        "viscous": p.model.viscous_damping_n_s_m,
        "coulomb": p.plant.coulomb_friction_n,
        "static": p.plant.static_friction_n - p.plant.coulomb_friction_n,
    }
    # columns: B, F_c, F_s - F_c; a fixed one moves to the left-hand side
    free = []
    for j, key in enumerate(("viscous", "coulomb", "static")):
        if key in wanted:
            free.append(j)
        else:
            b = b - known[key] * regressors[:, j]
    coef, _ = nnls(regressors[:, free], b)
    solved = dict(zip([("viscous", "coulomb", "static")[j] for j in free], coef, strict=True))
    out = theta.copy()
    for key, value in solved.items():
        i = list(keys).index(key)
        if key == "static":
            fc = solved.get("coulomb", p.plant.coulomb_friction_n)
            value = fc + value
        out[i] = float(value)
    return out


def identify(
    estimation: Sequence[IdData],
    validation: Sequence[IdData],
    base: SuiteParams,
    keys: Sequence[str] = DEFAULT_FIT,
    horizon_s: float = HORIZON_S,
    progress: Any = None,
) -> Identification:
    """Fit ``keys`` to the ``estimation`` records, score on ``validation`` (see the
    module docstring)."""
    keys = list(keys)
    started = time.perf_counter()
    theta0, ref, lower, upper = prior(base, keys)
    weights = _weights(estimation)
    segs = [segments(r, horizon_s) for r in estimation]
    ys = [r.outputs for r in estimation]
    start = np.clip(friction_start(estimation, base, keys, theta0), lower, upper)

    def residuals(z: F64) -> F64:
        params = simulation_params(base, keys, z * ref)
        parts = []
        for r, s, y in zip(estimation, segs, ys, strict=True):
            e = (simulate(params, r, s) - y) / weights
            parts.append(np.nan_to_num(e, nan=0.0).ravel())
        return np.concatenate(parts)

    res = least_squares(
        residuals,
        start / ref,
        bounds=(lower / ref, upper / ref),
        x_scale=1.0,
        diff_step=DIFF_STEP,
        max_nfev=MAX_NFEV,
        method="trf",
    )
    theta = res.x * ref
    jac = np.asarray(res.jac)
    m, n = jac.shape
    s2 = float(res.fun @ res.fun) / max(1, m - n)
    cov_z = np.linalg.pinv(jac.T @ jac) * s2
    se_z = np.sqrt(np.clip(np.diag(cov_z), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_z / np.outer(se_z, se_z)
    params = identified_params(base, keys, theta)
    sim = simulation_params(base, keys, theta)
    fit_est = _pooled_fit(estimation, sim, horizon_s)
    fit_val = _pooled_fit(validation, sim, horizon_s)
    fit_free = _pooled_fit(validation, sim, math.inf)
    series: dict[str, dict[str, F64]] = {}
    for r in validation[:1]:
        series["validation"] = _series(r, sim, horizon_s)
        series["validation_free_run"] = _series(r, sim, math.inf)
    for r in estimation[:1]:
        series["estimation"] = _series(r, sim, horizon_s)
    return Identification(
        keys,
        theta0,
        theta,
        se_z * ref,
        np.nan_to_num(corr),
        lower,
        upper,
        base,
        params,
        horizon_s,
        fit_est,
        fit_val,
        fit_free,
        [r.source for r in estimation],
        [r.source for r in validation],
        int(sum(r.n for r in estimation)),
        int(res.nfev + (res.njev or 0) * n),
        time.perf_counter() - started,
        start,
        str(res.message),
        series,
    )


def _pooled_fit(records: Sequence[IdData], sim: SuiteParams, horizon_s: float) -> list[float]:
    if not records:
        return [math.nan] * 3
    y = np.concatenate([r.outputs for r in records])
    y_hat = np.concatenate([simulate(sim, r, segments(r, horizon_s)) for r in records])
    return fit_percent(y, y_hat)


def _series(r: IdData, sim: SuiteParams, horizon_s: float) -> dict[str, F64]:
    y_hat = simulate(sim, r, segments(r, horizon_s))
    out: dict[str, F64] = {"t_s": r.seq.astype(np.float64) * r.dt_s, "u_v": r.u_v}
    for i, c in enumerate(CHANNELS):
        out[c] = r.outputs[:, i]
        out[c + "_sim"] = y_hat[:, i]
    return out


def identified_params(
    base: SuiteParams, keys: Sequence[str], theta: Sequence[float] | F64
) -> SuiteParams:
    """The parameter file's set with the estimates: the model section holds the true flow
    gain, bulk modulus and mass (scales 1), and gismc_ppc's valve model the estimated
    valve (``controller.gismc_ppc.valve_bandwidth_hz``, ``valve_damping``)."""
    mapping = complete_mapping(base, keys, theta)
    values = dict(zip(keys, theta, strict=True))
    if "valve_hz" in values:
        mapping["controller.gismc_ppc.valve_bandwidth_hz"] = float(values["valve_hz"])
    if "valve_damping" in values:
        mapping["controller.gismc_ppc.valve_damping"] = float(values["valve_damping"])
    return from_mapping(mapping)


def write_outputs(
    ident: Identification, out: Path, params_file: Path | None = None, report: bool = True
) -> dict[str, Path]:
    """``identify.json``, the parameter file and (``report``) the report in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    params_file = params_file or out / "identified.yaml"
    params_file.parent.mkdir(parents=True, exist_ok=True)
    when = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    fits = ", ".join(f"{c} {v:.1f} %" for c, v in zip(CHANNELS, ident.fit_validation, strict=True))
    header = (
        f"# Identified plant (elhs-identify, {when}) from {len(ident.sources)} bag(s):\n"
        + "".join(f"#   {s}\n" for s in ident.sources)
        + f"# fitted: {', '.join(ident.keys)}; validation fit {fits}\n"
        "# Estimates with confidence intervals: identify.json beside the report.\n"
        "# Load with --params (make sim/tune PARAMS=...) or --ros-args --params-file.\n"
    )
    params_file.write_text(render_params(ident.params, header))
    paths = {"json": out / "identify.json", "params": params_file}
    doc = {**ident.as_dict(), "parameter_file": str(params_file), "made": when}
    paths["json"].write_text(json.dumps(doc, indent=2, default=_json) + "\n")
    if report:
        from elhs_lab.identification.report import write_report

        paths["report"] = write_report(ident, out)
    return paths


def _json(value: Any) -> Any:
    if isinstance(value, float | np.floating):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(type(value))


def _keys(text: str | None) -> list[str]:
    if not text:
        return list(DEFAULT_FIT)
    extra = text.startswith("+")
    names = [k.strip() for k in text.lstrip("+").split(",") if k.strip()]
    for k in names:
        if k not in PARAMETERS:
            raise ParameterError("--fit", k, "must be among " + ", ".join(PARAMETERS))
    return list(dict.fromkeys([*DEFAULT_FIT, *names])) if extra else names


def _base(args: argparse.Namespace) -> SuiteParams:
    mapping: dict[str, Any] = {"preset": args.preset}
    if args.params:
        mapping.update(load_params_file(Path(args.params)))
    return from_mapping(mapping)


def _records(args: argparse.Namespace) -> tuple[list[IdData], list[IdData]]:
    estimation, validation = [], []
    for bag in args.bags:
        data, _ = load_bag(Path(bag))
        check(data, args.min_band_rms)
        if args.validate:
            estimation.append(data)
            continue
        cut = round(data.n * (1.0 - VALIDATION_FRACTION))
        estimation.append(data.part(0, cut, "first 3/4"))
        validation.append(data.part(cut, data.n, "last 1/4"))
    for bag in args.validate or []:
        data, _ = load_bag(Path(bag))
        check(data, args.min_band_rms)
        validation.append(data)
    return estimation, validation


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="elhs-identify", description=__doc__.splitlines()[0])
    p.add_argument("bags", nargs="+", metavar="BAG", help="bags to fit (estimation data)")
    p.add_argument("--validate", action="append", metavar="BAG", help="held-out bag (repeatable)")
    p.add_argument("--params", help="parameter file: the prior and the fixed values")
    p.add_argument("--preset", default="bench", choices=PRESETS, help="without --params")
    p.add_argument(
        "--fit",
        help=f"comma-separated quantities (default {','.join(DEFAULT_FIT)}; '+mass,...' adds "
        f"to it); among {', '.join(PARAMETERS)}",
    )
    p.add_argument("--horizon", type=float, default=HORIZON_S, help="simulation horizon, s")
    p.add_argument("--min-band-rms", type=float, default=0.01, help="V (refusal threshold)")
    p.add_argument("--out", default="results/identify", help="output folder")
    p.add_argument("--write-params", help="parameter file to write (default OUT/identified.yaml)")
    p.add_argument("--no-report", action="store_true")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        if not args.horizon > 0:
            raise ParameterError("--horizon", args.horizon, "must be > 0 s")
        keys = _keys(args.fit)
        base = _base(args)
        estimation, validation = _records(args)
    except (ParameterError, RefusedDataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a path that is not a bag, an unreadable file
        from elhs_lab.bags.table import BagError

        if isinstance(exc, BagError):
            print(f"error: {exc}", file=sys.stderr)
            return 2
        raise
    n = sum(r.n for r in estimation)
    print(f"identify: {', '.join(keys)} from {n} samples, horizon {args.horizon:g} s")
    ident = identify(estimation, validation, base, keys, args.horizon)
    for e in ident.estimates():
        print(
            f"  {e['key']:<14} {e['estimate']:12.5g} +- {1.96 * e['standard_error']:.3g} "
            f"{e['unit']:<18} (prior {e['prior']:.5g}, {e['change_from_prior_pct']:+.1f} %)"
        )
    for label, values in (
        ("estimation", ident.fit_estimation),
        ("validation", ident.fit_validation),
        ("validation, free run", ident.fit_validation_free_run),
    ):
        shown = ", ".join(f"{c} {v:.2f} %" for c, v in zip(CHANNELS, values, strict=True))
        print(f"  fit {label}: {shown}")
    paths = write_outputs(
        ident,
        Path(args.out),
        Path(args.write_params) if args.write_params else None,
        report=not args.no_report,
    )
    print(f"  {ident.wall_time_s:.1f} s; wrote {paths['json']}, {paths['params']}")
    if "report" in paths:
        print(paths["report"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
