"""Commissioning a rig: each step's measurements judged against its limits (ROS-free).

``make commission RIG=<file>`` (:mod:`elhs_bringup.commission`) measures over the
bridge; this module decides. The steps, in order (docs/commissioning.md):

1. :attr:`Step.BUS`: the sensor frames at the sample rate, none refused (CRC, alive
   counter, length, sequence), the bus load the DBC's frames give;
2. :attr:`Step.SENSORS`: every channel at rest, raw volts and calibrated value, valid,
   plausible (supply near the model's, chambers neither dead nor above supply, the rod
   inside the soft stroke) and quiet;
3. :attr:`Step.DAQ_WATCHDOG`: the commands stop, and the DAQ must cut its output by its
   own watchdog within the configured time;
4. :attr:`Step.ESTOP`: ``estop`` true gives the safe command at once and arming is
   refused until it is cleared;
5. :attr:`Step.POLARITY`: small open-loop pulses; the rod and the pressures must move
   the expected way (positive volts extend: P1 rises, P2 falls);
6. :attr:`Step.FIRST_MOTION`: PID with conservative gains on a small slow sine.

A failed step names its likely cause (:class:`Cause`) and what to check
(:data:`ADVICE`); the run stops there.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "ADVICE",
    "ESTOP_PERIODS",
    "Cause",
    "Check",
    "Pulse",
    "Step",
    "StepResult",
    "judge_bus",
    "judge_estop",
    "judge_first_motion",
    "judge_polarity",
    "judge_rest",
    "judge_watchdog",
    "two_point_calibration",
]

F64 = npt.NDArray[np.float64]
CHANNEL_NAMES = {"position_m": "position", "p1_pa": "P1", "p2_pa": "P2", "supply_pa": "supply"}
ESTOP_PERIODS = 10  # estop -> the safe command seen on `state`, at most (samples)


class Step(enum.Enum):
    BUS = "bus"
    SENSORS = "sensors at rest"
    DAQ_WATCHDOG = "DAQ output watchdog"
    ESTOP = "estop"
    POLARITY = "polarity and gain"
    FIRST_MOTION = "first closed-loop motion"


class Cause(enum.Enum):
    """The likely cause of a failed step."""

    NO_FRAMES = "no sensor frames"
    FRAME_RATE = "sensor frames not at the sample rate"
    FRAME_ERRORS = "sensor frames refused"
    CHANNEL_INVALID = "a channel outside its valid voltage window"
    SENSOR_DEAD = "a pressure transducer reads nothing"
    SUPPLY_OFF = "supply pressure away from the model's"
    PRESSURE_HIGH = "a pressure above supply"
    POSITION_OFF = "the rod reads outside the soft stroke"
    NOISY = "a channel too noisy at rest"
    WATCHDOG_OFF = "the DAQ's output watchdog did not cut the output"
    WATCHDOG_LATE = "the DAQ's output watchdog cut the output late"
    ESTOP_IGNORED = "estop did not give the safe command"
    ESTOP_ARMS = "the bridge armed with estop set"
    VALVE_REVERSED = "the rod moved against the command"
    PRESSURES_SWAPPED = "P1 and P2 answered the wrong way round"
    NO_MOTION = "the rod did not move on a pulse"
    LIMIT = "a limit was reached during the step"
    BRIDGE_FAULT = "the bridge latched a fault during the step"
    TRACKING = "the first closed-loop motion did not track"
    RUN_FAILED = "the first closed-loop run failed"


ADVICE: Mapping[Cause, str] = {
    Cause.NO_FRAMES: "check the CAN cable, the 120 ohm termination at both ends, the "
    "bitrate (bridge.bitrate) and that the DAQ is powered",
    Cause.FRAME_RATE: "check the DAQ's sample rate against loop.rate_hz and the bus load",
    Cause.FRAME_ERRORS: "check the termination and the bitrate, that the DBC file is the "
    "DAQ's, and that no other node sends the DAQ's frame ids",
    Cause.CHANNEL_INVALID: "a broken wire or a failed sensor: check its supply and its "
    "wiring, then bridge.<channel>_min_v / _max_v",
    Cause.SENSOR_DEAD: "a dead transducer or its wire (reads 0 with the supply up): check "
    "its connector and supply",
    Cause.SUPPLY_OFF: "is the pump on and the supply at its set pressure? Else check the "
    "supply transducer's calibration (bridge.supply_gain, supply_offset_v) and "
    "model.supply_pressure_pa",
    Cause.PRESSURE_HIGH: "a transducer's calibration (bridge.p1_gain, p2_gain) or a "
    "channel wired to the wrong transducer",
    Cause.POSITION_OFF: "the rod against an end, or the position calibration wrong "
    "(bridge.position_offset_v, position_gain): move the rod inside the soft stroke by "
    "hand with the pump off, or calibrate (--calibrate)",
    Cause.NOISY: "shielding and grounding of that channel's cable",
    Cause.WATCHDOG_OFF: "the DAQ's watchdog is disabled or DAQ_CONFIG is not reaching it: "
    "never run this rig until it is fixed",
    Cause.WATCHDOG_LATE: "the DAQ's watchdog time (bridge.output_watchdog_ms) and its firmware",
    Cause.ESTOP_IGNORED: "the estop topic is not reaching the bridge (namespace, node)",
    Cause.ESTOP_ARMS: "a bridge defect: report it; do not use the rig",
    Cause.VALVE_REVERSED: "the valve's command wires reversed (or a reversed position "
    "sensor, bridge.position_gain's sign): swap the valve's command polarity",
    Cause.PRESSURES_SWAPPED: "P1 and P2 swapped: swap the transducers' connectors (or "
    "bridge.p1_* and p2_*)",
    Cause.NO_MOTION: "pump off, blocking valve closed, hydraulic enable not wired, or "
    "the pulse too small for the valve's null (raise the pulse with care)",
    Cause.LIMIT: "the rod reached the soft stroke or a pressure trip: start from the "
    "middle of the stroke",
    Cause.BRIDGE_FAULT: "see the bridge's fault on bridge_status and in docs/bridge.md",
    Cause.RUN_FAILED: "its line says why: safety events (a watchdog, the controller's safe "
    "commands on stale states) mean a fault latched or the bench PC missed the loop's "
    "deadlines (docs/bridge.md, troubleshooting)",
    Cause.TRACKING: "check the polarity step's gain, the model (make identify RIG=...) "
    "and the conservative gains",
}


@dataclass(frozen=True)
class Check:
    """One measured quantity against its limit."""

    name: str
    value: float
    unit: str
    limit: str
    passed: bool

    def line(self) -> str:
        v = "n/a" if not math.isfinite(self.value) else f"{self.value:.4g}"
        unit = f" {self.unit}" if self.unit else ""
        return f"{'ok' if self.passed else 'FAIL'}: {self.name} = {v}{unit} ({self.limit})"


@dataclass(frozen=True)
class StepResult:
    step: Step
    checks: tuple[Check, ...]
    cause: Cause | None = None
    message: str = ""

    @property
    def passed(self) -> bool:
        return self.cause is None and all(c.passed for c in self.checks)

    @property
    def advice(self) -> str:
        return ADVICE[self.cause] if self.cause is not None else ""


def _result(step: Step, checks: list[Check], failures: list[tuple[Cause, str]]) -> StepResult:
    if failures:
        cause, message = failures[0]
        return StepResult(step, tuple(checks), cause, message)
    return StepResult(step, tuple(checks))


# -- 1. bus -------------------------------------------------------------------------------
def judge_bus(
    elapsed_s: float,
    samples: int,
    frames_received: int,
    frames_used: int,
    refused: Mapping[str, int],
    rate_hz: float,
    expected_load: float,
    measured_load: float,
) -> StepResult:
    """Sample rate, frames per sample, refusals by reason, and the bus load measured
    from the frame counts against the DBC's (fractions of the bitrate,
    :func:`elhs_daq_bridge.frames.bus_load`)."""
    rate = samples / elapsed_s if elapsed_s > 0 else 0.0
    per_sample = frames_used / samples if samples else 0.0
    bad = sum(refused.values())
    checks = [
        Check(
            "sample rate",
            rate,
            "Hz",
            f"{rate_hz:g} Hz +- 2 %",
            abs(rate - rate_hz) <= 0.02 * rate_hz,
        ),
        Check(
            "sensor frames used per sample",
            per_sample,
            "",
            ">= 2 (DAQ_SENSORS_A and B)",
            per_sample >= 1.98,
        ),
        Check(
            "frames refused",
            bad,
            "",
            "0 (" + ", ".join(f"{k} {v}" for k, v in refused.items() if v) + ")" if bad else "0",
            bad == 0,
        ),
        Check(
            "bus load",
            100 * measured_load,
            "%",
            f"the DBC's frames give {100 * expected_load:.1f} % +- 20 %",
            abs(measured_load - expected_load) <= 0.2 * expected_load,
        ),
    ]
    failures: list[tuple[Cause, str]] = []
    if samples == 0 or frames_received == 0:
        failures.append((Cause.NO_FRAMES, f"no sample in {elapsed_s:.1f} s"))
    elif bad:
        failures.append((Cause.FRAME_ERRORS, f"{bad} sensor frames refused in {elapsed_s:.1f} s"))
    elif not checks[0].passed or not checks[1].passed:
        failures.append((Cause.FRAME_RATE, f"{rate:.1f} samples/s for {rate_hz:g}"))
    elif not checks[3].passed:
        failures.append(
            (
                Cause.FRAME_RATE,
                f"bus load {100 * measured_load:.1f} % for {100 * expected_load:.1f} %",
            )
        )
    return _result(Step.BUS, checks, failures)


# -- 2. sensors at rest -------------------------------------------------------------------
def judge_rest(
    values: Mapping[str, F64],
    volts: Mapping[str, float],
    invalid: Mapping[str, int],
    soft_stroke_m: tuple[float, float],
    supply_pa: float,
    supply_margin_pa: float,
    supply_tolerance: float = 0.15,
    dead_fraction: float = 0.02,
    noise_max: Mapping[str, float] | None = None,
) -> StepResult:
    """``values``: position_m, p1_pa, p2_pa, supply_pa at rest; ``volts``: their raw
    volts (means); ``invalid``: samples flagged invalid per channel."""
    noise_max = noise_max or {
        "position_m": 50e-6,
        "p1_pa": 0.2e6,
        "p2_pa": 0.2e6,
        "supply_pa": 0.2e6,
    }
    mean = {k: float(np.mean(v)) if len(v) else math.nan for k, v in values.items()}
    std = {k: float(np.std(v)) if len(v) else math.nan for k, v in values.items()}
    lo, hi = soft_stroke_m
    sup = mean["supply_pa"]
    checks: list[Check] = []
    failures: list[tuple[Cause, str]] = []
    for ch, n in invalid.items():
        checks.append(Check(f"{CHANNEL_NAMES[ch]} invalid samples", n, "", "0", n == 0))
        if n:
            failures.append(
                (
                    Cause.CHANNEL_INVALID,
                    f"{CHANNEL_NAMES[ch]}: {n} samples invalid at {volts.get(ch, math.nan):.3f} V",
                )
            )
    for ch, v in volts.items():
        checks.append(Check(f"{CHANNEL_NAMES[ch]} raw", v, "V", "the DAQ's reading", True))
    x = mean["position_m"]
    checks.append(
        Check(
            "position",
            x * 1e3,
            "mm",
            f"inside the soft stroke [{lo * 1e3:g}, {hi * 1e3:g}] mm",
            lo <= x <= hi,
        )
    )
    ok_supply = abs(sup - supply_pa) <= supply_tolerance * supply_pa
    checks.append(
        Check(
            "supply",
            sup / 1e6,
            "MPa",
            f"{supply_pa / 1e6:g} MPa +- {100 * supply_tolerance:g} %",
            ok_supply,
        )
    )
    for ch in ("p1_pa", "p2_pa"):
        p = mean[ch]
        name = CHANNEL_NAMES[ch]
        dead = ok_supply and p < dead_fraction * sup
        high = p > sup + supply_margin_pa
        checks.append(
            Check(
                name,
                p / 1e6,
                "MPa",
                f"in [{dead_fraction * sup / 1e6:.2g}, {(sup + supply_margin_pa) / 1e6:.3g}] MPa",
                not (dead or high),
            )
        )
        if dead:
            failures.append(
                (
                    Cause.SENSOR_DEAD,
                    f"{name} reads {p / 1e6:.2f} MPa with the supply at {sup / 1e6:.1f} MPa",
                )
            )
        elif high:
            failures.append(
                (
                    Cause.PRESSURE_HIGH,
                    f"{name} reads {p / 1e6:.2f} MPa, above the supply {sup / 1e6:.1f} MPa",
                )
            )
    for ch, limit in noise_max.items():
        scale, unit = (1e3, "mm") if ch == "position_m" else (1e-6, "MPa")
        checks.append(
            Check(
                f"{CHANNEL_NAMES[ch]} noise (std)",
                std[ch] * scale,
                unit,
                f"<= {limit * scale:g} {unit}",
                std[ch] <= limit,
            )
        )
        if std[ch] > limit:
            failures.append((Cause.NOISY, f"{CHANNEL_NAMES[ch]} std {std[ch] * scale:.3g} {unit}"))
    if not ok_supply:
        failures.insert(
            0,
            (
                Cause.SUPPLY_OFF,
                f"supply reads {sup / 1e6:.2f} MPa, the model says {supply_pa / 1e6:g} MPa",
            ),
        )
    if not lo <= x <= hi:
        failures.insert(
            0,
            (
                Cause.POSITION_OFF,
                f"the rod reads {x * 1e3:.2f} mm at rest, "
                f"outside the soft stroke [{lo * 1e3:g}, {hi * 1e3:g}] mm",
            ),
        )
    invalid_first = [f for f in failures if f[0] is Cause.CHANNEL_INVALID]
    rest = [f for f in failures if f[0] is not Cause.CHANNEL_INVALID]
    return _result(Step.SENSORS, checks, invalid_first + rest)


def two_point_calibration(
    volts_low: float,
    volts_high: float,
    low_m: float,
    high_m: float,
    gain_now_m_v: float,
    min_span_v: float = 0.05,
) -> tuple[float, float]:
    """Position gain (m/V) and offset (V of the value 0) from the rod at both ends.

    Refused (ValueError, saying why): the two readings less than ``min_span_v`` apart
    (the rod was not moved), the sensor reading the wrong way round, or a gain more than
    twice off the rig file's ``gain_now_m_v`` (the rod not at the ends given, or another
    sensor)."""
    span = volts_high - volts_low
    if not (math.isfinite(volts_low) and math.isfinite(volts_high)) or abs(span) < min_span_v:
        raise ValueError(
            f"the two points read {volts_low:.4f} V and {volts_high:.4f} V, less than "
            f"{min_span_v:g} V apart: the rod must be moved between them"
        )
    gain = (high_m - low_m) / span
    if gain <= 0:
        raise ValueError(
            f"the position reads {span:+.3f} V from the retracted to the extended end: the "
            "wrong way round (the sensor mounted or wired reversed)"
        )
    if not 0.5 <= gain / gain_now_m_v <= 2.0:
        raise ValueError(
            f"the new gain {gain:.4g} m/V is more than twice off the rig file's "
            f"{gain_now_m_v:.4g} m/V: was the rod at the ends given, on this sensor?"
        )
    return gain, volts_low - low_m / gain


# -- 3. DAQ output watchdog ---------------------------------------------------------------
def judge_watchdog(cut_after_s: float | None, watchdog_s: float, period_s: float) -> StepResult:
    """``cut_after_s``: from the last setpoint sent to the DAQ reporting its output
    off; None when it never did within the test's window."""
    limit = watchdog_s + 2 * period_s  # the DAQ's own tick and its status frame's
    value = math.nan if cut_after_s is None else cut_after_s * 1e3
    check = Check(
        "output cut after",
        value,
        "ms",
        f"<= {limit * 1e3:g} ms (watchdog {watchdog_s * 1e3:g} ms + 2 periods)",
        cut_after_s is not None and cut_after_s <= limit,
    )
    if cut_after_s is None:
        return StepResult(
            Step.DAQ_WATCHDOG,
            (check,),
            Cause.WATCHDOG_OFF,
            "the DAQ kept its output enabled with no setpoint",
        )
    if cut_after_s > limit:
        return StepResult(
            Step.DAQ_WATCHDOG,
            (check,),
            Cause.WATCHDOG_LATE,
            f"output cut {cut_after_s * 1e3:.1f} ms after the last setpoint",
        )
    return StepResult(Step.DAQ_WATCHDOG, (check,))


