"""The elhs node suite for ``ros2 launch`` (bench PCs with a full ROS 2 Jazzy install).

    ros2 launch elhs_bringup suite.launch.py
    ros2 launch elhs_bringup suite.launch.py preset:=paper controller:=pid \
        trajectory:=square mode:=realtime compose:=control
    ros2 launch elhs_bringup suite.launch.py controller:=pidff gains:=paper
    ros2 launch elhs_bringup suite.launch.py plant:=rig rig:=config/rigs/<rig>.yaml

The processes come from :mod:`elhs_bringup.layout`, as ``make run``'s: ``plant:=sim``
(default), ``emulator`` (the bench emulator on the loopback UDP bus; ``can`` too,
``canopen`` with the CiA 408 valve) or ``rig`` (the bridge on the bus the rig file
names, the recorder, nothing else; real time only; the rig file's model, limits and
gains). The bridge is a lifecycle node (``LifecycleNode``): it configures itself at
start (the bus open, disarmed, the sensors published once matched) and never arms by
itself: the operator arms it (``ros2 lifecycle set /elhs/daq_bridge activate``, or
``ros2 service call /elhs/daq_bridge/arm std_srvs/srv/Trigger``, the same
transition; docs/bridge.md).

The same executables and parameter files as ``make run`` (``python -m
elhs_bringup.run``): ``config/<preset>.yaml`` (core sections) and ``config/nodes.yaml``
(node sections), namespace ``/elhs``, the gains of ``make run`` (``gains:=``).
Differences: the plant starts by itself once its endpoints are matched
(``plant_sim.autostart``), and nothing computes the summary at the end; run
``python -m elhs_lab.analysis.summary runs/<run>`` on the bag afterwards.

For a run spread over hosts, start only some of the nodes on each host with
``nodes:=plant_sim`` / ``nodes:=edo,controller,recorder`` and the same
``ROS_DOMAIN_ID`` and discovery settings (see docs/multi-host.md).

``compose``: as ``make run COMPOSE=``: ``none`` (a process per node), ``control`` (EDO
and controller in one), ``all`` (plant, EDO and controller in one with direct
hand-over, real time only); empty: ``all`` in real time, ``none`` in lockstep.
"""

from __future__ import annotations

import os
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node

from elhs_bringup.layout import PlantKind, layout_for
from elhs_bringup.run import emulator_argv, free_port
from elhs_core.params import flatten, to_mapping
from elhs_core.rig import load_rig, rig_params
from elhs_lab.comparison.experiments import choose_gain_set, gain_values

ALL_NODES = ("plant_sim", "daq_bridge", "edo", "controller", "recorder")


def _config_dir() -> Path:
    """The workspace's config/ (this file is symlinked from src/ by --symlink-install)."""
    env = os.environ.get("ELHS_ROOT")
    if env and (Path(env) / "config" / "nodes.yaml").is_file():
        return Path(env) / "config"
    for base in Path(__file__).resolve().parents:
        if (base / "config" / "nodes.yaml").is_file():
            return base / "config"
    return Path.cwd() / "config"


