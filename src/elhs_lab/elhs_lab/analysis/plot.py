"""PNG figures of closed-loop runs: position and reference, error with the PPF, command."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from elhs_core.runner import RunResult

__all__ = ["plot_run", "plot_runs"]

Series = dict[str, npt.NDArray[np.float64]]


def plot_runs(runs: Sequence[tuple[str, Series]], path: Path, title: str) -> None:
    """One figure, three panels, one line per run (mm and V for people)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ref_drawn = False
    for label, s in runs:
        t = s["t_s"]
        if not ref_drawn:
            axes[0].plot(t, s["reference_m"] * 1e3, "k--", lw=1.2, label="reference")
            axes[1].plot(t, s["ppf_upper_m"] * 1e3, "k:", lw=1.0, label="PPF bounds")
            axes[1].plot(t, s["ppf_lower_m"] * 1e3, "k:", lw=1.0)
            ref_drawn = True
        axes[0].plot(t, s["position_m"] * 1e3, lw=1.0, label=label)
        axes[1].plot(t, s["error_m"] * 1e3, lw=1.0, label=label)
        axes[2].plot(t, s["command_v"], lw=0.8, label=label)
        # |e| on a log scale: the errors of good and poor laws differ by decades
        axes[3].semilogy(t, np.maximum(np.abs(s["error_m"]) * 1e6, 0.1), lw=0.6, label=label)
    axes[0].set_ylabel("position (mm)")
    axes[1].set_ylabel("error x - x_d (mm)")
    axes[2].set_ylabel("valve command (V)")
    axes[3].set_ylabel("|e| (um, log)")
    axes[3].set_xlabel("time (s)")
    # the error panel shows the steady PPF band; the log panel shows everything
    rho_inf_mm = min(float(np.abs(s["ppf_lower_m"][-1])) for _, s in runs if len(s["t_s"])) * 1e3
    axes[1].set_ylim(-2.5 * rho_inf_mm, 2.5 * rho_inf_mm)
    lo, hi = axes[2].get_ylim()
    axes[2].set_ylim(max(lo, -10.5), min(hi, 10.5))
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_run(result: RunResult, path: Path) -> None:
    p = result.params
    m = result.metrics
    title = (
        f"{p.controller.name} on {p.trajectory.name} ({p.preset} preset): "
        f"RMSE {m.rmse_m * 1e3:.3f} mm, max |e| {m.max_abs_error_m * 1e3:.3f} mm"
    )
    plot_runs([(p.controller.name, result.series)], path, title)
