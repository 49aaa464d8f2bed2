"""config/nodes.yaml, the nodes' parameter declarations and launch/suite.launch.py agree.

ros2launch is not installable here, so the launch file is checked statically: every
executable it starts exists in the colcon install (``lib/<package>/<exe>``, where
``ros2 run`` looks), and it reads the same parameter files as ``make run``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import yaml
from ament_index_python.packages import get_package_prefix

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


def test_launch_file_starts_installed_executables_with_the_config() -> None:
    tree = ast.parse(LAUNCH.read_text())
    pairs = {
        (node.elts[0].value, node.elts[1].value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Tuple)
        and len(node.elts) == 3
        and all(isinstance(e, ast.Constant) and isinstance(e.value, str) for e in node.elts)
        and str(node.elts[0].value).startswith("elhs_")
    }
    assert {exe for _, exe in pairs} == {
        "plant_sim",
        "recorder",
        "edo",
        "controller",
        "edo_controller",
        "critical_path_sim",
    }
    for package, exe in pairs:
        assert (Path(get_package_prefix(package)) / "lib" / package / exe).is_file(), exe
    text = LAUNCH.read_text()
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
