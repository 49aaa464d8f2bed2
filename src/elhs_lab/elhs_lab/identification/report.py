"""The identification's report page: one self-contained HTML file in the analysis report's
layout (its CSS and helpers), with the measured against the simulated response on the
validation data, the residuals, the estimates against the parameter file's (the preset's)
values, their intervals and correlations."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from elhs_lab.analysis.figures import figure_png, new_figure, plot_trace, style_axes
from elhs_lab.analysis.report import CSS, esc, fmt_num, img_tag
from elhs_lab.identification.result import Identification

__all__ = ["residual_page", "response_page", "write_report"]

F64 = npt.NDArray[np.float64]
SCALE = {"position_m": (1e3, "mm"), "p1_pa": (1e-6, "MPa"), "p2_pa": (1e-6, "MPa")}
CORRELATION_WARN = 0.95


def response_page(s: dict[str, F64], free: dict[str, F64] | None, title: str) -> bytes:
    """Measured and simulated position, P1, P2 and the command."""
    fig = new_figure(4)
    t = s["t_s"]
    for i, c in enumerate(("position_m", "p1_pa", "p2_pa")):
        k, unit = SCALE[c]
        ax = fig.add_subplot(4, 1, i + 1)
        plot_trace(ax, t, s[c] * k, color="#1f77b4", label="measured")
        plot_trace(ax, t, s[c + "_sim"] * k, color="#d62728", label="simulated (horizon)")
        if free is not None:
            plot_trace(ax, t, free[c + "_sim"] * k, color="#2ca02c", label="simulated (free run)")
        style_axes(ax, f"{c.split('_')[0]} ({unit})")
        if i == 0:
            ax.set_title(title)
            ax.legend(fontsize=8, loc="upper right")
    ax = fig.add_subplot(4, 1, 4)
    plot_trace(ax, t, s["u_v"], color="#444444")
    style_axes(ax, "command (V)")
    ax.set_xlabel("t (s)")
    return figure_png(fig)


def residual_page(s: dict[str, F64], title: str) -> bytes:
    """Residuals against time and their autocorrelation, per channel."""
    fig = new_figure(3, 2.0)
    t = s["t_s"]
    for i, c in enumerate(("position_m", "p1_pa", "p2_pa")):
        k, unit = SCALE[c]
        r = (s[c] - s[c + "_sim"]) * k
        ax = fig.add_subplot(3, 2, 2 * i + 1)
        plot_trace(ax, t, r, color="#9467bd")
        style_axes(ax, f"{c.split('_')[0]} residual ({unit})")
        if i == 0:
            ax.set_title(title)
        ax2 = fig.add_subplot(3, 2, 2 * i + 2)
        ok = np.isfinite(r)
        v = r[ok] - r[ok].mean()
        lags = min(200, v.size - 1)
        acf = np.array([1.0] + [float(v[:-j] @ v[j:]) / float(v @ v) for j in range(1, lags)])
        ax2.plot(np.arange(acf.size), acf, lw=0.9, color="#9467bd")
        ax2.axhline(1.96 / np.sqrt(v.size), color="k", ls=":", lw=0.8)
        ax2.axhline(-1.96 / np.sqrt(v.size), color="k", ls=":", lw=0.8)
        style_axes(ax2, "autocorrelation")
        if i == 2:
            ax.set_xlabel("t (s)")
            ax2.set_xlabel("lag (samples)")
    return figure_png(fig)


def _estimates(ident: Identification) -> str:
    rows = []
    for e in ident.estimates():
        lo, hi = e["ci95"]
        rows.append(
            f'<tr><td class="l">{esc(e["key"])}</td><td class="l"><code>{esc(e["parameter"])}'
            f"</code></td><td>{esc(e['unit'])}</td><td>{fmt_num(e['prior'])}</td>"
            f"<td><b>{fmt_num(e['estimate'])}</b></td><td>{fmt_num(e['standard_error'])}</td>"
            f"<td>{fmt_num(lo)} .. {fmt_num(hi)}</td><td>{e['relative_se_pct']:.3f}</td>"
            f"<td>{e['change_from_prior_pct']:+.1f}</td>"
            f"<td>{'yes' if e['at_bound'] else ''}</td></tr>"
        )
    head = (
        "<tr><th>quantity</th><th>parameter</th><th>unit</th><th>parameter file</th>"
        "<th>estimate</th><th>SE</th><th>95 % interval</th><th>SE (%)</th>"
        "<th>change (%)</th><th>at bound</th></tr>"
    )
    return f"<table>{head}{''.join(rows)}</table>"


def _correlations(ident: Identification) -> str:
    head = "<tr><th></th>" + "".join(f"<th>{esc(k)}</th>" for k in ident.keys) + "</tr>"
    rows = []
    for i, k in enumerate(ident.keys):
        cells = "".join(
            f'<td class="{"best" if i != j and abs(c) >= CORRELATION_WARN else ""}">{c:+.2f}</td>'
            for j, c in enumerate(ident.corr[i])
        )
        rows.append(f'<tr><td class="l">{esc(k)}</td>{cells}</tr>')
    return f"<table>{head}{''.join(rows)}</table>"


def _fits(ident: Identification) -> str:
    labels = (
        ("estimation (horizon)", ident.fit_estimation),
        ("validation (horizon)", ident.fit_validation),
        ("validation (free run)", ident.fit_validation_free_run),
    )
    head = "<tr><th>data</th><th>position</th><th>P1</th><th>P2</th></tr>"
    body = "".join(
        f'<tr><td class="l">{esc(n)}</td>' + "".join(f"<td>{v:.2f}</td>" for v in vals) + "</tr>"
        for n, vals in labels
    )
    return f"<table>{head}{body}</table>"


def _warnings(ident: Identification) -> list[str]:
    out = []
    for e in ident.estimates():
        if e["at_bound"]:
            out.append(f"{e['key']} ended at a bound of its search range: not identified")
    for i, a in enumerate(ident.keys):
        for j in range(i + 1, len(ident.keys)):
            if abs(ident.corr[i, j]) >= CORRELATION_WARN:
                out.append(
                    f"{a} and {ident.keys[j]} are correlated ({ident.corr[i, j]:+.2f}): the data "
                    "tell their combination better than each"
                )
    for c, v in zip(("position", "P1", "P2"), ident.fit_validation, strict=True):
        if v < 80.0:
            out.append(f"validation fit of {c} only {v:.1f} %")
    return out


def write_report(ident: Identification, out: Path) -> Path:
    """``out/report.html`` (and its figures under ``out/figures/``)."""
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    pages: list[tuple[str, bytes]] = []
    val = ident.series.get("validation")
    if val is not None:
        free = ident.series.get("validation_free_run")
        pages.append(("validation", response_page(val, free, "validation data")))
        pages.append(("validation_residuals", residual_page(val, "validation residuals")))
    est = ident.series.get("estimation")
    if est is not None:
        pages.append(("estimation_residuals", residual_page(est, "estimation residuals")))
    for name, png in pages:
        (figs / f"{name}.png").write_bytes(png)
    warnings = _warnings(ident)
    box = (
        '<div class="warn"><b>Warnings</b><ul>'
        + "".join(f"<li>{esc(w)}</li>" for w in warnings)
        + "</ul></div>"
        if warnings
        else '<div class="ok">No warnings: every estimate inside its range, no correlation '
        f"above {CORRELATION_WARN}.</div>"
    )
    when = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    info: dict[str, Any] = {
        "estimation data": "; ".join(ident.sources),
        "validation data": "; ".join(ident.validation_sources) or "-",
        "samples fitted": ident.samples,
        "horizon (s)": ident.horizon_s,
        "model evaluations": ident.function_evaluations,
        "wall time (s)": round(ident.wall_time_s, 2),
        "optimizer": ident.status,
    }
    rows = "".join(
        f'<tr><td class="l">{esc(k)}</td><td>{esc(v)}</td></tr>' for k, v in info.items()
    )
    images = "".join(f"<h3>{esc(n)}</h3>{img_tag(png, n)}" for n, png in pages)
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Identification</title>
<style>{CSS}</style></head><body>
<h1>Identification of the bench plant</h1>
<p>Made {when}. Simulation-error fit of the core's plant model (docs/identification.md).
Fit % = 100 (1 - ||y - y_hat|| / ||y - mean(y)||); sensor noise bounds it from above.</p>
{box}
<table>{rows}</table>
<h2>Fit (%)</h2>
{_fits(ident)}
<h2>Estimates against the parameter file</h2>
{_estimates(ident)}
<p>Standard errors from the Jacobian at the optimum (residuals taken as white: with
correlated residuals the intervals are too narrow).</p>
<h2>Correlations of the estimates</h2>
{_correlations(ident)}
<h2>Figures</h2>
{images}
</body></html>
"""
    path = out / "report.html"
    path.write_text(doc)
    return path
