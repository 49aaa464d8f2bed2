"""Figures of recorded runs (matplotlib, Agg, PNG bytes), one style everywhere.

:func:`run_page`: one page per run like the paper's Fig. 6-8: position with reference,
tracking error with the PPF bounds, valve command (saturation and safe-command
intervals shaded), chamber pressures, disturbance estimate with its ground truth when
simulated, and for a real-time run the latency histogram. :func:`overlays`: the runs
of each trajectory on one page. Long series are drawn as their min/max envelope per
pixel column, so a 60 s run draws as fast as a 2 s one and no peak is lost.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from elhs_lab.bags.runstats import PLANT_NODES, node_stats, read_stats

if TYPE_CHECKING:
    from elhs_lab.analysis.run import Run

__all__ = [
    "compare_page",
    "envelope",
    "figure_png",
    "new_figure",
    "overlays",
    "plot_trace",
    "run_page",
    "style_axes",
]

F64 = npt.NDArray[np.float64]
DPI = 90
WIDTH_IN = 11.0
POINTS = 1600  # envelope bins per line
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf")


def envelope(t: F64, y: F64, bins: int = POINTS) -> tuple[F64, F64]:
    """(t, y) reduced to the min and max of ``bins`` equal slices (extremes kept)."""
    n = t.size
    if n <= 2 * bins:
        return t, y
    per = n // bins
    m = per * bins
    yb = y[:m].reshape(bins, per)
    tb = t[:m].reshape(bins, per)
    with np.errstate(all="ignore"):
        lo = np.nanmin(np.where(np.isfinite(yb), yb, np.nan), axis=1)
        hi = np.nanmax(np.where(np.isfinite(yb), yb, np.nan), axis=1)
    tt = np.repeat(tb[:, 0], 2)
    yy = np.empty(2 * bins)
    yy[0::2] = lo
    yy[1::2] = hi
    return np.concatenate([tt, t[m:]]), np.concatenate([yy, y[m:]])


def new_figure(rows: int, height_per_row: float = 1.9) -> Any:
    from matplotlib.figure import Figure

    height = 0.9 + height_per_row * rows
    fig = Figure(figsize=(WIDTH_IN, height), dpi=DPI)
    # fixed margins (constrained layout costs more than the drawing)
    fig.subplots_adjust(left=0.08, right=0.98, top=1 - 0.45 / height, bottom=0.45 / height,
                        hspace=0.32)  # fmt: skip
    return fig


def figure_png(fig: Any) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def style_axes(ax: Any, ylabel: str) -> None:
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.margins(x=0)


def plot_trace(ax: Any, t: F64, y: F64, **kw: Any) -> None:
    tt, yy = envelope(t, y)
    ax.plot(tt, yy, linewidth=0.9, **kw)


def _shade(ax: Any, intervals: Sequence[dict[str, Any]], color: str, label: str) -> None:
    for n, iv in enumerate(intervals[:500]):
        ax.axvspan(
            iv["start_s"],
            iv["end_s"],
            color=color,
            alpha=0.25,
            lw=0,
            label=label if not n else None,
        )


def run_page(run: Run) -> bytes:
    """One page per run: the paper's Fig. 6-8 panels for this run."""
    s = run.series
    t = s["t_s"]
    res = run.results
    has_p = "state.p1_pa" in s
    has_d = "estimate.disturbance_m_s3" in s
    latencies = _latencies(run)
    panels = 3 + has_p + has_d
    rows = panels + (latencies is not None)
    fig = new_figure(rows)
    axes = list(fig.subplots(rows, 1))
    for a in axes[1:panels]:
        a.sharex(axes[0])
    kind = "SIMULATED (what if)" if run.simulated else (run.mode or "recorded")
    fig.suptitle(
        f"{run.controller} on {run.trajectory}, preset {res.get('preset')}, {kind} - "
        f"{run.path.name}",
        fontsize=11,
    )
    i = 0
    ax = axes[i]
    if "state.position_m" in s:
        plot_trace(ax, t, s["state.position_m"] * 1e3, color=COLORS[0], label="position x")
    plot_trace(
        ax, t, s["status.reference_m"] * 1e3, color="k", linestyle="--", label="reference x_d"
    )
    style_axes(ax, "position (mm)")
    ax.legend(loc="upper right", fontsize=8)
    i += 1
    ax = axes[i]
    plot_trace(ax, t, s["status.error_m"] * 1e3, color=COLORS[1], label="error e = x - x_d")
    if "status.ppf_upper_m" in s and np.isfinite(s["status.ppf_upper_m"]).any():
        plot_trace(
            ax, t, s["status.ppf_upper_m"] * 1e3, color="0.4", linestyle=":", label="PPF bounds"
        )
        plot_trace(ax, t, s["status.ppf_lower_m"] * 1e3, color="0.4", linestyle=":")
        e = s["status.error_m"][np.isfinite(s["status.error_m"])] * 1e3
        if e.size:  # the funnel starts wide: scale to the error, show the bounds near it
            lim = max(3.0 * float(np.max(np.abs(e))), 1e-3)
            ax.set_ylim(-lim, lim)
    m = res.get("metrics", {})
    if m.get("rmse_mm") is not None:
        ax.set_title(
            f"RMSE {m['rmse_mm']:.4f} mm, max |e| {m['max_abs_error_mm']:.4f} mm, "
            f"outside PPF {m.get('time_outside_ppf_s') or 0:.3f} s",
            fontsize=9,
            loc="left",
        )
    style_axes(ax, "error (mm)")
    ax.legend(loc="upper right", fontsize=8)
    i += 1
    ax = axes[i]
    plot_trace(ax, t, s["status.command_v"], color=COLORS[2], label="command u")
    _shade(ax, res.get("saturated", []), "#ff7f0e", "saturated")
    faults = [iv for ivs in res.get("faults", {}).values() for iv in ivs]
    _shade(ax, faults, "#d62728", "fault / safe command")
    u_max = run.params.controller.u_max_v
    u = s["status.command_v"][np.isfinite(s["status.command_v"])]
    if u.size and float(np.max(np.abs(u))) > 0.5 * u_max:  # the limits, when near them
        ax.axhline(u_max, color="0.5", lw=0.6, ls="--")
        ax.axhline(-u_max, color="0.5", lw=0.6, ls="--")
    style_axes(ax, "command (V)")
    ax.legend(loc="upper right", fontsize=8)
    i += 1
    if has_p:
        ax = axes[i]
        plot_trace(ax, t, s["state.p1_pa"] / 1e6, color=COLORS[3], label="p1")
        plot_trace(ax, t, s["state.p2_pa"] / 1e6, color=COLORS[4], label="p2")
        style_axes(ax, "pressure (MPa)")
        ax.legend(loc="upper right", fontsize=8)
        i += 1
    if has_d:
        ax = axes[i]
        plot_trace(ax, t, s["estimate.disturbance_m_s3"], color=COLORS[5], label="EDO estimate")
        if "truth.lumped_disturbance_m_s3" in s:
            plot_trace(
                ax, t, s["truth.lumped_disturbance_m_s3"], color="k", ls="--", label="ground truth"
            )
        style_axes(ax, "disturbance (m/s^3)")
        ax.legend(loc="upper right", fontsize=8)
        i += 1
    for a in axes[: i - 1]:
        a.tick_params(labelbottom=False)
    axes[i - 1].set_xlabel("t (s)")
    if latencies is not None:
        ax = axes[i]
        values, what = latencies
        ax.hist(values, bins=80, color=COLORS[0])
        ax.set_yscale("log")
        ax.set_xlabel(f"{what} (us)")
        style_axes(ax, "samples")
        ax.margins(x=0.02)
    return figure_png(fig)


