"""The elhs node suite for ``ros2 launch`` (bench PCs with a full ROS 2 Jazzy install).

    ros2 launch elhs_bringup suite.launch.py
    ros2 launch elhs_bringup suite.launch.py preset:=paper controller:=pid \
        trajectory:=square mode:=realtime compose:=control
    ros2 launch elhs_bringup suite.launch.py controller:=pidff gains:=paper

The same executables and parameter files as ``make run`` (``python -m
elhs_bringup.run``): ``config/<preset>.yaml`` (core sections) and ``config/nodes.yaml``
(node sections), namespace ``/elhs``, the gains of ``make run`` (``gains:=``).
Differences: the plant starts by itself once its endpoints are matched
(``plant_sim.autostart``), and nothing computes the summary at the end; run
``python -m elhs_lab.summary runs/<run>`` on the bag afterwards.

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
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from elhs_lab.experiments import choose_gain_set, gain_values

ALL_NODES = ("plant_sim", "edo", "controller", "recorder")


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
    wanted = LaunchConfiguration("nodes").perform(context).split(",")
    mode = LaunchConfiguration("mode").perform(context)
    compose = LaunchConfiguration("compose").perform(context).lower()
    if not compose:
        compose = "all" if mode == "realtime" else "none"
    if compose not in ("none", "control", "all") or (compose == "all" and mode != "realtime"):
        raise RuntimeError(
            f"compose:={compose}: none, control or all (all with mode:=realtime only)"
        )
    controller = LaunchConfiguration("controller").perform(context)
    overrides = {
        "mode": mode,
        "controller.name": controller,
        "trajectory.name": LaunchConfiguration("trajectory").perform(context),
        "loop.duration_s": float(LaunchConfiguration("duration").perform(context)),
    }
    # the same gains as make run: tuned on the bench preset, the preset's on paper
    gain_set = choose_gain_set(LaunchConfiguration("gains").perform(context), preset, False)
    if gain_set is not None:
        overrides.update(gain_values(controller, gain_set, preset, cfg / "tuned_gains.yaml"))
    params = [str(cfg / f"{preset}.yaml"), str(cfg / "nodes.yaml"), overrides]
    programs = [("elhs_bringup", "recorder", "recorder")]
    if compose == "all":
        if {"plant_sim", "edo", "controller"} & set(wanted):
            programs.append(("elhs_bringup", "critical_path_sim", "plant_sim"))
            wanted = [*wanted, "plant_sim"]
    else:
        programs.append(("elhs_plant_sim", "plant_sim", "plant_sim"))
    if compose == "control":
        if "edo" in wanted or "controller" in wanted:
            programs.append(("elhs_controller", "edo_controller", "edo"))
            wanted = [*wanted, "edo"]
    elif compose == "none":
        programs += [
            ("elhs_controller", "edo", "edo"),
            ("elhs_controller", "controller", "controller"),
        ]
    return [
        Node(
            package=package,
            executable=exe,
            namespace=namespace,
            parameters=params,
            output="screen",
            emulate_tty=True,
        )
        for package, exe, key in programs
        if key in wanted
    ]


def generate_launch_description() -> LaunchDescription:
    args = [
        ("preset", "bench", "parameter preset: config/<preset>.yaml (bench | paper)"),
        ("controller", "gismc_ppc", "controller.name (see elhs_core.params.CONTROLLER_NAMES)"),
        ("trajectory", "sine", "trajectory.name: square, sine, eq38, chirp, pulse, constant"),
        ("duration", "10.0", "loop.duration_s: seconds of samples the plant runs"),
        ("gains", "", "tuned | paper (empty: paper on preset paper, else tuned)"),
        ("mode", "lockstep", "lockstep | realtime"),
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
