"""Topic names and QoS profiles of the suite.

All control topics are relative names, so they land in the node's namespace
(default ``/elhs``, changed with ``--ros-args -r __ns:=/other``).

QoS of the 1 kHz control stream (state, truth, command, estimate, status, /clock):
RELIABLE, VOLATILE, KEEP_LAST. In lockstep every sample must arrive (a lost state or
command would stall the loop until the timeout and change the result), so the stream
is reliable; on loopback a reliable sample that arrives first time costs nothing more
than a best-effort one (the ACK/NACK traffic is off the critical path). The writers
keep ``PUBLISHER_DEPTH`` samples (5 s at 1 kHz) so a reader that falls behind for a
moment (the recorder, on a loaded machine) still gets every sample resent instead of
losing it; the control readers keep a short queue (``CONTROL_READER_DEPTH``) because
they only ever want the newest sample. VOLATILE: a late joiner must not be handed old
states. The recorder reads with the writers' depth.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

__all__ = [
    "BRIDGE_STATUS",
    "CLOCK",
    "COMMAND",
    "CONTROL_READER_DEPTH",
    "CONTROL_TOPICS",
    "DEFAULT_NAMESPACE",
    "DIAGNOSTICS",
    "ESTIMATE",
    "ESTOP",
    "PUBLISHER_DEPTH",
    "STATE",
    "STATUS",
    "TRUTH",
    "control_reader_qos",
    "diagnostics_qos",
    "recorder_qos",
    "reliable_qos",
    "stream_publisher_qos",
]

DEFAULT_NAMESPACE = "/elhs"

STATE = "state"  # elhs_msgs/CylinderState, plant -> EDO, controller
TRUTH = "truth"  # elhs_msgs/PlantGroundTruth, plant -> recorder
COMMAND = "command"  # elhs_msgs/ValveCommand, controller -> plant, EDO
ESTIMATE = "estimate"  # elhs_msgs/ObserverEstimate, EDO -> controller
STATUS = "status"  # elhs_msgs/ControllerStatus, controller -> recorder
CLOCK = "/clock"  # rosgraph_msgs/Clock, plant (lockstep) -> everyone
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray, every node
BRIDGE_STATUS = "bridge_status"  # elhs_msgs/BridgeStatus, daq_bridge -> recorder, operator
ESTOP = "estop"  # std_msgs/Bool, operator -> daq_bridge (true latches an emergency stop)

CONTROL_TOPICS = (STATE, TRUTH, COMMAND, ESTIMATE, STATUS)

PUBLISHER_DEPTH = 5000
CONTROL_READER_DEPTH = 10
DIAGNOSTICS_DEPTH = 100


def reliable_qos(depth: int) -> QoSProfile:
    """RELIABLE, VOLATILE, KEEP_LAST ``depth``: every profile of the suite."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def stream_publisher_qos() -> QoSProfile:
    return reliable_qos(PUBLISHER_DEPTH)


def control_reader_qos() -> QoSProfile:
    return reliable_qos(CONTROL_READER_DEPTH)


def recorder_qos() -> QoSProfile:
    return reliable_qos(PUBLISHER_DEPTH)


def diagnostics_qos() -> QoSProfile:
    return reliable_qos(DIAGNOSTICS_DEPTH)
