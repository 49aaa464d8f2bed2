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
    discover_topics: bool = param(True, "also record topics that appear later in the namespace")

    def __post_init__(self) -> None:
        schema.validate(self)


NODE_SECTIONS: dict[str, type[Any]] = {
    "": CommonNodeParams,
    "plant_sim": PlantSimParams,
    "controller_node": ControllerNodeParams,
    "recorder": RecorderParams,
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
