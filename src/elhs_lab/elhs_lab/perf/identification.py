"""The identification's figures of merit (docs/identification.md), measured on the simulator.

``python -m elhs_lab.perf.identification`` records 60 s excitation bags from the offline
simulator with the changed plant (:data:`elhs_lab.identification.synth.CHANGED_PLANT`, hidden
from the fit), with and without the bench preset's sensor noise and ADC, identifies each
from the bench preset and writes the error of every estimate against the truth, the fit
percentages and the time to identify to ``results/identify_demo.json`` and between the
markers of ``docs/identification.md``. It then runs gismc_ppc (its tuned gains) on the
changed plant with the preset's model and with the identified one, against its RMSE on
the nominal plant; and the same for :data:`SLOW_VALVE_PLANT` (the changed plant with its
valve at 20 Hz, where the preset's 60 Hz model makes gismc_ppc diverge), identified
from its own bag with the bench noise. :func:`measure` is ``make bench``'s
``identify_60s_s``.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from elhs_core.params import SuiteParams, flatten, from_mapping, preset, to_mapping
from elhs_core.runner import run_closed_loop
from elhs_lab.comparison.experiments import EXPERIMENTS, load_tuned_gains
from elhs_lab.identification.data import IdData, check, load_bag
from elhs_lab.identification.fit import Identification, identify, write_outputs
from elhs_lab.identification.model import PARAMETERS, prior
from elhs_lab.identification.synth import CHANGED_PLANT, excitation_params, write_sim_bag

__all__ = ["gismc_check", "identify_bag", "main", "measure", "truth"]

DURATION_S = 60.0
MARKERS = ("<!-- identify_bench: results -->", "<!-- end of the identify_bench results -->")
CHECK_EXPERIMENTS = ("sine", "square")
SLOW_VALVE_PLANT: dict[str, Any] = {**CHANGED_PLANT, "plant.spool_natural_frequency_hz": 20.0}


def identify_bag(bag: Path, out: Path | None = None) -> Identification:
    """Read, check and identify one bag from the bench preset, its last quarter held out
    (``elhs-identify BAG`` in the process); with ``out`` the outputs are written too."""
    data, _ = load_bag(bag)
    check(data)
    cut = round(0.75 * data.n)
    est, val = data.part(0, cut, "first 3/4"), data.part(cut, data.n, "last 1/4")
    ident = identify([est], [val], preset("bench"))
    if out is not None:
        write_outputs(ident, out)
    return ident


def measure(duration_s: float = DURATION_S) -> dict[str, float]:
    """``identify_60s_s``: the time to identify from a 60 s bag (bench noise, the changed
    plant): reading, checks, fit, parameter file and report; the bag is made first."""
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_sim_bag(Path(tmp) / "bag", excitation_params(duration_s, CHANGED_PLANT))
        start = time.perf_counter()
        identify_bag(bag, Path(tmp) / "out")
        return {"identify_60s_s": time.perf_counter() - start}


def truth(keys: Sequence[str], plant: Mapping[str, Any] = CHANGED_PLANT) -> dict[str, float]:
    """The changed plant's true values of the fitted quantities."""
    p = from_mapping({"preset": "bench", **plant})
    values, _, _, _ = prior(p, keys)
    return dict(zip(keys, values.tolist(), strict=True))


def _controller_on_true_plant(
    identified: SuiteParams | None, plant: Mapping[str, Any] = CHANGED_PLANT
) -> dict[str, Any]:
    """The changed plant, with the controllers' model (``model.valve_gain``, gismc_ppc's
    valve) of ``identified`` (None: the preset's); the plant's true values kept by its
    scales."""
    true = from_mapping({"preset": "bench", **plant})
    mapping = {k: v for k, v in flatten(to_mapping(true)).items() if k != "preset"}
    if identified is None:
        return mapping
    m = identified.model
    kq_true = true.model.valve_gain_m3_s_v_sqrt_pa * true.plant.valve_gain_scale
    mapping["model.valve_gain_m3_s_v_sqrt_pa"] = m.valve_gain_m3_s_v_sqrt_pa
    mapping["plant.valve_gain_scale"] = kq_true / m.valve_gain_m3_s_v_sqrt_pa
    g = identified.controller.gismc_ppc
    mapping["controller.gismc_ppc.valve_bandwidth_hz"] = g.valve_bandwidth_hz
    mapping["controller.gismc_ppc.valve_damping"] = g.valve_damping
    return mapping


