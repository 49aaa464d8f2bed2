"""The processes of a run, for ``make run`` (:mod:`elhs_bringup.run`) and
``suite.launch.py`` alike: which program runs which nodes, per plant, layout and mode.

ROS-free (no rclpy): a :class:`Layout` is built and checked before anything starts.

Plants (``--plant`` / ``plant:=``):

* ``sim``: the simulated cylinder (``plant_sim``);
* ``emulator``: the bench emulator behind CAN frames and the bridge (``daq_bridge``),
  the hardware-in-the-loop stand-in; ``can`` is another name for it, ``canopen`` the
  same with its valve a CiA 408 device;
* ``rig``: the bridge on the real bus a rig file names, and nothing else: no emulator
  ever starts; real time only (a real cylinder does not wait for a lockstep command).

Layouts (``--compose`` / ``compose:=``): ``none``, a process per node; ``control``, EDO
and controller in one; ``all``, the critical path (plant or bridge, EDO, controller)
in one process with direct hand-over, real time only. Default: ``all`` in real time,
``none`` in lockstep.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from elhs_core.errors import ParameterError

__all__ = [
    "COMPOSE",
    "EMULATOR",
    "LIFECYCLE_NODES",
    "PLANT_NAMES",
    "PROGRAMS",
    "Layout",
    "PlantKind",
    "Program",
    "default_compose",
    "layout_for",
]


class PlantKind(enum.Enum):
    """What closes the loop."""

    SIM = "sim"
    EMULATOR = "emulator"
    RIG = "rig"


PLANT_NAMES = ("sim", "emulator", "can", "canopen", "rig")
"""Accepted ``--plant`` values: ``can`` is ``emulator``, ``canopen`` the emulator with
the CiA 408 valve."""

COMPOSE = ("none", "control", "all")

LIFECYCLE_NODES = ("daq_bridge",)
"""The managed (lifecycle) nodes: launched with launch_ros' ``LifecycleNode``."""


@dataclass(frozen=True)
class Program:
    """One executable: ``ros2 run <package> <executable>`` (or ``python -m <module>``,
    where ``module`` may carry the module's own first arguments) and the nodes it holds."""

    name: str
    package: str
    executable: str
    module: str
    nodes: tuple[str, ...]

    @property
    def lifecycle_node(self) -> str | None:
        """The managed node this program holds (the launch file names it), if any."""
        return next((n for n in self.nodes if n in LIFECYCLE_NODES), None)


PROGRAMS: dict[str, Program] = {
    p.name: p
    for p in (
        Program("recorder", "elhs_bringup", "recorder", "elhs_bringup.recorder", ("recorder",)),
        Program("edo", "elhs_controller", "edo", "elhs_controller.edo_node", ("edo",)),
        Program(
            "controller",
            "elhs_controller",
            "controller",
            "elhs_controller.controller_node",
            ("controller",),
        ),
        Program(
            "edo_controller",
            "elhs_controller",
            "edo_controller",
            "elhs_controller.composed",
            ("edo", "controller"),
        ),
        Program(
            "plant_sim", "elhs_plant_sim", "plant_sim", "elhs_plant_sim.plant_node", ("plant_sim",)
        ),
        Program(
            "critical_path_sim",
            "elhs_bringup",
            "critical_path_sim",
            "elhs_bringup.critical_path sim",
            ("plant_sim", "edo", "controller"),
        ),
        Program(
            "critical_path_can",
            "elhs_bringup",
            "critical_path_can",
            "elhs_bringup.critical_path can",
            ("daq_bridge", "edo", "controller"),
        ),
        Program(
            "daq_bridge",
            "elhs_daq_bridge",
            "daq_bridge",
            "elhs_daq_bridge.bridge_node",
            ("daq_bridge",),
        ),
    )
}

EMULATOR = "emulator"
"""The bench emulator's program (``python -m elhs_daq_bridge.emulator``): not a ROS node."""


def default_compose(mode: str) -> str:
    """The process layout a run gets when ``--compose`` is not given."""
    return "all" if mode == "realtime" else "none"


@dataclass(frozen=True)
class Layout:
    """The processes of one run."""

    plant: PlantKind
    compose: str
    mode: str
    valve: str = "daq"  # the emulator's valve: "daq" (analogue output) or "canopen"

    @property
    def over_can(self) -> bool:
        return self.plant is not PlantKind.SIM

    @property
    def plant_node(self) -> str:
        """The node that publishes ``state``: the simulator or the bridge."""
        return "plant_sim" if self.plant is PlantKind.SIM else "daq_bridge"

    def programs(self) -> list[str]:
        """Program names in start order (the recorder first, the emulator before the
        bridge it answers)."""
        emulator = [EMULATOR] if self.plant is PlantKind.EMULATOR else []
        if self.compose == "all":
            critical = "critical_path_can" if self.over_can else "critical_path_sim"
            return ["recorder", *emulator, critical]
        control = ["edo_controller"] if self.compose == "control" else ["edo", "controller"]
        return ["recorder", *control, *emulator, self.plant_node]

    def ros_programs(self) -> list[Program]:
        return [PROGRAMS[p] for p in self.programs() if p != EMULATOR]

    def node_names(self) -> list[str]:
        return [n for p in self.ros_programs() for n in p.nodes]

    def program_of(self, node: str) -> str:
        return next(p.name for p in self.ros_programs() if node in p.nodes)


def layout_for(plant: str, compose: str | None, mode: str) -> Layout:
    """The layout of ``--plant``/``--compose``/``--mode``, refused in one line
    (:class:`ParameterError`) where it cannot run."""
    if plant not in PLANT_NAMES:
        raise ParameterError("--plant", plant, f"one of {', '.join(PLANT_NAMES)}")
    kind = PlantKind.EMULATOR if plant in ("can", "canopen") else PlantKind(plant)
    chosen = default_compose(mode) if compose is None else compose
    if chosen not in COMPOSE:
        raise ParameterError("--compose", chosen, f"one of {', '.join(COMPOSE)}")
    if chosen == "all" and mode != "realtime":
        raise ParameterError(
            "--compose", chosen, "'all' runs in realtime only (in lockstep use none or control)"
        )
    if kind is PlantKind.RIG and mode != "realtime":
        raise ParameterError(
            "--mode", mode, "a rig runs in realtime only (a real cylinder does not wait)"
        )
    return Layout(kind, chosen, mode, "canopen" if plant == "canopen" else "daq")
