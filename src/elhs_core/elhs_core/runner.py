"""Offline closed loop: 1 kHz control, zero-order hold, plant sub-stepped (RK4).

Per sample k: the sensors are read, the estimator (differentiator + EDO) runs
with the command applied over the last period, the controller computes u_k,
and the plant advances one period with u_k held.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from elhs_core.assembly import make_controller, make_estimator, make_plant
from elhs_core.flags import FLAG_END_STOP
from elhs_core.metrics import TrackingMetrics, compute_metrics
from elhs_core.observer import EdoState
from elhs_core.params import SuiteParams
from elhs_core.valve_side import SAFE_COMMAND_V

__all__ = ["CHANNELS", "RunResult", "run_closed_loop"]

CHANNELS = (
    "t_s",
    "reference_m",
    "position_m",
    "position_true_m",
    "velocity_true_m_s",
    "velocity_est_m_s",
    "diff_velocity_m_s",
    "acceleration_est_m_s2",
    "p1_pa",
    "p2_pa",
    "error_m",
    "ppf_upper_m",
    "ppf_lower_m",
    "z1",
    "sliding_variable",
    "command_v",
    "command_unsaturated_v",
    "disturbance_est_m_s3",
    "adaptive_gain_m_s4",
    "flags",
)


@dataclass
class RunResult:
    params: SuiteParams
    series: dict[str, npt.NDArray[np.float64]]
    metrics: TrackingMetrics
    wall_time_s: float

    @property
    def realtime_factor(self) -> float:
        return self.params.loop.duration_s / self.wall_time_s


def run_closed_loop(
    params: SuiteParams,
    progress: Callable[[float], None] | None = None,
    divergence_limit_m: float = 0.05,
    oracle: bool = False,
) -> RunResult:
    """Run ``params.loop.duration_s`` of closed loop and score it (eq. 21 error, measured x).

    A run whose error leaves +-``divergence_limit_m`` or turns non-finite, or whose
    rod hits an end stop (on a real bench the test would be aborted), stops early
    and is reported ``diverged``; its series end there. ``oracle=True`` is for
    analysis only: the controller gets the simulator's true velocity, acceleration
    and lumped disturbance instead of the differentiator's and the EDO's estimates.
    """
    plant = make_plant(params)
    estimator = make_estimator(params)
    controller = make_controller(params)
    n = round(params.loop.duration_s * params.loop.rate_hz)
    rows: list[tuple[float, ...]] = []
    append = rows.append
    u_prev = SAFE_COMMAND_V
    report_every = max(1, n // 20)
    start = time.perf_counter()
    for k in range(n):
        y = plant.measure()
        pl = y.p1_pa - y.p2_pa
        est = estimator.update(y.position_m, pl, u_prev)
        if oracle:
            truth = plant.truth()
            edo = EdoState(
                truth.position_m,
                truth.velocity_m_s,
                truth.acceleration_m_s2,
                truth.lumped_disturbance_m_s3,
                0.0,
            )
            est = est._replace(
                diff_velocity_m_s=truth.velocity_m_s,
                diff_acceleration_m_s2=truth.acceleration_m_s2,
                edo=edo,
            )
        edo = est.edo
        out = controller.compute(
            y.t_s,
            y.position_m,
            pl,
            est.diff_velocity_m_s,
            est.diff_acceleration_m_s2,
            edo,
            0 if est.valid else 16,
        )
        append(
            (
                y.t_s,
                out.reference_m,
                y.position_m,
                plant.x,
                plant.v,
                edo.velocity_m_s,
                est.diff_velocity_m_s,
                edo.acceleration_m_s2,
                y.p1_pa,
                y.p2_pa,
                out.error_m,
                out.ppf_upper_m,
                out.ppf_lower_m,
                out.z1,
                out.sliding_variable,
                out.command_v,
                out.command_unsaturated_v,
                edo.disturbance_m_s3,
                edo.adaptive_gain_m_s4,
                float(out.flags),
            )
        )
        if not abs(out.error_m) < divergence_limit_m or y.flags & FLAG_END_STOP:
            break  # diverged: error beyond the limit, NaN, or the rod hit an end stop
        plant.step(out.command_v)
        u_prev = out.command_v
        if progress is not None and k % report_every == 0:
            progress(k / n)
    wall = time.perf_counter() - start
    data = np.array(rows, dtype=np.float64)
    series = {name: data[:, i] for i, name in enumerate(CHANNELS)}
    metrics = compute_metrics(
        series["t_s"],
        series["error_m"],
        series["command_v"],
        series["ppf_upper_m"],
        series["ppf_lower_m"],
        divergence_limit_m=divergence_limit_m,
    )
    if len(rows) < n and not metrics.diverged:
        metrics = _mark_diverged(metrics)
    return RunResult(params, series, metrics, wall)


def _mark_diverged(m: TrackingMetrics) -> TrackingMetrics:
    return dataclasses.replace(m, diverged=True)
