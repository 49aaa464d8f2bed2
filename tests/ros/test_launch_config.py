"""config/nodes.yaml, the nodes' parameter declarations and launch/suite.launch.py agree.

ros2launch is not installable here, so the launch file is checked statically: it builds
its processes from elhs_bringup.layout, as make run does, every program of which
exists in the colcon install (``lib/<package>/<exe>``, where ``ros2 run`` looks), and
it reads the same parameter files as ``make run``.
"""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import yaml
from ament_index_python.packages import get_package_prefix

from elhs_bringup.layout import COMPOSE, PLANT_NAMES, PROGRAMS, layout_for
from elhs_core.errors import ParameterError
from elhs_core.node_params import node_defaults
from elhs_core.paramfile import render_nodes_config
from elhs_ros.parameters import plain_value

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "src" / "elhs_bringup" / "launch" / "suite.launch.py"


def _flat(tree: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_nodes_yaml_matches_the_declared_node_parameters() -> None:
    data = yaml.safe_load((ROOT / "config" / "nodes.yaml").read_text())
    given = _flat(data["/**"]["ros__parameters"])
    declared = node_defaults()
    assert set(given) == set(declared)
    for name, value in given.items():
        assert plain_value(value) == declared[name], name
    # generated from the declarations, not edited by hand
    assert (ROOT / "config" / "nodes.yaml").read_text() == render_nodes_config()


def test_every_program_of_every_layout_is_installed() -> None:
    """elhs_bringup.layout against the colcon install: each program of each runnable
    plant, layout and mode is a console script where ``ros2 run`` looks, and its module
    imports (the orchestrator's fallback)."""
    seen = set()
    for plant in PLANT_NAMES:
        for compose in COMPOSE:
            for mode in ("lockstep", "realtime"):
                try:
                    layout = layout_for(plant, compose, mode)
                except ParameterError:
                    continue
                for program in layout.ros_programs():
                    seen.add(program.name)
                    exe = Path(get_package_prefix(program.package)) / "lib" / program.package
                    assert (exe / program.executable).is_file(), program
                    assert importlib.util.find_spec(program.module.split()[0]) is not None, program
                assert set(layout.node_names()) >= {"recorder", "edo", "controller"}
                assert layout.plant_node in layout.node_names()
    assert seen == set(PROGRAMS)
    # the rig: the bridge and the recorder, nothing else
    rig = layout_for("rig", None, "realtime")
    assert rig.programs() == ["recorder", "critical_path_can"]


def test_launch_file_builds_from_the_layout_and_the_config() -> None:
    """The launch file holds no copy of the layout rules: no executable names, the
    programs from layout_for, and the same parameter files as make run."""
    text = LAUNCH.read_text()
    tree = ast.parse(text)
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)}
    nodes = {n for p in PROGRAMS.values() for n in p.nodes}  # names it may give (nodes:=)
    assert not strings & ({p.executable for p in PROGRAMS.values()} - nodes)
    called = {
        n.func.id if isinstance(n.func, ast.Name) else getattr(n.func, "attr", "")
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
    }
    assert {"layout_for", "ros_programs", "load_rig", "rig_params"} <= called
    assert '"nodes.yaml"' in text and 'f"{preset}.yaml"' in text
    for preset in ("bench", "paper"):
        assert (ROOT / "config" / f"{preset}.yaml").is_file()
    compile(text, str(LAUNCH), "exec")


def test_launch_file_takes_the_gains_of_make_run() -> None:
    """``gains:=`` is declared and resolved by the same functions as ``make run``."""
    tree = ast.parse(LAUNCH.read_text())
    declared = {
        node.elts[0].value
        for node in ast.walk(tree)
        if isinstance(node, ast.Tuple)
        and len(node.elts) == 3
        and isinstance(node.elts[0], ast.Constant)
    }
    assert "gains" in declared
    called = {
        node.func.id
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    }
    assert {"choose_gain_set", "gain_values"} <= called
