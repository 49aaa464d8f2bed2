"""The HTML report of a commissioning run (``commission.html``, from ``commission.json``).

One section per step: passed or failed, each check with its value and limit, and for a
failed step its likely cause and what to check; the polarity step's pulses as a figure.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from elhs_lab.analysis.figures import figure_png, new_figure, style_axes
from elhs_lab.analysis.report import CSS, esc, img_tag

__all__ = ["write_report"]


def _value(check: Mapping[str, Any]) -> str:
    v = check["value"]
    if isinstance(v, float) and not np.isfinite(v):
        return "n/a"
    return f"{v:.4g} {esc(check['unit'])}".strip()


def _polarity_png(trace: Mapping[str, list[float]]) -> bytes:
    t = np.asarray(trace["t_s"])
    fig = new_figure(2)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, np.asarray(trace["position_m"]) * 1e3, linewidth=0.9)
    style_axes(ax1, "position (mm)")
    ax2.plot(t, np.asarray(trace["p1_pa"]) * 1e-6, linewidth=0.9, label="P1")
    ax2.plot(t, np.asarray(trace["p2_pa"]) * 1e-6, linewidth=0.9, label="P2")
    style_axes(ax2, "pressure (MPa)")
    ax2.legend(loc="best", fontsize=8)
    ax2.set_xlabel("time from the first pulse's start (s)")
    return figure_png(fig)


def _step(step: Mapping[str, Any], traces: Mapping[str, Any]) -> str:
    ok = step["passed"]
    rows = "".join(
        f'<tr><td class="l">{esc(c["name"])}</td><td>{_value(c)}</td>'
        f'<td class="l">{esc(c["limit"])}</td><td>{"ok" if c["passed"] else "FAIL"}</td></tr>'
        for c in step["checks"]
    )
    html = [f"<h2>{esc(step['step'])}: {'passed' if ok else 'FAILED'}</h2>"]
    if not ok:
        html.append(
            f'<div class="warn"><b>{esc(step["message"])}</b><br>likely cause: '
            f"{esc(step['cause'] or '')}<br>check: {esc(step['advice'])}</div>"
        )
    if rows:
        html.append(
            f"<table><tr><th>check</th><th>measured</th><th>limit</th><th></th></tr>{rows}</table>"
        )
    if step["step"] == "polarity and gain" and "polarity" in traces:
        html.append(img_tag(_polarity_png(traces["polarity"]), "the polarity pulses"))
    return "\n".join(html)


def write_report(report: Mapping[str, Any], path: Path) -> Path:
    rig = report["rig"]
    verdict = (
        '<div class="ok">every step passed</div>'
        if report["passed"]
        else '<div class="warn">commissioning stopped at a failed step</div>'
    )
    not_run = f"<p>Not run: {esc(', '.join(report['not_run']))}.</p>" if report["not_run"] else ""
    body = "\n".join(_step(s, report.get("traces") or {}) for s in report["steps"])
    html = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>Commissioning "
        f"{esc(rig['name'])}</title><style>{CSS}</style></head><body>"
        f"<h1>Commissioning of rig {esc(rig['name'])}</h1>"
        f"<p>Rig file <code>{esc(rig['file'])}</code>, {esc(report['utc'])}.</p>"
        f"{verdict}{body}{not_run}</body></html>"
    )
    path.write_text(html)
    return path
