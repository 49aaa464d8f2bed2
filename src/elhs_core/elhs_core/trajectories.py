r"""Reference trajectories with analytic derivatives up to the third (section IV).

Every trajectory returns ``(r, r_dot, r_ddot, r_dddot)`` in m, m/s, m/s^2 and m/s^3
from :meth:`Trajectory.sample`. Time starts at 0; before that each trajectory rests at
its value at ``t = 0`` with zero derivatives (``sine`` and ``chirp`` start with a
non-zero acceleration, ``eq38`` with a non-zero jerk, as their formulas do). At an ideal
jump (``transition_s = 0``) the value is taken from the right, i.e. ``r`` at the jump
instant is the new level.

A controller follows its trajectory through :class:`BumplessStart` (docs/bridge.md): the
reference starts at the rod's measured position and joins the trajectory by a smooth
transition whose speed and acceleration stay within ``start_speed_max_m_s`` and
``start_acceleration_max_m_s2`` (10 mm in 1.1 s by default), so a run started away
from the trajectory's start, on the rig or on the simulator, has no step.

Shapes (``A`` = ``amplitude_m``, ``r0`` = ``offset_m``):

``square``
    Experiment 1: a square wave between ``r0`` and ``r0 + A`` (20 mm by default) with
    period ``period_s`` and ``duty`` the fraction of the period spent high. Each period
    starts low, so the system rests at ``r0`` for ``(1 - duty) * period_s`` before the
    first rise; falls happen at the period boundaries from the second period on.
``sine``
    Experiment 2, eq. 37: :math:`r = r_0 + A/2 + (A/2) \sin(2 \pi f t - \pi/2)`. With
    ``A = 20`` mm and ``f = 0.25`` Hz this is eq. 37 as printed,
    :math:`10 + 10 \sin(0.5 \pi t - \pi/2)` mm. The paper's text says 0.5 Hz, but
    0.5 pi rad/s in eq. 37 is 0.25 Hz; the equation is implemented as printed.
``eq38``
    Experiment 3, eq. 38 as printed: :math:`r = r_0 + (A/2)(1 - \cos(2 \pi f t))
    (1 - e^{-t})` with ``f = eq38_frequency_hz`` (0.5 Hz gives :math:`\cos(\pi t)`,
    i.e. :math:`10 (1 - \cos \pi t)(1 - e^{-t})` mm). The :math:`e^{-t}` keeps its
    printed 1 s time constant whatever ``f`` is. The paper's text calls experiment 3
    a chirp from 0.5 to 1 Hz; eq. 38 is not a chirp, see ``chirp`` for that reading.
``chirp``
    A linear chirp of ``A`` peak-to-peak: :math:`r = r_0 + (A/2)(1 - \cos\varphi)` with
    :math:`\varphi = 2\pi (f_0 t + (f_1 - f_0) t^2 / (2 T))` for :math:`t < T`
    (``chirp_duration_s``), so it starts at ``r0`` with zero velocity and its
    instantaneous frequency rises linearly from ``chirp_f0_hz`` to ``chirp_f1_hz``;
    after ``T`` the frequency stays at ``f1``. The sweep rate ends at ``T``, so the
    acceleration jumps there by :math:`(A/2) \sin\varphi(T)\, 2\pi (f_1 - f_0)/T`
    (at most 3.1 mm/s^2 with the defaults) and the jerk jumps too.
``pulse``
    One pulse from ``r0`` to ``r0 + A`` at ``pulse_start_s``, back at
    ``pulse_start_s + pulse_width_s`` (the pulse used in the paper's simulation).
``constant``
    ``value_m`` with zero derivatives (``offset_m`` is not used).
``excitation``
    For identification (docs/identification.md): a multisine of up to
    ``excitation_lines`` equal-amplitude lines, log-spaced harmonics of
    ``excitation_f_min_hz`` (its period is ``1 / excitation_f_min_hz``) up to
    ``excitation_f_max_hz``, Schroeder phases refined by iterative clipping to lower the
    crest factor, scaled to ``A`` peak-to-peak. It fades in over ``excitation_ramp_s``
    with the smoothstep below: :math:`r = r_0 + w(t) (A/2 + m(t))`, so it stays within
    ``[r0, r0 + A]`` (within 0.2 % of A, the peak search's grid) and starts at ``r0`` at
    rest. Run it with the low-gain ``pid``: above the loop's bandwidth the command is
    about ``kp (r - x)``, a flat spectrum up to ``excitation_f_max_hz``.

Smooth transitions: with ``transition_s > 0`` every jump of ``square`` and ``pulse``
becomes a move of that duration starting at the jump instant, shaped by
:math:`s(x) = 35 x^4 - 84 x^5 + 70 x^6 - 20 x^7`, whose first three derivatives vanish
at both ends, so velocity, acceleration and jerk are continuous and finite (peak
velocity :math:`2.19 A/\tau`, peak jerk :math:`52.5 A/\tau^3`). The paper uses ideal
jumps (``transition_s = 0``), where all derivatives are zero.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from elhs_core import schema
from elhs_core.errors import ParameterError
from elhs_core.schema import param

__all__ = [
    "TRAJECTORY_NAMES",
    "BumplessStart",
    "ChirpTrajectory",
    "ConstantTrajectory",
    "Eq38Trajectory",
    "ExcitationTrajectory",
    "PulseTrajectory",
    "SineTrajectory",
    "SquareTrajectory",
    "Trajectory",
    "TrajectoryParams",
    "excitation_design",
    "excitation_harmonics",
    "make_trajectory",
]

TRAJECTORY_NAMES: tuple[str, ...] = (
    "square",
    "sine",
    "eq38",
    "chirp",
    "pulse",
    "constant",
    "excitation",
)

Sample = tuple[float, float, float, float]
MAX_HARMONIC = 20000  # highest line of the excitation / its lowest
CLIP_ITERATIONS = 100  # crest-factor iterations of the excitation
CLIP_LEVEL = 1.2  # the excitation's clipping level, in RMS

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class TrajectoryParams:
    """Parameters of a reference trajectory; see the module docstring for the shapes.

    Attributes:
        name: one of :data:`TRAJECTORY_NAMES`.
        amplitude_m: peak-to-peak amplitude (20 mm); any finite value, negative flips.
        offset_m: level the trajectory starts from.
        period_s: square period.
        duty: fraction of the square period spent high, in (0, 1).
        transition_s: duration of each square/pulse jump; 0 = ideal jump.
        frequency_hz: sine frequency (0.25 Hz gives eq. 37).
        eq38_frequency_hz: frequency of the cosine in eq. 38 (0.5 Hz as printed).
        chirp_f0_hz: chirp start frequency.
        chirp_f1_hz: chirp end frequency, >= ``chirp_f0_hz``.
        chirp_duration_s: duration of the sweep.
        pulse_start_s: pulse rise instant, >= 0.
        pulse_width_s: pulse duration.
        value_m: constant value.
    """

    SECTION: ClassVar[str] = "trajectory"

    name: str = param(
        "sine",
        "reference shape (module elhs_core.trajectories)",
        choices=TRAJECTORY_NAMES,
        runtime=True,
    )
    amplitude_m: float = param(0.020, "peak-to-peak amplitude; negative flips", "m", runtime=True)
    offset_m: float = param(0.0, "level the trajectory starts from", "m", runtime=True)
    period_s: float = param(4.0, "square: period", "s", gt=0, runtime=True)
    duty: float = param(0.5, "square: fraction of the period spent high", gt=0, lt=1, runtime=True)
    transition_s: float = param(
        0.0, "square/pulse: duration of each jump (0: ideal jump)", "s", ge=0, runtime=True
    )
    frequency_hz: float = param(0.25, "sine frequency (0.25 Hz: eq. 37)", "Hz", gt=0, runtime=True)
    eq38_frequency_hz: float = param(
        0.5, "frequency of the cosine of eq. 38", "Hz", gt=0, runtime=True
    )
    chirp_f0_hz: float = param(0.5, "chirp start frequency", "Hz", gt=0, runtime=True)
    chirp_f1_hz: float = param(1.0, "chirp end frequency, >= chirp_f0_hz", "Hz", gt=0, runtime=True)
    chirp_duration_s: float = param(10.0, "duration of the chirp sweep", "s", gt=0, runtime=True)
    pulse_start_s: float = param(1.0, "pulse: rise instant", "s", ge=0, runtime=True)
    pulse_width_s: float = param(4.0, "pulse: duration", "s", gt=0, runtime=True)
    value_m: float = param(0.0, "constant: the value", "m", runtime=True)
    excitation_f_min_hz: float = param(
        0.1,
        "excitation: lowest line, and 1 / the multisine's period",
        "Hz",
        ge=0.01,
        le=100.0,
        runtime=True,
    )
    excitation_f_max_hz: float = param(
        80.0, "excitation: highest line", "Hz", gt=0, le=1000.0, runtime=True
    )
    excitation_lines: int = param(
        60, "excitation: number of log-spaced lines (at most)", ge=1, le=400, runtime=True
    )
    excitation_ramp_s: float = param(
        1.0, "excitation: fade-in from r0 at rest", "s", gt=0, runtime=True
    )
    start_speed_max_m_s: float = param(
        0.02,
        "bumpless start: largest speed of the transition from the measured position to "
        "the trajectory",
        "m/s",
        gt=0,
        runtime=True,
    )
    start_acceleration_max_m_s2: float = param(
        0.2,
        "bumpless start: largest acceleration of that transition",
        "m/s^2",
        gt=0,
        runtime=True,
    )
    start_tolerance_m: float = param(
        5e-5,
        "bumpless start: a measured position this close to the trajectory's start joins it "
        "at once (sensor noise; no transition)",
        "m",
        ge=0,
        runtime=True,
    )

    def __post_init__(self) -> None:
        """The declarations' checks, then the limits on ``transition_s`` that depend on
        other fields (square and pulse only)."""
        schema.validate(self)
        period, duty, transition = self.period_s, self.duty, self.transition_s
        f0, f1, width = self.chirp_f0_hz, self.chirp_f1_hz, self.pulse_width_s
        if f1 < f0:
            raise ParameterError(
                "trajectory.chirp_f1_hz", self.chirp_f1_hz, f"must be >= chirp_f0_hz ({f0})"
            )
        if self.excitation_f_max_hz <= self.excitation_f_min_hz:
            raise ParameterError(
                "trajectory.excitation_f_max_hz",
                self.excitation_f_max_hz,
                f"must be > excitation_f_min_hz ({self.excitation_f_min_hz})",
            )
        if self.excitation_f_max_hz / self.excitation_f_min_hz > MAX_HARMONIC:
            raise ParameterError(
                "trajectory.excitation_f_max_hz",
                self.excitation_f_max_hz,
                f"must be <= {MAX_HARMONIC} x excitation_f_min_hz ({self.excitation_f_min_hz})",
            )
        if self.name == "square":
            limit = min(duty, 1.0 - duty) * period
            if transition > limit:
                raise ParameterError(
                    "trajectory.transition_s",
                    self.transition_s,
                    f"must be <= {limit} s, the shorter of the high and low times",
                )
        elif self.name == "pulse" and transition > width:
            raise ParameterError(
                "trajectory.transition_s",
                self.transition_s,
                f"must be <= pulse_width_s ({width} s)",
            )


def _check_time(t: float) -> None:
    if not math.isfinite(t):
        raise ValueError(f"trajectory time t = {t!r}: must be a finite number of seconds")


def _smooth(x: float) -> tuple[float, float, float, float]:
    """Septic smoothstep on [0, 1] and its first three derivatives in ``x``."""
    x2 = x * x
    s = x2 * x2 * (35.0 - x * (84.0 - x * (70.0 - 20.0 * x)))
    u = x * (1.0 - x)
    s1 = 140.0 * u * u * u
    s2 = 420.0 * u * u * (1.0 - 2.0 * x)
    s3 = 840.0 * u * (5.0 * x2 - 5.0 * x + 1.0)
    return s, s1, s2, s3


def _move(start: float, step: float, elapsed: float, tau: float) -> Sample:
    """Smooth move by ``step`` from ``start``, ``elapsed`` seconds into a ``tau`` move."""
    s, s1, s2, s3 = _smooth(elapsed / tau)
    return (
        start + step * s,
        step * s1 / tau,
        step * s2 / (tau * tau),
        step * s3 / (tau * tau * tau),
    )


class Trajectory(ABC):
    """A reference trajectory: :meth:`sample` gives value and three derivatives."""

    __slots__ = ("params",)

    def __init__(self, params: TrajectoryParams) -> None:
        self.params = params

    @abstractmethod
    def sample(self, t: float) -> Sample:
        """Return ``(r m, r_dot m/s, r_ddot m/s^2, r_dddot m/s^3)`` at time ``t`` s.

        Raises ``ValueError`` for a non-finite ``t``.
        """

    def jump_times(self, t_end: float) -> list[float]:
        """Instants in ``[0, t_end]`` where the trajectory jumps (starts a transition)."""
        return []


class SquareTrajectory(Trajectory):
    """Square wave of experiment 1; starts low, rises after ``(1 - duty) * period``."""

    __slots__ = ("_amp", "_low", "_period", "_rise", "_tau")

    def __init__(self, params: TrajectoryParams) -> None:
        super().__init__(params)
        self._amp = float(params.amplitude_m)
        self._low = float(params.offset_m)
        self._period = float(params.period_s)
        self._rise = (1.0 - float(params.duty)) * self._period
        self._tau = float(params.transition_s)

    def sample(self, t: float) -> Sample:
        _check_time(t)
        if t <= 0.0:
            return (self._low, 0.0, 0.0, 0.0)
        period = self._period
        k = math.floor(t / period)
        phase = t - k * period
        if phase < 0.0:
            phase += period
            k -= 1
        elif phase >= period:
            phase -= period
            k += 1
        tau = self._tau
        if phase < self._rise:
            if tau > 0.0 and k >= 1 and phase < tau:
                return _move(self._low + self._amp, -self._amp, phase, tau)
            return (self._low, 0.0, 0.0, 0.0)
        since_rise = phase - self._rise
        if tau > 0.0 and since_rise < tau:
            return _move(self._low, self._amp, since_rise, tau)
        return (self._low + self._amp, 0.0, 0.0, 0.0)

    def jump_times(self, t_end: float) -> list[float]:
        """Rises at ``k T + (1 - duty) T`` and falls at ``(k + 1) T`` up to ``t_end``."""
        times: list[float] = []
        k = 0
        while True:
            rise = k * self._period + self._rise
            if rise > t_end:
                break
            times.append(rise)
            fall = (k + 1) * self._period
            if fall > t_end:
                break
            times.append(fall)
            k += 1
        return times


class PulseTrajectory(Trajectory):
    """A single pulse of height ``amplitude_m`` from ``pulse_start_s``."""

    __slots__ = ("_amp", "_fall", "_low", "_start", "_tau")

    def __init__(self, params: TrajectoryParams) -> None:
        super().__init__(params)
        self._amp = float(params.amplitude_m)
        self._low = float(params.offset_m)
        self._start = float(params.pulse_start_s)
        self._fall = self._start + float(params.pulse_width_s)
        self._tau = float(params.transition_s)

    def sample(self, t: float) -> Sample:
        _check_time(t)
        tau = self._tau
        if t < self._start or t < 0.0:
            return (self._low, 0.0, 0.0, 0.0)
        if t < self._fall:
            since_rise = t - self._start
            if tau > 0.0 and since_rise < tau:
                return _move(self._low, self._amp, since_rise, tau)
            return (self._low + self._amp, 0.0, 0.0, 0.0)
        since_fall = t - self._fall
        if tau > 0.0 and since_fall < tau:
            return _move(self._low + self._amp, -self._amp, since_fall, tau)
        return (self._low, 0.0, 0.0, 0.0)

    def jump_times(self, t_end: float) -> list[float]:
        """Return the rise and fall instants that are <= ``t_end``."""
        return [x for x in (self._start, self._fall) if x <= t_end]


class SineTrajectory(Trajectory):
    """Eq. 37: ``r0 + A/2 + (A/2) sin(2 pi f t - pi/2)``, i.e. ``r0 + (A/2)(1 - cos)``."""

    __slots__ = ("_half", "_offset", "_omega")

    def __init__(self, params: TrajectoryParams) -> None:
        super().__init__(params)
        self._half = 0.5 * float(params.amplitude_m)
        self._offset = float(params.offset_m)
        self._omega = _TWO_PI * float(params.frequency_hz)

    def sample(self, t: float) -> Sample:
        _check_time(t)
        if t <= 0.0:
            return (self._offset, 0.0, 0.0, 0.0)
        w = self._omega
        h = self._half
        c = math.cos(w * t)
        s = math.sin(w * t)
        return (self._offset + h * (1.0 - c), h * w * s, h * w * w * c, -h * w * w * w * s)


class Eq38Trajectory(Trajectory):
    """Eq. 38: ``r0 + (A/2)(1 - cos(2 pi f t))(1 - exp(-t))``; product-rule derivatives."""

    __slots__ = ("_half", "_offset", "_omega")

    def __init__(self, params: TrajectoryParams) -> None:
        super().__init__(params)
        self._half = 0.5 * float(params.amplitude_m)
        self._offset = float(params.offset_m)
        self._omega = _TWO_PI * float(params.eq38_frequency_hz)

    def sample(self, t: float) -> Sample:
        _check_time(t)
        if t <= 0.0:
            return (self._offset, 0.0, 0.0, 0.0)
        w = self._omega
        c = math.cos(w * t)
        s = math.sin(w * t)
        # g = 1 - cos(wt) and its derivatives; h = 1 - exp(-t) and its derivatives.
        g0, g1, g2, g3 = 1.0 - c, w * s, w * w * c, -w * w * w * s
        e = math.exp(-t)
        h0, h1, h2, h3 = 1.0 - e, e, -e, e
        k = self._half
        return (
            self._offset + k * g0 * h0,
            k * (g1 * h0 + g0 * h1),
            k * (g2 * h0 + 2.0 * g1 * h1 + g0 * h2),
            k * (g3 * h0 + 3.0 * g2 * h1 + 3.0 * g1 * h2 + g0 * h3),
        )


class ChirpTrajectory(Trajectory):
    """Linear chirp ``r0 + (A/2)(1 - cos phi)`` from ``chirp_f0_hz`` to ``chirp_f1_hz``."""

    __slots__ = ("_duration", "_f0", "_f1", "_half", "_offset", "_phase_end")

    def __init__(self, params: TrajectoryParams) -> None:
        super().__init__(params)
        self._half = 0.5 * float(params.amplitude_m)
        self._offset = float(params.offset_m)
        self._f0 = float(params.chirp_f0_hz)
        self._f1 = float(params.chirp_f1_hz)
        self._duration = float(params.chirp_duration_s)
        self._phase_end = _TWO_PI * 0.5 * (self._f0 + self._f1) * self._duration

    def instantaneous_frequency_hz(self, t: float) -> float:
        """``dphi/dt / (2 pi)``: f0 at t = 0, linear to f1 at the end of the sweep."""
        if t <= 0.0:
            return self._f0
        if t >= self._duration:
            return self._f1
        return self._f0 + (self._f1 - self._f0) * t / self._duration

    def sample(self, t: float) -> Sample:
        _check_time(t)
        if t <= 0.0:
            return (self._offset, 0.0, 0.0, 0.0)
        duration = self._duration
        if t < duration:
            sweep = (self._f1 - self._f0) / duration
            phi = _TWO_PI * (self._f0 * t + 0.5 * sweep * t * t)
            w = _TWO_PI * (self._f0 + sweep * t)
            wd = _TWO_PI * sweep
        else:
            w = _TWO_PI * self._f1
            phi = self._phase_end + w * (t - duration)
            wd = 0.0
        c = math.cos(phi)
        s = math.sin(phi)
        h = self._half
        return (
            self._offset + h * (1.0 - c),
            h * s * w,
            h * (c * w * w + s * wd),
            h * (3.0 * c * w * wd - s * w * w * w),
        )


class ConstantTrajectory(Trajectory):
    """``value_m`` for all time."""

    __slots__ = ("_value",)

    def __init__(self, params: TrajectoryParams) -> None:
        super().__init__(params)
        self._value = float(params.value_m)

    def sample(self, t: float) -> Sample:
        _check_time(t)
        return (self._value, 0.0, 0.0, 0.0)


def excitation_harmonics(f_min_hz: float, f_max_hz: float, lines: int) -> tuple[int, ...]:
    """Harmonics of ``f_min_hz`` of the excitation: ``lines`` log-spaced ones from 1 to
    ``f_max_hz / f_min_hz``, duplicates at the low end dropped."""
    k_max = max(1, math.floor(f_max_hz / f_min_hz + 1e-9))
    grid = np.round(np.logspace(0.0, math.log10(k_max), lines)) if lines > 1 else [k_max]
    return tuple(int(k) for k in np.unique(np.asarray(grid, dtype=np.int64)))


@lru_cache(maxsize=16)
def excitation_design(
    f_min_hz: float, f_max_hz: float, lines: int
) -> tuple[tuple[int, ...], tuple[float, ...], float, float]:
    """(harmonics, phases, max, min) of the unit-amplitude multisine sum cos(k w0 t + phi).

    Schroeder phases phi_i = -pi i (i - 1) / n, then iterative clipping at ``CLIP_LEVEL``
    times the RMS with the amplitudes re-imposed (Van der Ouderaa et al., 1988), keeping
    the phases of the lowest crest factor (2.5 for the 49 lines of the defaults, 4.5 with
    Schroeder's alone). Max and min are taken on 40 samples per period of the highest
    line.
    """
    ks = np.array(excitation_harmonics(f_min_hz, f_max_hz, lines))
    n = ks.size
    size = 1 << max(8, math.ceil(math.log2(40 * int(ks[-1]))))
    phases = -math.pi * np.arange(n) * np.arange(1, n + 1) / n

    def signal(phi: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        spec = np.zeros(size // 2 + 1, dtype=np.complex128)
        spec[ks] = np.exp(1j * phi) * (size / 2)
        return np.fft.irfft(spec, size)

    rms = math.sqrt(n / 2.0)
    best, best_peak = phases, math.inf
    for _ in range(CLIP_ITERATIONS if n > 2 else 1):
        x = signal(phases)
        peak = float(np.max(np.abs(x)))
        if peak < best_peak:
            best, best_peak = phases, peak
        clipped = np.clip(x, -CLIP_LEVEL * rms, CLIP_LEVEL * rms)
        phases = np.angle(np.fft.rfft(clipped)[ks])
    x = signal(best)
    return tuple(ks.tolist()), tuple(best.tolist()), float(x.max()), float(x.min())


class ExcitationTrajectory(Trajectory):
    """The identification multisine ``r0 + w(t) (A/2 + m(t))`` (see the module docstring)."""

    __slots__ = ("_amp", "_base", "_half", "_offset", "_omega", "_period", "_phase", "_ramp")

    def __init__(self, params: TrajectoryParams) -> None:
        super().__init__(params)
        p = params
        ks, phases, top, bottom = excitation_design(
            p.excitation_f_min_hz, p.excitation_f_max_hz, p.excitation_lines
        )
        amp = float(p.amplitude_m)
        a = amp / (top - bottom)  # per-line amplitude, signed: A < 0 flips
        self._amp = a
        self._half = 0.5 * amp
        self._base = -a * 0.5 * (top + bottom)  # centres m(t) on its mid-range
        self._offset = float(p.offset_m)
        self._omega = _TWO_PI * p.excitation_f_min_hz * np.array(ks, dtype=np.float64)
        self._phase = np.array(phases, dtype=np.float64)
        self._period = 1.0 / p.excitation_f_min_hz
        self._ramp = float(p.excitation_ramp_s)

    @property
    def frequencies_hz(self) -> npt.NDArray[np.float64]:
        """The lines' frequencies."""
        return self._omega / _TWO_PI

    def sample(self, t: float) -> Sample:
        _check_time(t)
        if t <= 0.0:
            return (self._offset, 0.0, 0.0, 0.0)
        w = self._omega
        arg = w * math.fmod(t, self._period) + self._phase
        c, s = np.cos(arg), np.sin(arg)
        a = self._amp
        g0 = self._half + self._base + a * float(c.sum())
        wc, ws = w * c, w * s
        g1 = -a * float(ws.sum())
        g2 = -a * float((w * wc).sum())
        g3 = a * float((w * w * ws).sum())
        if t >= self._ramp:
            return (self._offset + g0, g1, g2, g3)
        tau = self._ramp
        k0, k1, k2, k3 = _smooth(t / tau)
        k1, k2, k3 = k1 / tau, k2 / (tau * tau), k3 / (tau * tau * tau)
        return (
            self._offset + k0 * g0,
            k1 * g0 + k0 * g1,
            k2 * g0 + 2.0 * k1 * g1 + k0 * g2,
            k3 * g0 + 3.0 * k2 * g1 + 3.0 * k1 * g2 + k0 * g3,
        )


_CLASSES: dict[str, type[Trajectory]] = {
    "square": SquareTrajectory,
    "sine": SineTrajectory,
    "eq38": Eq38Trajectory,
    "chirp": ChirpTrajectory,
    "pulse": PulseTrajectory,
    "constant": ConstantTrajectory,
    "excitation": ExcitationTrajectory,
}


# The largest |s'| and |s''| of :func:`_smooth` on [0, 1]: with t = 1 - 2x,
# s' = 140 (x (1 - x))^3 peaks at x = 1/2 (35/16), s'' = 26.25 t (1 - t^2)^2 at
# t = 1/sqrt(5) (26.25 x 0.64 / sqrt(5) = 7.513).
_S1_MAX = 35.0 / 16.0
_S2_MAX = 26.25 * 0.64 / math.sqrt(5.0)


class BumplessStart:
    """A trajectory joined from the measured position (docs/bridge.md).

    :meth:`anchor` at the first control step, with the measured position ``x0`` at
    ``t0``: the reference is the trajectory plus an offset ``d0 = x0 - r(t0)`` that
    fades to 0 by :func:`_smooth` over ``T``, the shortest time in which the offset's
    own speed and acceleration stay within ``start_speed_max_m_s`` and
    ``start_acceleration_max_m_s2``. The reference thus starts where the rod is and
    has no step, whatever the trajectory's start. An offset within
    ``start_tolerance_m`` (the sensor's noise) is no transition: the trajectory as is.
    """

    def __init__(self, trajectory: Trajectory, params: TrajectoryParams) -> None:
        self.trajectory = trajectory
        self.params = params
        self.t0 = 0.0
        self.offset_m = 0.0
        self.duration_s = 0.0
        self.anchored = False

    def anchor(self, t0: float, position_m: float) -> None:
        """Start the transition at ``t0`` from ``position_m`` (once; a non-finite
        position leaves it for the next call)."""
        if self.anchored or not (math.isfinite(t0) and math.isfinite(position_m)):
            return
        self.anchored = True
        d0 = position_m - self.trajectory.sample(t0)[0]
        p = self.params
        if not abs(d0) > p.start_tolerance_m:
            return
        self.t0 = t0
        self.offset_m = d0
        self.duration_s = max(
            _S1_MAX * abs(d0) / p.start_speed_max_m_s,
            math.sqrt(_S2_MAX * abs(d0) / p.start_acceleration_max_m_s2),
        )

    def sample(self, t: float) -> Sample:
        """The trajectory's sample plus the fading offset (module docstring units)."""
        r, rd, rdd, rddd = self.trajectory.sample(t)
        elapsed = t - self.t0
        if self.duration_s == 0.0 or not 0.0 <= elapsed < self.duration_s:
            return r, rd, rdd, rddd
        d, dd, ddd, dddd = _move(self.offset_m, -self.offset_m, elapsed, self.duration_s)
        return r + d, rd + dd, rdd + ddd, rddd + dddd

    def jump_times(self, t_end: float) -> list[float]:
        return self.trajectory.jump_times(t_end)

    def continue_from(self, previous: BumplessStart) -> None:
        """Go on with ``previous``'s transition (a controller switched mid-run: the
        reference is the new trajectory plus the offset still fading, not a new start)."""
        self.t0 = previous.t0
        self.offset_m = previous.offset_m
        self.duration_s = previous.duration_s
        self.anchored = previous.anchored


def make_trajectory(params: TrajectoryParams) -> Trajectory:
    """Build the trajectory named by ``params.name``."""
    return _CLASSES[params.name](params)