def _nodes(context, *args, **kwargs):
    cfg = Path(LaunchConfiguration("config_dir").perform(context) or _config_dir())
    preset = LaunchConfiguration("preset").perform(context)
    namespace = LaunchConfiguration("namespace").perform(context)
    wanted = set(LaunchConfiguration("nodes").perform(context).split(","))
    plant = LaunchConfiguration("plant").perform(context)
    mode = LaunchConfiguration("mode").perform(context) or (
        "realtime" if plant == "rig" else "lockstep"
    )
    compose = LaunchConfiguration("compose").perform(context).lower() or None
    rig_path = LaunchConfiguration("rig").perform(context)
    # the processes, and every refusal, from the same description as make run
    layout = layout_for(plant, compose, mode)
    if (layout.plant is PlantKind.RIG) != bool(rig_path):
        raise RuntimeError("rig:=FILE is needed with plant:=rig, and only there")
    controller = LaunchConfiguration("controller").perform(context)
    run = {
        "trajectory.name": LaunchConfiguration("trajectory").perform(context),
        "loop.duration_s": float(LaunchConfiguration("duration").perform(context)),
    }
    node_overrides: dict[str, object] = {"mode": mode}
    if layout.plant is PlantKind.RIG:
        rig = load_rig(Path(rig_path))
        run["controller.name"] = controller or rig.controller
        core = flatten(to_mapping(rig_params(rig, run)))
        node_overrides.update(rig.bridge)
        node_overrides["recorder.rig_file"] = str(Path(rig_path).resolve())
        params = [str(cfg / "nodes.yaml"), {**core, **node_overrides}]
    else:
        name = controller or "gismc_ppc"
        overrides = {"controller.name": name, **run}
        # the same gains as make run: tuned on the bench preset, the preset's on paper
        gain_set = choose_gain_set(LaunchConfiguration("gains").perform(context), preset, False)
        if gain_set is not None:
            overrides.update(gain_values(name, gain_set, preset, cfg / "tuned_gains.yaml"))
        params = [
            str(cfg / f"{preset}.yaml"),
            str(cfg / "nodes.yaml"),
            {**overrides, **node_overrides},
        ]
    actions = []
    if layout.plant is PlantKind.EMULATOR:  # the bench behind the loopback UDP bus
        bridge_port, daq_port = free_port(), free_port()
        params[-1].update(
            {
                "bridge.interface": "udp",
                "bridge.channel": f"{bridge_port}>{daq_port}",
                "bridge.backend": layout.valve,
            }
        )
        cmd = emulator_argv(
            f"{daq_port}>{bridge_port}",
            mode,
            cfg / f"{preset}.yaml",
            extra=["--valve", layout.valve],
        )
        actions.append(ExecuteProcess(cmd=cmd, output="screen"))
    if layout.over_can:
        params[-1]["state_source"] = "daq_bridge"
    for program in layout.ros_programs():
        if not wanted & set(program.nodes):
            continue
        common = {
            "package": program.package,
            "executable": program.executable,
            "namespace": namespace,
            "parameters": params,
            "output": "screen",
            "emulate_tty": True,
        }
        managed = program.lifecycle_node
        # the bridge is a lifecycle node (configured at start: inactive, disarmed;
        # `ros2 lifecycle set <namespace>/daq_bridge activate` arms it); in the
        # composed critical path the process drops the action's name remap, so the
        # EDO and the controller keep theirs
        actions.append(LifecycleNode(name=managed, **common) if managed else Node(**common))
    return actions


def generate_launch_description() -> LaunchDescription:
    args = [
        ("preset", "bench", "parameter preset: config/<preset>.yaml (bench | paper)"),
        ("plant", "sim", "sim | emulator (or can) | canopen | rig (the bridge on the rig's bus)"),
        ("rig", "", "the rig file of plant:=rig (config/rigs/example.yaml)"),
        ("controller", "", "controller.name (empty: gismc_ppc, on a rig the rig file's)"),
        ("trajectory", "sine", "trajectory.name: square, sine, eq38, chirp, pulse, constant"),
        ("duration", "10.0", "loop.duration_s: seconds of samples the plant runs"),
        ("gains", "", "tuned | paper (empty: paper on preset paper, else tuned)"),
        ("mode", "", "lockstep | realtime (empty: lockstep, realtime on a rig)"),
        ("compose", "", "none | control | all (empty: all in realtime, none in lockstep)"),
        ("namespace", "/elhs", "namespace of every node and topic"),
        ("nodes", ",".join(ALL_NODES), "comma-separated subset to start on this host"),
        ("config_dir", "", "directory of bench.yaml, paper.yaml, nodes.yaml"),
    ]
    return LaunchDescription(
        [
            DeclareLaunchArgument(name, default_value=value, description=doc)
            for name, value, doc in args
        ]
        + [OpaqueFunction(function=_nodes)]
    )
