"""What every control law sees and returns, and the safety wrapper around it."""

from __future__ import annotations

import math
import time
from typing import NamedTuple, Protocol

from elhs_core.observer import EdoState
from elhs_core.ppf import PrescribedPerformance
from elhs_core.trajectories import BumplessStart
from elhs_core.valve_side import SAFE_COMMAND_V

__all__ = [
    "FLAG_FAULT",
    "FLAG_INVALID_STATE",
    "FLAG_MODEL_MISMATCH",
    "FLAG_PPF_BOUNDARY",
    "FLAG_PPF_RESTART",
    "FLAG_SAFE_COMMAND",
    "FLAG_SATURATED",
    "FLAG_STALE_STATE",
    "ControlLaw",
    "ControlOutput",
    "Controller",
    "LawInputs",
    "LawOutput",
    "ReferenceSource",
]

# The same bits as elhs_msgs/ControllerStatus (a test keeps them in step).
FLAG_FAULT = 1
FLAG_SATURATED = 2
FLAG_PPF_BOUNDARY = 4
FLAG_STALE_STATE = 8
FLAG_INVALID_STATE = 16
FLAG_SAFE_COMMAND = 32
# The law restarted its funnel this step (docs/comparison.md); elhs_msgs/ControllerStatus
# is to carry the same bit as FLAG_PPF_RESTART=64.
FLAG_PPF_RESTART = 64
# The law's observer innovation says its plant model is off (docs/comparison.md):
# elhs_msgs/ControllerStatus is to carry FLAG_MODEL_MISMATCH=128.
FLAG_MODEL_MISMATCH = 128


class LawInputs(NamedTuple):
    """One sample for a control law, SI units. The error is e = x - x_d (eq. 21)."""

    t_s: float
    position_m: float
    load_pressure_pa: float
    velocity_m_s: float  # from the Levant differentiator (eq. 35-36)
    acceleration_m_s2: float  # from the Levant differentiator (eq. 35-36)
    edo: EdoState  # EDO estimates (eq. 8)
    r: float
    r_dot: float
    r_ddot: float
    r_dddot: float


class LawOutput(NamedTuple):
    """A law's unsaturated command and its internal signals (NaN where a law has none)."""

    command_v: float
    z1: float = math.nan
    sliding_variable: float = math.nan
    ppf_hit: bool = False
    ppf_restart: bool = False  # the law restarted the funnel this step
    model_mismatch: bool = False  # the law's innovation check says its model is off


class ControlLaw(Protocol):
    """A control law: reset, one step, and the command actually applied after it
    (saturated or safe), for laws whose internal models need it."""

    def reset(self) -> None: ...

    def step(self, x: LawInputs, ppf: PrescribedPerformance) -> LawOutput: ...

    def applied(self, command_v: float) -> None: ...


class ReferenceSource(Protocol):
    def sample(self, t: float) -> tuple[float, float, float, float]: ...


class ControlOutput(NamedTuple):
    """The command and the status of one control step (elhs_msgs/ControllerStatus)."""

    command_v: float
    command_unsaturated_v: float
    reference_m: float
    reference_velocity_m_s: float
    reference_acceleration_m_s2: float
    reference_jerk_m_s3: float
    error_m: float
    ppf_upper_m: float
    ppf_lower_m: float
    z1: float
    sliding_variable: float
    flags: int
    compute_time_s: float


class Controller:
    """A control law with its reference, saturation and the safe-command rule.

    Any non-finite input, a caller-reported invalid state, or a non-finite law
    output gives the safe command with FLAG_FAULT set; ``compute`` never raises
    for bad numbers and never returns NaN.
    """

    def __init__(
        self,
        name: str,
        law: ControlLaw,
        reference: ReferenceSource,
        ppf: PrescribedPerformance,
        u_max_v: float,
    ) -> None:
        self.name = name
        self.law = law
        self.reference = reference
        self.ppf = ppf
        self.u_max_v = u_max_v
        self.last_command_v = SAFE_COMMAND_V

    def reset(self) -> None:
        self.law.reset()
        self.ppf.restart(0.0)
        self.last_command_v = SAFE_COMMAND_V

    def continue_reference(self, previous: Controller) -> None:
        """A controller that takes over from ``previous`` mid-run: its reference goes on
        from ``previous``'s start (the bumpless start belongs to the run's start)."""
        if isinstance(self.reference, BumplessStart) and isinstance(
            previous.reference, BumplessStart
        ):
            self.reference.continue_from(previous.reference)

    def compute(
        self,
        t_s: float,
        position_m: float,
        load_pressure_pa: float,
        velocity_m_s: float,
        acceleration_m_s2: float,
        edo: EdoState,
        state_flags: int = 0,
    ) -> ControlOutput:
        """One control step at sample time ``t_s``.

        ``state_flags`` carries FLAG_STALE_STATE / FLAG_INVALID_STATE from the
        caller (a node knows when its input is stale); either forces the safe
        command.
        """
        start = time.perf_counter()
        reference = self.reference
        if isinstance(reference, BumplessStart) and not reference.anchored:
            reference.anchor(t_s, position_m)  # the reference starts where the rod is
        r, rd, rdd, rddd = reference.sample(t_s)
        upper, lower = self.ppf.bounds(t_s)
        error = position_m - r
        flags = state_flags & (FLAG_STALE_STATE | FLAG_INVALID_STATE)
        inputs_ok = (
            math.isfinite(position_m)
            and math.isfinite(load_pressure_pa)
            and math.isfinite(velocity_m_s)
            and math.isfinite(acceleration_m_s2)
            and all(map(math.isfinite, edo))
        )
        if not inputs_ok:
            flags |= FLAG_INVALID_STATE
        if flags:
            return self._safe(start, flags, r, rd, rdd, rddd, error, upper, lower)
        out = self.law.step(
            LawInputs(
                t_s,
                position_m,
                load_pressure_pa,
                velocity_m_s,
                acceleration_m_s2,
                edo,
                r,
                rd,
                rdd,
                rddd,
            ),
            self.ppf,
        )
        u = out.command_v
        if not math.isfinite(u):
            return self._safe(start, FLAG_FAULT, r, rd, rdd, rddd, error, upper, lower)
        u_sat = max(-self.u_max_v, min(self.u_max_v, u))
        if u_sat != u:
            flags |= FLAG_SATURATED
        if out.ppf_hit:
            flags |= FLAG_PPF_BOUNDARY
        if out.model_mismatch:
            flags |= FLAG_MODEL_MISMATCH
        if out.ppf_restart:
            flags |= FLAG_PPF_RESTART
            upper, lower = self.ppf.bounds(t_s)  # report the funnel the law now uses
        self.law.applied(u_sat)
        self.last_command_v = u_sat
        return ControlOutput(
            u_sat,
            u,
            r,
            rd,
            rdd,
            rddd,
            error,
            upper,
            lower,
            out.z1,
            out.sliding_variable,
            flags,
            time.perf_counter() - start,
        )

    def _safe(
        self,
        start: float,
        flags: int,
        r: float,
        rd: float,
        rdd: float,
        rddd: float,
        error: float,
        upper: float,
        lower: float,
    ) -> ControlOutput:
        u = SAFE_COMMAND_V
        self.law.applied(u)
        self.last_command_v = u
        return ControlOutput(
            u,
            u,
            r,
            rd,
            rdd,
            rddd,
            error,
            upper,
            lower,
            math.nan,
            math.nan,
            flags | FLAG_FAULT | FLAG_SAFE_COMMAND,
            time.perf_counter() - start,
        )
