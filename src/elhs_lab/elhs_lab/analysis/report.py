"""One self-contained HTML report: figures embedded as base64 PNG, tables, parameters,
the git revision of each run and a warning box; no external file, script or font."""

from __future__ import annotations

import base64
import datetime as dt
import html
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

if TYPE_CHECKING:
    from elhs_lab.analysis.run import Run

__all__ = ["CSS", "esc", "fmt_num", "img_tag", "kv_table", "write_report"]

CSS = """
body{font-family:DejaVu Sans,Arial,sans-serif;margin:24px;color:#222;max-width:1100px}
h1{font-size:22px}h2{font-size:18px;border-bottom:1px solid #ccc;padding-bottom:3px;
margin-top:32px}h3{font-size:15px}
table{border-collapse:collapse;margin:8px 0;font-size:13px}
td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f2f2f2}
td:first-child,th:first-child,td.l{text-align:left}
td.best{font-weight:bold;background:#e6f4e6}
.warn{border:2px solid #d9822b;background:#fff4e5;padding:8px 14px;margin:10px 0}
.ok{border:2px solid #5a9e5a;background:#eef8ee;padding:8px 14px;margin:10px 0}
.sim{color:#fff;background:#7a3fa0;padding:1px 6px;border-radius:3px;font-size:12px}
img{max-width:100%;border:1px solid #ddd}pre{background:#f7f7f7;padding:8px;font-size:12px;
overflow:auto;max-height:420px}code{font-size:12px}
"""


def esc(value: Any) -> str:
    return html.escape(str(value))