# -- 4. estop -----------------------------------------------------------------------------
def judge_estop(
    safe_after_s: float | None,
    armed_while_set: bool,
    refusal: str,
    rearmed: bool,
    period_s: float,
    rearm_refusal: str = "",
) -> StepResult:
    # the bridge answers estop at its next sample; the limit also holds the two DDS hops
    # of the measurement (estop to the bridge, the state back)
    limit = ESTOP_PERIODS * period_s
    checks = [
        Check(
            "safe command after estop",
            math.nan if safe_after_s is None else safe_after_s * 1e3,
            "ms",
            f"<= {limit * 1e3:g} ms",
            safe_after_s is not None and safe_after_s <= limit,
        ),
        Check(
            "arm refused while set",
            0.0 if armed_while_set else 1.0,
            "",
            f"refused ({refusal or 'not refused'})",
            not armed_while_set,
        ),
        Check("arms once cleared", 1.0 if rearmed else 0.0, "", "armed", rearmed),
    ]
    failures: list[tuple[Cause, str]] = []
    if armed_while_set:
        failures.append((Cause.ESTOP_ARMS, "the bridge armed while estop was set"))
    if safe_after_s is None or safe_after_s > limit:
        failures.append(
            (Cause.ESTOP_IGNORED, f"no safe command within {limit * 1e3:g} ms of estop")
        )
    if not rearmed:
        failures.append(
            (Cause.BRIDGE_FAULT, "the bridge did not arm once estop was cleared: " + rearm_refusal)
        )
    return _result(Step.ESTOP, checks, failures)


