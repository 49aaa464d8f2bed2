"""What an identification needs from a bag, and the refusal of data it cannot use.

From the ``state`` stream (read by :func:`elhs_lab.analysis.analyze.load_run`, the analysis's
own reader): the measured position and chamber pressures at each sample k, and the
command the valve applied over [t_k, t_k+1] (``valve_command_v`` of sample k+1; the
controller's ``status.command_v`` where a bag lacks it). The parameters recorded in the
bag are not used, except the loop rate: the fit's prior and fixed values come from the
parameter file given to it (docs/identification.md).

Refused, with one line naming the bag and the reason (:class:`RefusedDataError`): fewer than
``MIN_DURATION_S`` of samples; position or a pressure missing or invalid in more than
``MAX_MISSING`` of them; the command at its limit more than ``MAX_SATURATED`` of the
time; less than ``MIN_BAND_RMS_V`` of command RMS within ``BAND_HZ`` (no excitation of
the valve's and the cylinder's dynamics); less than ``MIN_TRAVEL_M`` of rod travel.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt

from elhs_core.flags import FLAG_P1_INVALID, FLAG_P2_INVALID, FLAG_POSITION_INVALID
from elhs_core.params import SuiteParams

__all__ = [
    "BAND_HZ",
    "MAX_MISSING",
    "MAX_SATURATED",
    "MIN_BAND_RMS_V",
    "MIN_DURATION_S",
    "MIN_TRAVEL_M",
    "IdData",
    "RefusedDataError",
    "band_rms",
    "check",
    "from_arrays",
    "load_bag",
]

F64 = npt.NDArray[np.float64]

MIN_DURATION_S = 4.0
MAX_MISSING = 0.01
MAX_SATURATED = 0.5
BAND_HZ = (1.0, 80.0)
MIN_BAND_RMS_V = 0.01
MIN_TRAVEL_M = 0.5e-3


class RefusedDataError(Exception):
    """Data an identification cannot use: ``str()`` is one line, the source and why."""

    def __init__(self, source: str, why: str) -> None:
        super().__init__(f"{source}: {why}")
        self.source = source
        self.why = why


@dataclass(frozen=True)
class IdData:
    """Samples k = 0..n-1 of one record: ``u_v[k]`` is held over [t_k, t_k+1]."""

    source: str
    dt_s: float
    seq: npt.NDArray[np.int64]  # sample numbers (t = seq dt, the plant's clock)
    u_v: F64
    x_m: F64  # NaN where missing
    p1_pa: F64
    p2_pa: F64
    u_limit_v: float  # the command's saturation in that run
    # the commands held before sample 0 when the record is a part of a longer one: the
    # simulation runs them first, so the valve's electronics and spool (which depend on
    # the command alone) are where they were, not at rest, when the part starts
    u_lead_v: F64 = field(default_factory=lambda: np.zeros(0))

    @property
    def n(self) -> int:
        return int(self.seq.size)

    @property
    def duration_s(self) -> float:
        return self.n * self.dt_s

    @property
    def outputs(self) -> F64:
        """(n, 3): position, P1, P2."""
        return np.column_stack([self.x_m, self.p1_pa, self.p2_pa])

    def part(self, start: int, stop: int, label: str, lead_s: float = 0.5) -> IdData:
        """Samples [start, stop) as a record of their own, with up to ``lead_s`` of the
        commands before them as its lead-in."""
        sl = slice(start, stop)
        lead = max(0, start - round(lead_s / self.dt_s))
        return replace(
            self,
            source=f"{self.source} ({label})",
            u_lead_v=np.concatenate([self.u_lead_v, self.u_v])[
                self.u_lead_v.size + lead : self.u_lead_v.size + start
            ],
            seq=self.seq[sl],
            u_v=self.u_v[sl],
            x_m=self.x_m[sl],
            p1_pa=self.p1_pa[sl],
            p2_pa=self.p2_pa[sl],
        )


def from_arrays(
    source: str,
    dt_s: float,
    u_v: F64,
    x_m: F64,
    p1_pa: F64,
    p2_pa: F64,
    u_limit_v: float,
    seq0: int = 0,
) -> IdData:
    """A record from arrays (the command held after each sample)."""
    n = len(x_m)
    return IdData(
        source,
        dt_s,
        np.arange(seq0, seq0 + n, dtype=np.int64),
        np.asarray(u_v, dtype=np.float64),
        np.asarray(x_m, dtype=np.float64),
        np.asarray(p1_pa, dtype=np.float64),
        np.asarray(p2_pa, dtype=np.float64),
        u_limit_v,
    )


def load_bag(path: Path) -> tuple[IdData, SuiteParams]:
    """The record of a bag and the parameters recorded with it (for its loop rate)."""
    from elhs_lab.analysis.analyze import load_run

    run = load_run(path)
    s = run.series
    source = str(path)
    if "state.position_m" not in s:
        raise RefusedDataError(source, "no CylinderState stream: no measured position or pressures")
    flags = np.nan_to_num(s["state.flags"], nan=0.0).astype(np.int64)
    x = _masked(s["state.position_m"], flags & FLAG_POSITION_INVALID)
    p1 = _masked(s["state.p1_pa"], flags & FLAG_P1_INVALID)
    p2 = _masked(s["state.p2_pa"], flags & FLAG_P2_INVALID)
    applied = s["state.valve_command_v"]
    if np.isfinite(applied).any():
        u = np.append(applied[1:], np.nan)  # held over [t_k, t_k+1]: told at sample k+1
    else:
        u = s["status.command_v"].copy()
    u = _hold(u)
    limit = min(run.params.controller.u_max_v, run.params.plant.rated_voltage_v)
    seq = s["seq"].astype(np.int64)
    data = IdData(source, run.params.loop.period_s, seq, u, x, p1, p2, limit)
    return data, run.params


def _masked(values: F64, bad: npt.NDArray[np.int64]) -> F64:
    out = np.array(values, dtype=np.float64)
    out[bad != 0] = np.nan
    return out


def _hold(u: F64) -> F64:
    """Missing commands hold the last known one (0 V before the first)."""
    out = np.array(u, dtype=np.float64)
    ok = np.isfinite(out)
    if not ok.any():
        return np.zeros_like(out)
    idx = np.where(ok, np.arange(out.size), 0)
    np.maximum.accumulate(idx, out=idx)
    filled = out[idx]
    filled[: int(np.argmax(ok))] = 0.0
    return filled


def band_rms(u: F64, dt_s: float, band: tuple[float, float] = BAND_HZ) -> float:
    """RMS of ``u`` within ``band`` (Hz), from its spectrum (Parseval)."""
    v = u - np.mean(u)
    spec = np.fft.rfft(v)
    f = np.fft.rfftfreq(v.size, dt_s)
    inside = (f >= band[0]) & (f <= band[1])
    power = 2.0 * np.sum(np.abs(spec[inside]) ** 2) / v.size**2
    return float(np.sqrt(power))


def check(data: IdData, min_band_rms_v: float = MIN_BAND_RMS_V) -> None:
    """Refuse data the fit cannot use (module docstring); return quietly otherwise."""
    src = data.source
    if data.duration_s < MIN_DURATION_S:
        raise RefusedDataError(
            src, f"too short: {data.duration_s:.2f} s of samples, at least {MIN_DURATION_S:g} s"
        )
    for name, values in (("position_m", data.x_m), ("p1_pa", data.p1_pa), ("p2_pa", data.p2_pa)):
        missing = float(np.mean(~np.isfinite(values)))
        if missing > MAX_MISSING:
            raise RefusedDataError(
                src,
                f"{name} missing or invalid in {missing:.1%} of the samples (at most "
                f"{MAX_MISSING:.0%}); the fit needs position and both chamber pressures",
            )
    saturated = float(np.mean(np.abs(data.u_v) >= 0.99 * data.u_limit_v))
    if saturated > MAX_SATURATED:
        raise RefusedDataError(
            src,
            f"the command is at its limit (+-{data.u_limit_v:g} V) {saturated:.0%} of the time "
            f"(at most {MAX_SATURATED:.0%})",
        )
    rms = band_rms(data.u_v, data.dt_s)
    if rms < min_band_rms_v:
        raise RefusedDataError(
            src,
            f"no excitation in the band: {rms * 1e3:.2f} mV RMS of command within "
            f"{BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz, at least {min_band_rms_v * 1e3:g} mV (record "
            "trajectory.name: excitation)",
        )
    travel = float(np.nanmax(data.x_m) - np.nanmin(data.x_m))
    if travel < MIN_TRAVEL_M:
        raise RefusedDataError(
            src, f"the rod barely moved: {travel * 1e3:.3f} mm, at least {MIN_TRAVEL_M * 1e3:g} mm"
        )