def img_tag(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode()
    return f'<img alt="{esc(alt)}" src="data:image/png;base64,{data}">'


def fmt_num(v: Any, digits: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        return f"{v:.{digits}g}" if abs(v) >= 1e4 or (v and abs(v) < 1e-3) else f"{v:.{digits}f}"
    return esc(v)


def kv_table(rows: Mapping[str, Any]) -> str:
    body = "".join(
        f'<tr><td class="l">{esc(k)}</td><td>{fmt_num(v)}</td></tr>' for k, v in rows.items()
    )
    return f"<table>{body}</table>"


def _warnings(runs: Sequence[Run]) -> str:
    items = [(r.label, w) for r in runs for w in r.warnings]
    if not items:
        return '<div class="ok">No warnings: nothing missing, no fault, no saturation.</div>'
    lis = "".join(f"<li><b>{esc(label)}</b>: {esc(w)}</li>" for label, w in items)
    return f'<div class="warn"><b>Warnings</b><ul>{lis}</ul></div>'


def _table(tab: dict[str, Any]) -> str:
    out = []
    for exp in tab["experiments"]:
        runs = exp["runs"]
        head = "".join(f"<th>{esc(r)}</th>" for r in runs)
        rows = []
        for row in exp["rows"]:
            cells = "".join(
                f'<td class="{"best" if r in row["best"] else ""}">{fmt_num(row["values"][r])}</td>'
                for r in runs
            )
            rows.append(
                f'<tr><td class="l">{esc(exp["trajectory"])}</td>'
                f'<td class="l">{esc(row["index"])} ({esc(row["unit"])})</td>{cells}</tr>'
            )
        out.append(
            f"<h3>{esc(exp['trajectory'])}</h3><table><tr><th>experiment</th><th>index</th>"
            f"{head}</tr>{''.join(rows)}</table>"
        )
    out.append("<p>Bold on green: the best (lowest) value of the row.</p>")
    return "".join(out)


def _intervals(res: dict[str, Any]) -> str:
    parts = []
    for who, ivs in res.get("faults", {}).items():
        if not ivs:
            parts.append(f"<p>{esc(who)}: none.</p>")
            continue
        rows = "".join(
            f"<tr><td>{iv['start_s']:.3f}</td><td>{iv['end_s']:.3f}</td><td>{iv['samples']}</td>"
            f'<td class="l">{esc(", ".join(iv["flags"]))}</td></tr>'
            for iv in ivs[:50]
        )
        more = f"<p>... and {len(ivs) - 50} more</p>" if len(ivs) > 50 else ""
        parts.append(
            f"<p>{esc(who)}: {len(ivs)} interval(s)</p><table><tr><th>from (s)</th>"
            f"<th>to (s)</th><th>samples</th><th>flags</th></tr>{rows}</table>{more}"
        )
    return "".join(parts)


def _steps(res: dict[str, Any]) -> str:
    steps = res.get("steps") or []
    if not steps:
        return "<p>No step in the reference.</p>"
    rows = "".join(
        f"<tr><td>{s['t_s']:.3f}</td><td>{s['step_mm']:.3f}</td><td>{s['band_mm']:.4f}</td>"
        f"<td>{fmt_num(s['settling_s'])}</td></tr>"
        for s in steps[:40]
    )
    return (
        "<table><tr><th>step at (s)</th><th>size (mm)</th><th>band (mm)</th>"
        f"<th>settling (s)</th></tr>{rows}</table>"
    )


def _loop(loop: dict[str, Any]) -> str:
    flat: dict[str, Any] = {}
    for k, v in loop.items():
        if k in ("messages", "sequence"):
            continue
        if isinstance(v, dict):
            for k2, v2 in v.items():
                if isinstance(v2, dict):
                    for k3, v3 in v2.items():
                        flat[f"{k} {k2} {k3}"] = v3
                else:
                    flat[f"{k} {k2}"] = v2
        else:
            flat[k] = v
    seq = loop.get("sequence") or {}
    seq_rows = "".join(
        f'<tr><td class="l">{esc(n)}</td><td>{g["messages"]}</td><td>{g["missing"]}</td>'
        f"<td>{g['duplicates']}</td></tr>"
        for n, g in seq.items()
    )
    msgs = loop.get("messages") or {}
    msg_rows = "".join(
        f'<tr><td class="l">{esc(n)}</td><td>{e.get("recorded")}</td><td>{e.get("sent", "-")}'
        f"</td><td>{e.get('missing', '-')}</td></tr>"
        for n, e in msgs.items()
    )
    out = kv_table(flat)
    if seq_rows:
        out += (
            "<table><tr><th>topic</th><th>messages</th><th>missing in sequence</th>"
            f"<th>duplicates</th></tr>{seq_rows}</table>"
        )
    if msg_rows:
        out += (
            "<table><tr><th>topic</th><th>recorded</th><th>sent (stats/)</th><th>missing</th>"
            f"</tr>{msg_rows}</table>"
        )
    return out


def _run_section(n: int, run: Run, page: bytes) -> str:
    res = run.results
    sim = ' <span class="sim">SIMULATED</span>' if run.simulated else ""
    m = res.get("metrics", {})
    obs = res.get("observer_error") or {}
    obs_rows = "".join(
        f'<tr><td class="l">{esc(k)}</td><td>{fmt_num(v["rms"])}</td>'
        f"<td>{fmt_num(v['max_abs'])}</td>"
        f'<td class="l">{esc(v["unit"])}</td></tr>'
        for k, v in obs.items()
    )
    obs_html = (
        "<table><tr><th>estimate - truth</th><th>RMS</th><th>max |.|</th><th>unit</th></tr>"
        f"{obs_rows}</table>"
        if obs_rows
        else "<p>No ground truth in this bag.</p>"
    )
    head = {
        "bag": res.get("bag"),
        "controller": res.get("controller"),
        "trajectory": res.get("trajectory"),
        "preset": res.get("preset"),
        "mode": res.get("mode") or "-",
        "git revision": res.get("git_revision") or "unknown",
        "recorded (UTC)": res.get("created_utc") or "-",
        "samples": res.get("samples"),
        "recovered": f"{res['recovered_fraction']:.1%}" if "recovered_fraction" in res else "-",
    }
    notes = "".join(f"<li>{esc(x)}</li>" for x in run.notes)
    topics = "".join(
        f'<tr><td class="l">{esc(k)}</td><td class="l">{esc(v["type"])}</td>'
        f"<td>{v['messages']}</td><td>{v['undecodable']}</td></tr>"
        for k, v in (res.get("topics") or {}).items()
    )
    params = yaml.safe_dump(res.get("parameters") or {}, sort_keys=False)
    return f"""
<h2 id="run{n}">Run {n}: {esc(run.label)}{sim}</h2>
{kv_table(head)}
{"<ul>" + notes + "</ul>" if notes else ""}
{img_tag(page, f"figures of {run.label}")}
<h3>Metrics</h3>{kv_table(m)}
<h3>Settling after each step (band {esc("2 %")} of the step)</h3>{_steps(res)}
<h3>Observer against ground truth</h3>{obs_html}
<h3>Faults and safe-command intervals</h3>{_intervals(res)}
<h3>Loop</h3>{_loop(res.get("loop") or {})}
<h3>Topics</h3><table><tr><th>topic</th><th>type</th><th>messages</th><th>undecodable</th></tr>
{topics}</table>
<details><summary>Parameters (from the bag's metadata)</summary><pre>{esc(params)}</pre></details>
"""


def write_report(
    path: Path,
    title: str,
    runs: Sequence[Run],
    pages: Mapping[str, bytes],
    overlays: Mapping[str, bytes],
    tab: dict[str, Any],
    extra: str = "",
) -> Path:
    """Write the report; ``extra`` is trusted HTML added after the tables."""
    when = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    toc = "".join(
        f'<li><a href="#run{n + 1}">{esc(r.label)}</a>{" (simulated)" if r.simulated else ""}</li>'
        for n, r in enumerate(runs)
    )
    over = "".join(
        f"<h3>{esc(traj)}</h3>{img_tag(png, f'overlay {traj}')}" for traj, png in overlays.items()
    )
    sections = "".join(_run_section(n + 1, r, pages[r.label]) for n, r in enumerate(runs))
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(title)}</title>
<style>{CSS}</style></head><body>
<h1>{esc(title)}</h1>
<p>{len(runs)} run(s), made {when}. Errors in mm, commands in V, times in s.</p>
<ol>{toc}</ol>
{_warnings(runs)}
<h2>Table (layout of the paper's Table 4)</h2>
{_table(tab)}
{extra}
{"<h2>Overlays</h2>" + over if over else ""}
{sections}
</body></html>
"""
    path.write_text(doc)
    return path