# -- 5. polarity and gain -----------------------------------------------------------------
@dataclass(frozen=True)
class Pulse:
    """One open-loop pulse: ``volts`` from ``start_s`` to ``end_s``; ``settle_s`` after it
    the rod's displacement is read."""

    volts: float
    start_s: float
    end_s: float
    settle_s: float


def _window(t: F64, y: F64, a: float, b: float) -> float:
    m = (t >= a) & (t < b)
    return float(np.mean(y[m])) if m.any() else math.nan


def judge_polarity(
    t: F64,
    position_m: F64,
    p1_pa: F64,
    p2_pa: F64,
    pulses: Sequence[Pulse],
    min_motion_m: float,
    min_pressure_pa: float,
    aborted: str = "",
) -> StepResult:
    """Each pulse of positive volts must extend the rod (and raise P1, lower P2); of
    negative volts retract it. Displacement: end of settle minus before the pulse;
    pressures: the pulse's mean minus before it."""
    checks: list[Check] = []
    failures: list[tuple[Cause, str]] = []
    if aborted:
        failures.append((Cause.LIMIT, aborted))
    moved_wrong = swapped = still = 0
    for i, p in enumerate(pulses):
        sign = 1.0 if p.volts > 0 else -1.0
        before = (p.start_s - 0.04, p.start_s)
        x0 = _window(t, position_m, *before)
        x1 = _window(t, position_m, p.end_s + p.settle_s - 0.01, p.end_s + p.settle_s)
        # less the drift the rod had before the pulse (null bias, load): its speed then
        m = (t >= before[0]) & (t < before[1])
        drift = float(np.polyfit(t[m], position_m[m], 1)[0]) if m.sum() >= 5 else 0.0
        dx = x1 - x0 - drift * (p.end_s + p.settle_s - 0.005 - (p.start_s - 0.02))
        dp1 = _window(t, p1_pa, p.start_s + 0.5 * (p.end_s - p.start_s), p.end_s) - _window(
            t, p1_pa, *before
        )
        dp2 = _window(t, p2_pa, p.start_s + 0.5 * (p.end_s - p.start_s), p.end_s) - _window(
            t, p2_pa, *before
        )
        label = f"pulse {i + 1} ({p.volts:+g} V)"
        checks.append(
            Check(
                f"{label}: rod",
                dx * 1e3,
                "mm",
                f"{'+' if sign > 0 else '-'}{min_motion_m * 1e3:g} mm or more",
                sign * dx >= min_motion_m,
            )
        )
        checks.append(
            Check(
                f"{label}: P1",
                dp1 / 1e6,
                "MPa",
                "rises" if sign > 0 else "falls",
                sign * dp1 >= min_pressure_pa,
            )
        )
        checks.append(
            Check(
                f"{label}: P2",
                dp2 / 1e6,
                "MPa",
                "falls" if sign > 0 else "rises",
                -sign * dp2 >= min_pressure_pa,
            )
        )
        if not math.isfinite(dx) or abs(dx) < min_motion_m:
            still += 1
        elif sign * dx < 0:
            moved_wrong += 1
        if sign * dp1 < -min_pressure_pa and -sign * dp2 < -min_pressure_pa:
            swapped += 1
    if moved_wrong:
        failures.append(
            (
                Cause.VALVE_REVERSED,
                f"{moved_wrong} of {len(pulses)} pulses moved the rod against the command",
            )
        )
    elif still:
        failures.append(
            (
                Cause.NO_MOTION,
                f"{still} of {len(pulses)} pulses did not move the rod {min_motion_m * 1e3:g} mm",
            )
        )
    if swapped and not moved_wrong:
        failures.append(
            (
                Cause.PRESSURES_SWAPPED,
                f"on {swapped} of {len(pulses)} pulses P1 answered as P2 should and P2 as P1",
            )
        )
    return _result(Step.POLARITY, checks, failures)