def gismc_check(
    identified: SuiteParams, plant: Mapping[str, Any] = CHANGED_PLANT
) -> dict[str, Any]:
    """gismc_ppc (tuned gains) on the nominal plant, and on the changed ``plant`` with the
    preset's model and with ``identified``'s: RMSE (um), diverged, ratio to nominal."""
    gains = load_tuned_gains().get("gismc_ppc", {})
    out: dict[str, Any] = {"gains": "tuned" if gains else "defaults"}
    cases: Mapping[str, dict[str, Any] | None] = {
        "nominal": None,
        "changed_preset_model": _controller_on_true_plant(None, plant),
        "changed_identified_model": _controller_on_true_plant(identified, plant),
    }
    for exp in CHECK_EXPERIMENTS:
        row: dict[str, Any] = {}
        for case, changes in cases.items():
            mapping = {"preset": "bench", **(changes or {}), **EXPERIMENTS[exp], **gains}
            mapping["controller.name"] = "gismc_ppc"
            m = run_closed_loop(from_mapping(mapping)).metrics
            row[case] = {"rmse_um": m.rmse_m * 1e6, "diverged": bool(m.diverged)}
        nominal = row["nominal"]["rmse_um"]
        for case in cases:
            row[case]["ratio_to_nominal"] = row[case]["rmse_um"] / nominal
        out[exp] = row
    return out


def _errors(ident: Identification) -> dict[str, float]:
    true = truth(ident.keys)
    return {
        k: 100.0 * (float(v) / true[k] - 1.0) for k, v in zip(ident.keys, ident.theta, strict=True)
    }


def run_demo(out: Path, duration_s: float = DURATION_S) -> dict[str, Any]:
    """The figures of merit (module docstring) as a dict; outputs of each fit in ``out``."""
    result: dict[str, Any] = {"duration_s": duration_s, "changed_plant": CHANGED_PLANT}
    identified: SuiteParams | None = None
    with tempfile.TemporaryDirectory() as tmp:
        for label, noise in (("noiseless", False), ("bench_noise", True)):
            bag = write_sim_bag(
                Path(tmp) / label, excitation_params(duration_s, CHANGED_PLANT, noise)
            )
            start = time.perf_counter()
            ident = identify_bag(bag, out / label)
            wall = time.perf_counter() - start
            errors = _errors(ident)
            result[label] = {
                "error_pct": errors,
                "max_abs_error_pct": max(abs(e) for e in errors.values()),
                "relative_se_pct": {e["key"]: e["relative_se_pct"] for e in ident.estimates()},
                "fit_pct": ident.as_dict()["fit_pct"],
                "pressure_fit_ceiling_pct": _pressure_ceiling(bag) if noise else 100.0,
                "identify_s": wall,
            }
            if noise:
                identified = ident.params
        slow_bag = write_sim_bag(
            Path(tmp) / "slow_valve", excitation_params(duration_s, SLOW_VALVE_PLANT, True)
        )
        slow = identify_bag(slow_bag, out / "slow_valve")
        slow_true = truth(slow.keys, SLOW_VALVE_PLANT)
        result["slow_valve"] = {
            "plant": SLOW_VALVE_PLANT,
            "error_pct": {
                k: 100.0 * (float(v) / slow_true[k] - 1.0)
                for k, v in zip(slow.keys, slow.theta, strict=True)
            },
            "gismc_ppc": gismc_check(slow.params, SLOW_VALVE_PLANT),
        }
    assert identified is not None
    result["gismc_ppc"] = gismc_check(identified)
    result["identify_60s_s"] = result["bench_noise"]["identify_s"]
    return result


def _pressure_ceiling(bag: Path) -> float:
    """The fit % of P1 a perfect model reaches against the noisy measurement:
    100 (1 - sigma_noise / std(P1)), sigma_noise the bench preset's pressure noise."""
    data: IdData = load_bag(bag)[0]
    sigma = preset("bench").plant.pressure_noise_pa
    return 100.0 * (1.0 - sigma / float(data.p1_pa.std()))


