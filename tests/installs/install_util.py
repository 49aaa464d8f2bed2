"""Helpers of the install tests: environments without the workspace, package metadata."""

from __future__ import annotations

import ast
import os
import subprocess
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"
LOCK = ROOT / "requirements" / "lock.txt"

# What scripts/env.sh, /opt/ros/jazzy/setup.bash, a venv or a colcon overlay set.
_SET_BY_WORKSPACE = {
    "PYTHONPATH",
    "PYTHONHOME",
    "AMENT_PREFIX_PATH",
    "CMAKE_PREFIX_PATH",
    "LD_LIBRARY_PATH",
    "PKG_CONFIG_PATH",
    "VIRTUAL_ENV",
    "RMW_IMPLEMENTATION",
    "_ROS_WHEELS_BOOTSTRAP_COMPLETE",
    "ELHS_ROOT",
    "ELHS_ROS_SOURCE",
    "ELHS_INSTALL_BASE",
    "ELHS_NO_OVERLAY",
}


def is_inside(path: str | Path, parent: Path) -> bool:
    try:
        Path(path).resolve().relative_to(parent.resolve())
    except ValueError:
        return False
    return True


def bare_env() -> dict[str, str]:
    """This process's environment without ROS, the workspace venv and its overlay:
    what a shell has before it sources anything."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in _SET_BY_WORKSPACE and not k.startswith(("ROS_", "COLCON_"))
    }
    path = [
        p
        for p in env.get("PATH", "").split(os.pathsep)
        if p and not is_inside(p, ROOT) and not p.startswith("/opt/ros/")
    ]
    env["PATH"] = os.pathsep.join(path)
    return env


def sourced_env(base: Mapping[str, str], **extra: str) -> dict[str, str]:
    """The environment that ``. scripts/env.sh`` makes from ``base`` and ``extra``."""
    proc = subprocess.run(
        ["bash", "-c", '. "$1" && env -0', "env.sh", str(ROOT / "scripts" / "env.sh")],
        env={**base, **extra},
        capture_output=True,
        check=True,
        timeout=60,
    )
    out: dict[str, str] = {}
    for item in proc.stdout.decode().split("\0"):
        key, sep, value = item.partition("=")
        if sep:
            out[key] = value
    return out


def path_list(env: Mapping[str, str], name: str) -> list[str]:
    return [p for p in env.get(name, "").split(os.pathsep) if p]


# -- package metadata -------------------------------------------------------------------
def package_dirs() -> list[Path]:
    """src/<pkg>/ of every package (a package.xml)."""
    return sorted(p.parent for p in SRC.glob("*/package.xml"))


def build_type(pkg_dir: Path) -> str:
    node = ET.parse(pkg_dir / "package.xml").getroot().find("export/build_type")
    return "" if node is None or node.text is None else node.text.strip()


def xml_depends(pkg_dir: Path, tags: tuple[str, ...] = ("depend", "exec_depend")) -> set[str]:
    """The package.xml keys of the given dependency tags."""
    root = ET.parse(pkg_dir / "package.xml").getroot()
    return {(e.text or "").strip() for tag in tags for e in root.findall(tag)}


def _setup_call(pkg_dir: Path) -> ast.Call:
    tree = ast.parse((pkg_dir / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "setup":
            return node
    raise AssertionError(f"{pkg_dir}/setup.py calls no setup()")


def _setup_keyword(pkg_dir: Path, name: str) -> ast.expr | None:
    return next((k.value for k in _setup_call(pkg_dir).keywords if k.arg == name), None)


def install_requires(pkg_dir: Path) -> set[str]:
    """setup.py's install_requires (names, as written)."""
    value = _setup_keyword(pkg_dir, "install_requires")
    return set() if value is None else set(ast.literal_eval(value))


def console_scripts(pkg_dir: Path) -> dict[str, str]:
    """setup.py's console_scripts: executable name -> ``module:function``."""
    value = _setup_keyword(pkg_dir, "entry_points")
    if value is None:
        return {}
    entries = ast.literal_eval(value).get("console_scripts", [])
    out: dict[str, str] = {}
    for entry in entries:
        name, _, target = entry.partition("=")
        out[name.strip()] = target.strip()
    return out