def _latencies(run: Run) -> tuple[F64, str] | None:
    if run.mode != "realtime":
        return None
    plant = node_stats(read_stats(run.path), *PLANT_NODES)
    if plant.get("latencies_us"):
        return np.asarray(plant["latencies_us"], float), "state -> command latency, plant clock"
    s = run.series
    if "command.log_ns" in s and "state.log_ns" in s:
        d = (s["command.log_ns"] - s["state.log_ns"]) / 1e3
        return d[np.isfinite(d)], "state -> command, recorder clock"
    return None


def overlays(runs: Sequence[Run]) -> dict[str, bytes]:
    """Per trajectory: position, error and command of its runs on one page."""
    groups: dict[str, list[Run]] = {}
    for r in runs:
        groups.setdefault(r.trajectory, []).append(r)
    out = {}
    for traj, members in groups.items():
        fig = new_figure(3, 2.2)
        axes = fig.subplots(3, 1, sharex=True)
        fig.suptitle(f"{traj}: {len(members)} run(s)", fontsize=11)
        ref_done = False
        for n, r in enumerate(members):
            s, c = r.series, COLORS[n % len(COLORS)]
            label = r.label + (" [simulated]" if r.simulated else "")
            if not ref_done:
                plot_trace(axes[0], s["t_s"], s["status.reference_m"] * 1e3, color="k", ls="--",
                      label="reference")  # fmt: skip
                ref_done = True
            y = s.get("state.position_m")
            if y is not None:
                plot_trace(axes[0], s["t_s"], y * 1e3, color=c, label=label)
            plot_trace(axes[1], s["t_s"], s["status.error_m"] * 1e3, color=c, label=label)
            plot_trace(axes[2], s["t_s"], s["status.command_v"], color=c, label=label)
        style_axes(axes[0], "position (mm)")
        style_axes(axes[1], "error (mm)")
        style_axes(axes[2], "command (V)")
        axes[2].set_xlabel("t (s)")
        for a in axes:
            a.legend(loc="upper right", fontsize=8)
        out[traj] = figure_png(fig)
    return out


def compare_page(t: F64, recorded: F64, rerun: F64, title: str, labels: tuple[str, str]) -> bytes:
    """Recorded command against a re-run's command, and their difference."""
    fig = new_figure(2, 2.2)
    axes = fig.subplots(2, 1, sharex=True)
    fig.suptitle(title, fontsize=11)
    plot_trace(axes[0], t, recorded, color=COLORS[0], label=labels[0])
    plot_trace(axes[0], t, rerun, color=COLORS[1], ls="--", label=labels[1])
    style_axes(axes[0], "command (V)")
    axes[0].legend(loc="upper right", fontsize=8)
    plot_trace(axes[1], t, rerun - recorded, color=COLORS[3], label=f"{labels[1]} - {labels[0]}")
    style_axes(axes[1], "difference (V)")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(loc="upper right", fontsize=8)
    return figure_png(fig)
