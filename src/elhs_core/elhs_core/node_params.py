"""Parameters of the ROS nodes themselves, declared like the core's (:mod:`elhs_core.schema`).

They live in the ROS-free core so that one schema covers everything: the
orchestrator checks ``--node-set`` values before any process starts, the nodes
declare their ROS parameters from these declarations, and ``config/nodes.yaml``
and ``docs/parameters.md`` are generated from them.

Names: :class:`CommonNodeParams` are top-level (``mode``); the others are prefixed
with their ``SECTION`` (``plant_sim.command_timeout_s``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

from elhs_core import schema
from elhs_core.errors import ParameterError
from elhs_core.params import build_section, flatten, to_mapping, unknown_hint
from elhs_core.schema import param

__all__ = [
    "MODES",
    "NODE_SECTIONS",
    "BridgeParams",
    "CommonNodeParams",
    "ControllerNodeParams",
    "PlantSimParams",
    "RecorderParams",
    "check_node_overrides",
    "node_defaults",
    "node_section",
]

MODES = ("lockstep", "realtime")
"""lockstep: the plant steps only on the command of its last state; realtime: wall clock."""


@dataclass(frozen=True)
class CommonNodeParams:
    """Every node of the suite has these."""

    SECTION: ClassVar[str] = ""

    mode: str = param(
        "lockstep",
        "lockstep: the plant steps only on the command of its last state; realtime: "
        "wall-clock rate, zero-order hold (give every node the same)",
        choices=MODES,
    )
    stats_file: str = param("", "JSON file written at exit: messages sent per topic, counters")
    diagnostics_period_s: float = param(
        1.0, "period of the node's /diagnostics status", "s", ge=0.01, le=60.0
    )
    state_source: str = param(
        "plant_sim",
        "the only node (name in the namespace) whose `state` is used: plant_sim or daq_bridge",
    )
    command_source: str = param(
        "controller", "the only node (name in the namespace) whose `command` drives the valve"
    )
    seq_window: int = param(
        50, "a sample seq further than this from the expected one is a jump (a fault)", ge=1
    )
    seq_resync_samples: int = param(
        5, "consecutive samples of a new sequence before a stream is re-synchronised on it", ge=2
    )

    def __post_init__(self) -> None:
        schema.validate(self)


@dataclass(frozen=True)
class PlantSimParams:
    """``plant_sim``: the simulated cylinder and its valve side."""

    SECTION: ClassVar[str] = "plant_sim"

    command_timeout_s: float = param(
        0.05,
        "real time: a command older than this (wall time) gives the safe command",
        "s",
        ge=1e-4,
        le=10.0,
    )
    lockstep_timeout_s: float = param(
        2.0,
        "lockstep: wall time to wait for the command of the current sample",
        "s",
        ge=1e-3,
        le=60.0,
    )
    steps: int = param(0, "samples to run (0: loop.duration_s * loop.rate_hz)", ge=0)
    autostart: bool = param(
        True, "start stepping once every endpoint is matched (false: wait for ~/start)"
    )
    autostart_delay_s: float = param(1.0, "autostart: wait this long after matching", "s", ge=0)
    publish_truth: bool = param(True, "publish the ground truth on `truth`")
    record_latency: bool = param(
        True, "real time: keep every state->command latency and tick period for the stats file"
    )

    def __post_init__(self) -> None:
        schema.validate(self)


@dataclass(frozen=True)
class ControllerNodeParams:
    """``controller``: the node around the control law."""

    SECTION: ClassVar[str] = "controller_node"

    stale_timeout_s: float = param(
        0.003, "real time: no state for this long gives the safe command", "s", ge=1e-4, le=1.0
    )
    max_switch_jump_v: float = param(
        1.0,
        "largest command jump a runtime switch of controller, trajectory, PPF or gains may "
        "cause (a switch toward the safe command is always taken)",
        "V",
        ge=0.0,
        le=20.0,
        runtime=True,
    )

    def __post_init__(self) -> None:
        schema.validate(self)


@dataclass(frozen=True)
class RecorderParams:
    """``recorder``: the MCAP recorder."""

    SECTION: ClassVar[str] = "recorder"

    bag_dir: str = param("", "bag directory (empty: output_dir/<UTC>_<controller>_<trajectory>)")
    output_dir: str = param("runs", "parent of the automatic bag directory")
    flush_period_s: float = param(
        0.25, "close the MCAP chunk and flush: what a kill -9 can lose", "s", ge=0.01, le=0.5
    )
    drain_timeout_s: float = param(
        3.0,
        "at shutdown, keep receiving until 0.3 s quiet, at most this long",
        "s",
        ge=0,
        le=60.0,
    )
    git_revision: str = param("", "git revision for the bag's metadata (empty: ask git)")
    rig_file: str = param(
        "", "the run's rig file: recorded in the bag's metadata (elhs_rig); empty: none"
    )
    discover_topics: bool = param(True, "also record topics that appear later in the namespace")

    def __post_init__(self) -> None:
        schema.validate(self)


CAN_INTERFACES = (
    "virtual",
    "udp",
    "remote",
    "socketcan",
    "pcan",
    "kvaser",
    "vector",
    "slcan",
    "ixxat",
    "gs_usb",
    "socketcand",
)
"""python-can interfaces the bridge may open (``udp``: the suite's point-to-point bus over
127.0.0.1, channel ``LOCAL_PORT>PEER_PORT``; ``remote``: python-can-remote, a websocket)."""


@dataclass(frozen=True)
class BridgeParams:
    """``daq_bridge``: the CAN bridge to the bench (and what its emulator plays)."""

    SECTION: ClassVar[str] = "bridge"

    interface: str = param("virtual", "python-can interface", choices=CAN_INTERFACES)
    channel: str = param(
        "elhs",
        "python-can channel (virtual: a name; udp: LOCAL_PORT>PEER_PORT; remote: "
        "ws://127.0.0.1:PORT/; socketcan: can0...)",
    )
    bitrate: int = param(1_000_000, "CAN bit rate (nominal)", "bit/s", ge=10_000, le=1_000_000)
    fd: bool = param(False, "CAN FD where the interface has it")
    data_bitrate: int = param(
        2_000_000, "CAN FD data-phase bit rate", "bit/s", ge=10_000, le=8_000_000
    )
    dbc_file: str = param("", "frame layout (empty: config/elhs_bench.dbc)")
    backend: str = param(
        "daq",
        "the valve: daq (VALVE_SETPOINT frames to the DAQ's analogue output) or canopen "
        "(a CiA 408 valve: state machine 0x6040/0x6041, setpoint 0x6300 by RPDO + SYNC)",
        choices=("daq", "canopen"),
    )
    command_timeout_s: float = param(
        0.005,
        "real time: no fresh valid command for this long -> safe, fault latched",
        "s",
        ge=1e-4,
        le=1.0,
    )
    sensor_timeout_s: float = param(
        0.005,
        "a sensor frame silent for this long -> its fields invalid, safe, fault",
        "s",
        ge=1e-4,
        le=1.0,
    )
    lockstep_timeout_s: float = param(
        2.0, "lockstep: wall time to wait for the command of a sample", "s", ge=1e-3, le=60.0
    )
    sensor_seq_window: int = param(
        3,
        "largest forward step of a sensor frame's SampleSeq that is used; a frame further "
        "ahead, or behind, is refused and counted (at 1 kHz, a frame accepted this far "
        "ahead holds the real ones back by at most this many - 1 ms)",
        "samples",
        ge=1,
        le=1000,
    )
    sensor_resync_samples: int = param(
        5,
        "consecutive samples of a new SampleSeq sequence (a DAQ restart) before the bridge "
        "adopts it; they count only once the old sequence has been silent for the sensor "
        "timeout (a burst of replayed samples is no restart)",
        "samples",
        ge=2,
        le=1000,
    )
    implausible_samples_max: int = param(
        10,
        "this many published samples in a row with an invalid position or pressure (the "
        "limits.* plausibility rules, or the DAQ's fault bit) while armed latch a fault",
        "samples",
        ge=1,
        le=1000,
    )
    max_command_v: float = param(10.0, "command clamp", "V", gt=0, le=10.0)
    slew_rate_v_s: float = param(
        5000.0, "largest command change per second (10 V in 2 ms)", "V/s", gt=0
    )
    soft_stroke_min_m: float = param(
        -0.0015, "soft limit: below it a command that retracts further is cut to 0", "m"
    )
    soft_stroke_max_m: float = param(
        0.0215, "soft limit: above it a command that extends further is cut to 0", "m"
    )
    over_pressure_pa: float = param(
        20.0e6, "any pressure above this trips the bridge (safe, fault latched)", "Pa", gt=0
    )
    output_watchdog_ms: int = param(
        20,
        "the DAQ's own output watchdog (DAQ_CONFIG): no valid setpoint -> 0 V",
        "ms",
        ge=1,
        le=1000,
    )
    reconnect_period_s: float = param(
        0.5, "after a bus fault, try to reopen the interface this often", "s", ge=0.01, le=60.0
    )
    status_rate_hz: float = param(20.0, "rate of bridge_status", "Hz", ge=10.0, le=1000.0)
    configure_at_start: bool = param(
        True,
        "take the lifecycle configure transition at start (open the bus; a bus that "
        "cannot be opened: exit 2); false: unconfigured until `configure`",
    )
    autostart: bool = param(
        True,
        "publish `state` once every endpoint is matched (false: wait for ~/start, as "
        "the orchestrator does so that the recorder gets every sample)",
    )
    stop_after_samples: int = param(
        0,
        "disarm and stop publishing after this many samples (0: until stopped; "
        "the orchestrator sets one run's length)",
        ge=0,
    )
    # per-channel calibration: value = gain * (volts - offset_v), valid in [min_v, max_v]
    position_gain: float = param(
        0.05, "position sensor (SXM30 class: 0-10 V over 0-500 mm): SI value per volt", "m/V", gt=0
    )
    position_offset_v: float = param(5.0, "position: voltage of the value 0", "V", ge=0, le=10)
    position_min_v: float = param(
        0.05, "position: lowest valid voltage (below: broken wire)", "V", ge=0, le=10
    )
    position_max_v: float = param(
        9.95, "position: highest valid voltage (above: failed sensor)", "V", ge=0, le=10
    )
    p1_gain: float = param(
        3000000.0,
        "P1 transducer (MPM4150 class: 0-10 V over 0-30 MPa): SI value per volt",
        "Pa/V",
        gt=0,
    )
    p1_offset_v: float = param(0.0, "p1: voltage of the value 0", "V", ge=0, le=10)
    p1_min_v: float = param(0.0, "p1: lowest valid voltage (below: broken wire)", "V", ge=0, le=10)
    p1_max_v: float = param(
        9.99, "p1: highest valid voltage (above: failed sensor)", "V", ge=0, le=10
    )
    p2_gain: float = param(
        3000000.0, "P2 transducer (MPM4150 class): SI value per volt", "Pa/V", gt=0
    )
    p2_offset_v: float = param(0.0, "p2: voltage of the value 0", "V", ge=0, le=10)
    p2_min_v: float = param(0.0, "p2: lowest valid voltage (below: broken wire)", "V", ge=0, le=10)
    p2_max_v: float = param(
        9.99, "p2: highest valid voltage (above: failed sensor)", "V", ge=0, le=10
    )
    supply_gain: float = param(
        3000000.0, "supply transducer (MPM4150 class): SI value per volt", "Pa/V", gt=0
    )
    supply_offset_v: float = param(0.0, "supply: voltage of the value 0", "V", ge=0, le=10)
    supply_min_v: float = param(
        0.0, "supply: lowest valid voltage (below: broken wire)", "V", ge=0, le=10
    )
    supply_max_v: float = param(
        9.99, "supply: highest valid voltage (above: failed sensor)", "V", ge=0, le=10
    )

    def __post_init__(self) -> None:
        schema.validate(self)
        if self.soft_stroke_min_m >= self.soft_stroke_max_m:
            raise ParameterError(
                "bridge.soft_stroke_min_m",
                self.soft_stroke_min_m,
                f"must be < bridge.soft_stroke_max_m ({self.soft_stroke_max_m})",
            )
        for ch in ("position", "p1", "p2", "supply"):
            lo, hi = getattr(self, f"{ch}_min_v"), getattr(self, f"{ch}_max_v")
            if lo >= hi:
                raise ParameterError(
                    f"bridge.{ch}_min_v", lo, f"must be < bridge.{ch}_max_v ({hi})"
                )


NODE_SECTIONS: dict[str, type[Any]] = {
    "": CommonNodeParams,
    "plant_sim": PlantSimParams,
    "controller_node": ControllerNodeParams,
    "recorder": RecorderParams,
    "bridge": BridgeParams,
}

T = TypeVar("T")


def node_section(cls: type[T], mapping: Mapping[str, Any]) -> T:
    """A node section from dotted names (``plant_sim.steps``) or, common, plain names."""
    prefix = getattr(cls, "SECTION", "")
    if prefix:
        mapping = {
            k[len(prefix) + 1 :]: v for k, v in mapping.items() if k.startswith(prefix + ".")
        }
    else:
        mapping = {k: v for k, v in mapping.items() if "." not in k}
    return build_section(cls, mapping, f"{prefix}." if prefix else "")


def node_defaults() -> dict[str, Any]:
    """Every node parameter with its default, by its full name."""
    out: dict[str, Any] = {}
    for prefix, cls in NODE_SECTIONS.items():
        flat = flatten(to_mapping(cls()))
        out.update({(f"{prefix}.{k}" if prefix else k): v for k, v in flat.items()})
    return out


def check_node_overrides(mapping: Mapping[str, Any]) -> None:
    """Refuse an unknown node parameter (naming the closest) or a bad value, in one line."""
    names = list(node_defaults())
    for key, value in mapping.items():
        if key not in names:
            raise ParameterError(key, value, unknown_hint(key, names))
    for cls in NODE_SECTIONS.values():
        node_section(cls, mapping)
