"""The robustness envelope of every tuned controller (docs/comparison.md).

Each controller keeps its nominal model (Table 1, the 60 Hz valve) and its tuned
gains; the simulated bench cylinder changes along one axis at a time:

=================  ==================================  =============================
axis               plant parameter                     values
=================  ==================================  =============================
valve bandwidth    ``plant.spool_natural_frequency_hz``  20, 30, 40, 50, 60, 90, 120 Hz
valve gain         ``plant.valve_gain_scale``            x0.3, 0.5, 0.7, 1, 1.5, 2, 3
extra I/O delay    ``plant.io_latency_samples`` - 1      0, 1, 2, 3, 5 samples
position noise     ``plant.position_noise_m``            1, 2, 5, 10, 20, 50 um
dead band          ``plant.valve_overlap_v``             0, 0.02, 0.05, 0.1, 0.2 V
=================  ==================================  =============================

plus a two-dimensional map over valve bandwidth x valve gain on the sine. A point is
**in the envelope** when the run does not diverge and its RMSE (measured position)
is at most twice the controller's nominal RMSE on the same experiment, on both the
sine (eq. 37) and the square (experiment 1). The region of an axis is the range of
contiguous values around the nominal one that are in the envelope.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from elhs_core.controllers.base import FLAG_MODEL_MISMATCH
from elhs_core.runner import run_closed_loop
from elhs_lab.comparison.experiments import experiment_params
from elhs_lab.comparison.parallel import Engine

__all__ = ["AXES", "CONTROLLERS", "EXPERIMENTS", "plot_envelope", "render", "run_envelope"]

CONTROLLERS = ("pid", "pidff", "asmc", "bceso", "gismc_ppc")
EXPERIMENTS = ("sine", "square")
RMSE_FACTOR = 2.0

# axis -> (label, unit, plant parameter, values shown, parameter value of each, nominal)
AXES: dict[str, dict[str, Any]] = {
    "valve_bandwidth_hz": {
        "label": "valve bandwidth",
        "unit": "Hz",
        "param": "plant.spool_natural_frequency_hz",
        "values": [20.0, 30.0, 40.0, 50.0, 60.0, 90.0, 120.0],
        "nominal": 60.0,
    },
    "valve_gain_scale": {
        "label": "valve gain",
        "unit": "x",
        "param": "plant.valve_gain_scale",
        "values": [0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0],
        "nominal": 1.0,
    },
    "extra_delay_samples": {
        "label": "extra I/O delay",
        "unit": "samples",
        "param": "plant.io_latency_samples",
        "values": [0, 1, 2, 3, 5],
        "offset": 1,  # the bench already has one sample
        "nominal": 0,
    },
    "position_noise_um": {
        "label": "position noise",
        "unit": "um",
        "param": "plant.position_noise_m",
        "values": [1.0, 2.0, 5.0, 10.0, 20.0, 50.0],
        "scale": 1e-6,
        "nominal": 1.0,
    },
    "dead_band_v": {
        "label": "dead band (overlap)",
        "unit": "V",
        "param": "plant.valve_overlap_v",
        "values": [0.0, 0.02, 0.05, 0.1, 0.2],
        "nominal": 0.02,
    },
}
MAP_BANDWIDTHS = [20.0, 30.0, 40.0, 60.0, 90.0, 120.0]
MAP_GAINS = [0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0]


def _setting(axis: str, value: float) -> dict[str, Any]:
    a = AXES[axis]
    v: Any = value * a.get("scale", 1.0) + a.get("offset", 0)
    if isinstance(a["values"][0], int):
        v = int(v)
    return {a["param"]: v}


def _run(args: tuple[str, Mapping[str, Any], str, Mapping[str, Any]]) -> dict[str, Any]:
    controller, gains, experiment, plant = args
    result = run_closed_loop(experiment_params(experiment, controller, gains, plant))
    m = result.metrics
    flags = result.series["flags"].astype(np.int64)
    return {
        "rmse_mm": m.rmse_m * 1e3 if math.isfinite(m.rmse_m) else None,
        "max_abs_error_mm": m.max_abs_error_m * 1e3 if math.isfinite(m.max_abs_error_m) else None,
        "diverged": bool(m.diverged),
        # share of the samples with gismc_ppc's innovation warning raised (0 for others)
        "model_mismatch_fraction": float(np.mean((flags & FLAG_MODEL_MISMATCH) > 0)),
    }


def _ok(m: Mapping[str, Any], nominal: Mapping[str, Any]) -> bool:
    if m["diverged"] or nominal["diverged"] or m["rmse_mm"] is None:
        return False
    return bool(m["rmse_mm"] <= RMSE_FACTOR * nominal["rmse_mm"])


def _region(values: Sequence[float], ok: Sequence[bool], nominal: float) -> list[float] | None:
    i = list(values).index(nominal)
    if not ok[i]:
        return None
    lo = hi = i
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(values) - 1 and ok[hi + 1]:
        hi += 1
    return [values[lo], values[hi]]


def run_envelope(tuned: Mapping[str, Mapping[str, Any]], engine: Engine) -> dict[str, Any]:
    """Every controller along every axis and on the 2-D map, all runs at once."""
    jobs: list[tuple[str, Mapping[str, Any], str, Mapping[str, Any]]] = []
    keys: list[tuple[Any, ...]] = []
    for c in CONTROLLERS:
        gains = dict(tuned.get(c, {}))
        for e in EXPERIMENTS:
            jobs.append((c, gains, e, {}))
            keys.append(("nominal", c, e))
            for axis, a in AXES.items():
                for v in a["values"]:
                    if v != a["nominal"]:
                        jobs.append((c, gains, e, _setting(axis, v)))
                        keys.append((axis, c, e, v))
        for bw in MAP_BANDWIDTHS:
            for gain in MAP_GAINS:
                plant = {
                    "plant.spool_natural_frequency_hz": bw,
                    "plant.valve_gain_scale": gain,
                }
                jobs.append((c, gains, "sine", plant))
                keys.append(("map", c, bw, gain))
    results = dict(zip(keys, engine.map(_run, jobs), strict=True))
    out: dict[str, Any] = {
        "criterion": f"not diverged and RMSE <= {RMSE_FACTOR:g} x nominal RMSE, "
        "on both " + " and ".join(EXPERIMENTS),
        "nominal": {c: {e: results[("nominal", c, e)] for e in EXPERIMENTS} for c in CONTROLLERS},
        "axes": {},
    }
    for axis, a in AXES.items():
        entry: dict[str, Any] = {k: a[k] for k in ("label", "unit", "param", "values", "nominal")}
        entry["controllers"] = {}
        for c in CONTROLLERS:
            per: dict[str, Any] = {}
            oks = []
            for v in a["values"]:
                cell = {}
                for e in EXPERIMENTS:
                    key = ("nominal", c, e) if v == a["nominal"] else (axis, c, e, v)
                    cell[e] = results[key]
                oks.append(all(_ok(cell[e], results[("nominal", c, e)]) for e in EXPERIMENTS))
                for e in EXPERIMENTS:
                    per.setdefault(e, []).append(cell[e])
            per["ok"] = oks
            per["region"] = _region(a["values"], oks, a["nominal"])
            entry["controllers"][c] = per
        out["axes"][axis] = entry
    out["map"] = {
        "experiment": "sine",
        "valve_bandwidth_hz": MAP_BANDWIDTHS,
        "valve_gain_scale": MAP_GAINS,
        "controllers": {
            c: [
                [
                    {
                        **results[("map", c, bw, g)],
                        "ok": _ok(results[("map", c, bw, g)], results[("nominal", c, "sine")]),
                    }
                    for g in MAP_GAINS
                ]
                for bw in MAP_BANDWIDTHS
            ]
            for c in CONTROLLERS
        },
    }
    return out


def _fmt(v: float) -> str:
    return f"{v:g}"


def render(envelope: Mapping[str, Any]) -> list[str]:
    """The envelope as Markdown (for docs/results.md)."""
    lines = [
        "Region per axis where the controller stays in the envelope ("
        + str(envelope["criterion"])
        + "); `none` when even the nominal point fails.",
        "",
        "| axis | " + " | ".join(CONTROLLERS) + " |",
        "|---|" + "---|" * len(CONTROLLERS),
    ]
    for a in envelope["axes"].values():
        cells = []
        for c in CONTROLLERS:
            region = a["controllers"][c]["region"]
            if region is None:
                cells.append("none")
            elif region[0] == region[1]:
                cells.append(f"{_fmt(region[0])} only")
            else:
                cells.append(f"{_fmt(region[0])}-{_fmt(region[1])}")
        lines.append(f"| {a['label']} ({a['unit']}) | " + " | ".join(cells) + " |")
    lines += ["", "RMSE (mm) on the sine along each axis (`div.`: diverged):", ""]
    for a in envelope["axes"].values():
        head = [f"{_fmt(v)}" for v in a["values"]]
        lines += [
            f"**{a['label']} ({a['unit']})**",
            "",
            "| controller | " + " | ".join(head) + " |",
            "|---|" + "---|" * len(head),
        ]
        for c in CONTROLLERS:
            row = a["controllers"][c]["sine"]
            cells = ["div." if m["diverged"] else f"{m['rmse_mm']:.3f}" for m in row]
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "gismc_ppc's innovation warning (`FLAG_MODEL_MISMATCH`): share of the samples",
        "flagged on the sine along each axis:",
        "",
    ]
    for a in envelope["axes"].values():
        row = a["controllers"]["gismc_ppc"]["sine"]
        cells = [
            f"{_fmt(v)}: {m.get('model_mismatch_fraction', 0.0) * 100:.0f} %"
            for v, m in zip(a["values"], row, strict=True)
        ]
        lines.append(f"- {a['label']} ({a['unit']}): " + ", ".join(cells))
    lines.append("")
    return lines


def plot_envelope(envelope: Mapping[str, Any], figures: Path) -> list[Path]:
    """``robustness_axes.png`` (RMSE / nominal along each axis, both experiments) and
    ``robustness_map.png`` (valve bandwidth x valve gain, sine)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap

    figures.mkdir(parents=True, exist_ok=True)
    cmap = ListedColormap(["#1a9850", "#a6d96a", "#fdae61", "#d73027", "#404040"])
    norm = BoundaryNorm([0, 1.25, 2.0, 5.0, 1e9, 2e9], cmap.N)

    def ratio(m: Mapping[str, Any], nominal: Mapping[str, Any]) -> float:
        if m["diverged"] or nominal["diverged"] or m["rmse_mm"] is None:
            return 1.5e9
        return float(m["rmse_mm"] / nominal["rmse_mm"])

    axes = envelope["axes"]
    fig, panels = plt.subplots(len(axes), len(EXPERIMENTS), figsize=(12, 2.3 * len(axes)))
    for i, (_, a) in enumerate(axes.items()):
        for j, e in enumerate(EXPERIMENTS):
            grid = np.array(
                [
                    [ratio(m, envelope["nominal"][c][e]) for m in a["controllers"][c][e]]
                    for c in CONTROLLERS
                ]
            )
            ax = panels[i][j]
            ax.imshow(grid, cmap=cmap, norm=norm, aspect="auto")
            ax.set_xticks(range(len(a["values"])), [_fmt(v) for v in a["values"]])
            ax.set_yticks(range(len(CONTROLLERS)), CONTROLLERS, fontsize=8)
            ax.set_title(f"{e}: {a['label']} ({a['unit']})", fontsize=9)
            for r in range(grid.shape[0]):
                for k in range(grid.shape[1]):
                    v = grid[r, k]
                    text = "div" if v > 1e8 else f"{v:.1f}"
                    ax.text(k, r, text, ha="center", va="center", fontsize=7)
    fig.suptitle(
        "RMSE / nominal RMSE (green <= 1.25, light <= 2: in the envelope; dark: diverged)",
        fontsize=10,
    )
    fig.tight_layout()
    axes_path = figures / "robustness_axes.png"
    fig.savefig(axes_path, dpi=100)
    plt.close(fig)

    mp = envelope["map"]
    fig, panels = plt.subplots(1, len(CONTROLLERS), figsize=(3.2 * len(CONTROLLERS), 3.6))
    for ax, c in zip(panels, CONTROLLERS, strict=True):
        nominal = envelope["nominal"][c]["sine"]
        grid = np.array([[ratio(m, nominal) for m in row] for row in mp["controllers"][c]])
        ax.imshow(grid, cmap=cmap, norm=norm, aspect="auto", origin="lower")
        ax.set_xticks(range(len(mp["valve_gain_scale"])), [_fmt(g) for g in mp["valve_gain_scale"]])
        ax.set_yticks(
            range(len(mp["valve_bandwidth_hz"])), [_fmt(b) for b in mp["valve_bandwidth_hz"]]
        )
        ax.set_xlabel("valve gain (x)")
        ax.set_title(c, fontsize=10)
        for r in range(grid.shape[0]):
            for k in range(grid.shape[1]):
                v = grid[r, k]
                ax.text(
                    k, r, "div" if v > 1e8 else f"{v:.1f}", ha="center", va="center", fontsize=6
                )
    panels[0].set_ylabel("valve bandwidth (Hz)")
    fig.suptitle("Stability map on the sine: RMSE / nominal (model: 60 Hz, x1)", fontsize=10)
    fig.tight_layout()
    map_path = figures / "robustness_map.png"
    fig.savefig(map_path, dpi=100)
    plt.close(fig)
    return [axes_path, map_path]