def markdown(result: Mapping[str, Any]) -> str:
    """The results section of docs/identification.md."""
    keys = list(result["noiseless"]["error_pct"])
    lines = [
        f"Measured by `python -m elhs_lab.perf.identification` on {result['duration_s']:g} s bags "
        "(45 s fitted, the last 15 s held out):",
        "",
        "| quantity | parameter | truth | error, no noise (%) | error, bench noise (%) "
        "| SE, bench noise (%) |",
        "|---|---|---|---|---|---|",
    ]
    true = truth(keys)
    for k in keys:
        lines.append(
            f"| {k} | `{PARAMETERS[k].name}` | {true[k]:.4g} | "
            f"{result['noiseless']['error_pct'][k]:+.3f} | "
            f"{result['bench_noise']['error_pct'][k]:+.3f} | "
            f"{result['bench_noise']['relative_se_pct'][k]:.3f} |"
        )
    lines += ["", "| data | fit position (%) | fit P1 (%) | fit P2 (%) |", "|---|---|---|---|"]
    for label in ("noiseless", "bench_noise"):
        for part in ("estimation", "validation", "validation_free_run"):
            f = result[label]["fit_pct"][part]
            lines.append(
                f"| {label}, {part.replace('_', ' ')} | {f['position_m']:.2f} | "
                f"{f['p1_pa']:.2f} | {f['p2_pa']:.2f} |"
            )
    ceiling = result["bench_noise"]["pressure_fit_ceiling_pct"]
    lines += [
        "",
        f"With the bench noise (20 kPa) a perfect model's P1 fit is {ceiling:.1f} % "
        "(100 (1 - sigma / std P1)): the pressure channels cannot reach 95 % on this "
        "excitation; the position does.",
        "",
        f"Time to identify a 60 s bag: {result['identify_60s_s']:.1f} s (noiseless: "
        f"{result['noiseless']['identify_s']:.1f} s), reading, fit, parameter file and report.",
        "",
        f"gismc_ppc ({result['gismc_ppc']['gains']} gains), RMSE in um (ratio to its RMSE on "
        "the nominal plant):",
        "",
        *_gismc_table(result["gismc_ppc"]),
    ]
    slow = result.get("slow_valve")
    if slow:
        worst = max(abs(e) for e in slow["error_pct"].values())
        lines += [
            "",
            "The same plant with its valve at "
            f"{slow['plant']['plant.spool_natural_frequency_hz']:g} Hz (identified from its own "
            f"bag with the bench noise, every estimate within {worst:.2f} %), where the "
            "preset's 60 Hz valve model is too fast:",
            "",
            *_gismc_table(slow["gismc_ppc"]),
        ]
    return "\n".join(lines) + "\n"


def _gismc_table(check: Mapping[str, Any]) -> list[str]:
    lines = [
        "| experiment | nominal plant | changed plant, preset's model | changed plant, "
        "identified model |",
        "|---|---|---|---|",
    ]
    for exp in CHECK_EXPERIMENTS:
        row = check[exp]
        cells = []
        for case in ("nominal", "changed_preset_model", "changed_identified_model"):
            c = row[case]
            cells.append(
                "diverged"
                if c["diverged"]
                else f"{c['rmse_um']:.1f} ({c['ratio_to_nominal']:.2f}x)"
            )
        lines.append(f"| {exp} | " + " | ".join(cells) + " |")
    return lines


def write_docs(doc: Path, text: str) -> None:
    """Replace the text between the markers of ``doc``."""
    body = doc.read_text()
    start, end = MARKERS
    if start not in body or end not in body:
        raise ValueError(f"{doc}: the markers {start!r} ... {end!r} are missing")
    head, rest = body.split(start, 1)
    _, tail = rest.split(end, 1)
    doc.write_text(f"{head}{start}\n{text}{end}{tail}")


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m elhs_lab.perf.identification", description=__doc__)
    p.add_argument("--results", default="results")
    p.add_argument("--doc", default="docs/identification.md")
    p.add_argument("--duration", type=float, default=DURATION_S)
    args = p.parse_args(argv)
    results = Path(args.results)
    result = run_demo(results / "identify_demo", args.duration)
    results.mkdir(parents=True, exist_ok=True)
    (results / "identify_demo.json").write_text(json.dumps(_json_safe(result), indent=2) + "\n")
    text = markdown(result)
    write_docs(Path(args.doc), text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