# -- 6. first closed-loop motion ----------------------------------------------------------
def judge_first_motion(
    rmse_m: float, max_error_m: float, amplitude_m: float, verdict: str, exit_code: int
) -> StepResult:
    """The small slow sine: RMSE under a fifth and max |e| under half the amplitude, and
    the run's exit 0 (``verdict``: its failure line, "" when it passed)."""
    checks = [
        Check(
            "RMSE",
            rmse_m * 1e3,
            "mm",
            f"<= {0.2 * amplitude_m * 1e3:g} mm",
            rmse_m <= 0.2 * amplitude_m,
        ),
        Check(
            "max |e|",
            max_error_m * 1e3,
            "mm",
            f"<= {0.5 * amplitude_m * 1e3:g} mm",
            max_error_m <= 0.5 * amplitude_m,
        ),
        Check(
            "run exit status",
            exit_code,
            "",
            "0" + (f" ({verdict})" if verdict else ""),
            exit_code == 0,
        ),
    ]
    failures: list[tuple[Cause, str]] = []
    if exit_code != 0:
        failures.append((Cause.RUN_FAILED, verdict or f"the run exited {exit_code}"))
    elif not (checks[0].passed and checks[1].passed):
        failures.append(
            (
                Cause.TRACKING,
                f"RMSE {rmse_m * 1e3:.3f} mm, max |e| "
                f"{max_error_m * 1e3:.3f} mm on a {amplitude_m * 1e3:g} mm sine",
            )
        )
    return _result(Step.FIRST_MOTION, checks, failures)
