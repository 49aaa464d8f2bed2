"""elhs_core values <-> elhs_msgs messages (no arithmetic on the values: float64 in,
float64 out, so a value crosses the link bit for bit)."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time

from elhs_core.controllers.base import FLAG_FAULT, FLAG_SAFE_COMMAND, FLAG_SATURATED, ControlOutput
from elhs_core.estimator import Estimate
from elhs_core.observer import EdoState
from elhs_core.plant import GroundTruth, Measurement
from elhs_core.sample_gate import Admission, SampleGate
from elhs_msgs.msg import (
    ControllerStatus,
    CylinderState,
    ObserverEstimate,
    PlantGroundTruth,
    ValveCommand,
)

__all__ = [
    "admit_state",
    "command_flags",
    "edo_from_msg",
    "fill_command",
    "fill_estimate",
    "fill_state",
    "fill_status",
    "fill_truth",
    "set_stamp",
    "stamp_ns",
]


def set_stamp(stamp: Time, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def stamp_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def fill_state(
    msg: CylinderState, y: Measurement, stamp_ns_: int, extra_flags: int, valve_command_v: float
) -> None:
    """``valve_command_v``: what the valve side applied over the period ending at this sample."""
    set_stamp(msg.header.stamp, stamp_ns_)
    msg.valve_command_v = valve_command_v
    msg.seq = y.seq
    msg.position_m = y.position_m
    msg.p1_pa = y.p1_pa
    msg.p2_pa = y.p2_pa
    msg.supply_pressure_pa = y.supply_pressure_pa
    flags = y.flags | extra_flags
    if math.isnan(y.supply_pressure_pa):
        flags |= CylinderState.FLAG_SUPPLY_INVALID
    msg.flags = flags


def admit_state(gate: SampleGate, msg: CylinderState, trusted: bool) -> Admission:
    """The consumer's verdict on a received state (:class:`elhs_core.sample_gate.SampleGate`)."""
    return gate.admit(
        msg.seq,
        msg.position_m,
        msg.p1_pa,
        msg.p2_pa,
        msg.supply_pressure_pa,
        msg.flags,
        trusted,
    )


def fill_truth(msg: PlantGroundTruth, g: GroundTruth, stamp_ns_: int) -> None:
    set_stamp(msg.header.stamp, stamp_ns_)
    msg.seq = g.seq
    msg.position_m = g.position_m
    msg.velocity_m_s = g.velocity_m_s
    msg.acceleration_m_s2 = g.acceleration_m_s2
    msg.p1_pa = g.p1_pa
    msg.p2_pa = g.p2_pa
    msg.load_pressure_pa = g.load_pressure_pa
    msg.spool_position = g.spool_position
    msg.valve_command_applied_v = g.valve_command_applied_v
    msg.load_force_n = g.load_force_n
    msg.friction_force_n = g.friction_force_n
    msg.disturbance_force_n = g.disturbance_force_n
    msg.lumped_disturbance_m_s3 = g.lumped_disturbance_m_s3


def fill_estimate(
    msg: ObserverEstimate, est: Estimate, state_seq: int, stamp: Time, reset: bool
) -> None:
    msg.header.stamp = stamp
    msg.state_seq = state_seq
    edo = est.edo
    msg.position_m = edo.position_m
    msg.velocity_m_s = edo.velocity_m_s
    msg.acceleration_m_s2 = edo.acceleration_m_s2
    msg.disturbance_m_s3 = edo.disturbance_m_s3
    msg.adaptive_gain = edo.adaptive_gain_m_s4
    msg.diff_position_m = est.diff_position_m
    msg.diff_velocity_m_s = est.diff_velocity_m_s
    msg.diff_acceleration_m_s2 = est.diff_acceleration_m_s2
    flags = 0 if est.valid else ObserverEstimate.FLAG_FAULT
    if reset:
        flags |= ObserverEstimate.FLAG_RESET
    msg.flags = flags


def edo_from_msg(msg: ObserverEstimate) -> EdoState:
    return EdoState(
        msg.position_m,
        msg.velocity_m_s,
        msg.acceleration_m_s2,
        msg.disturbance_m_s3,
        msg.adaptive_gain,
    )


def command_flags(status_flags: int) -> int:
    """ControllerStatus FLAG_* bits -> ValveCommand FLAG_* bits."""
    flags = 0
    if status_flags & FLAG_FAULT:
        flags |= ValveCommand.FLAG_FAULT
    if status_flags & FLAG_SATURATED:
        flags |= ValveCommand.FLAG_SATURATED
    if status_flags & FLAG_SAFE_COMMAND:
        flags |= ValveCommand.FLAG_SAFE_COMMAND
    return flags


def fill_command(
    msg: ValveCommand, out: ControlOutput, state_seq: int, stamp: Time, controller: str
) -> None:
    msg.header.stamp = stamp
    msg.voltage_v = out.command_v
    msg.state_seq = state_seq
    msg.controller = controller
    msg.flags = command_flags(out.flags)


def fill_status(
    msg: ControllerStatus,
    out: ControlOutput,
    state_seq: int,
    stamp: Time,
    controller: str,
    trajectory: str,
) -> None:
    msg.header.stamp = stamp
    msg.state_seq = state_seq
    msg.controller = controller
    msg.trajectory = trajectory
    msg.reference_m = out.reference_m
    msg.reference_velocity_m_s = out.reference_velocity_m_s
    msg.reference_acceleration_m_s2 = out.reference_acceleration_m_s2
    msg.reference_jerk_m_s3 = out.reference_jerk_m_s3
    msg.error_m = out.error_m
    msg.ppf_upper_m = out.ppf_upper_m
    msg.ppf_lower_m = out.ppf_lower_m
    msg.z1 = out.z1
    msg.sliding_variable = out.sliding_variable
    msg.command_unsaturated_v = out.command_unsaturated_v
    msg.command_v = out.command_v
    msg.compute_time_s = out.compute_time_s
    msg.flags = out.flags
