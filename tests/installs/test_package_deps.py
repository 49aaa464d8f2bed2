"""Each package declares what its code imports, and nothing else (package.xml, and for
the pip-installable packages setup.py's install_requires too).

The imports are read with ``ast`` from every module of ``src/<pkg>/<pkg>/`` and from
``src/<pkg>/launch/``: top-level names of ``import`` and ``from ... import``,
without the standard library, ``__future__`` and the package itself. ROS packages are
imported under their own name; third-party modules map to their rosdep key and pip
name below. What a package needs without importing it, and imports that are
optional, are listed with the reason.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest
from install_util import (
    SRC,
    build_type,
    install_requires,
    package_dirs,
    xml_depends,
)

# import name -> (package.xml rosdep key, pip distribution name)
THIRD_PARTY = {
    "numpy": ("python3-numpy", "numpy"),
    "scipy": ("python3-scipy", "scipy"),
    "yaml": ("python3-yaml", "PyYAML"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    "mcap": ("python3-mcap-pip", "mcap"),
    "rosbags": ("python3-rosbags-pip", "rosbags"),
    "numba": ("python3-numba", "numba"),
    "can": ("python3-can", "python-can"),
    "cantools": ("python3-cantools", "cantools"),
    "can_remote": ("python3-can-remote-pip", "python-can-remote"),
    "canopen": ("python3-canopen-pip", "canopen"),
    "dask": ("python3-dask", "dask"),
    "distributed": ("python3-distributed", "distributed"),
}
# Imported under their package name (ROS packages, the workspace's own).
ROS_PACKAGES = {
    "rclpy",
    "std_msgs",
    "std_srvs",
    "diagnostic_msgs",
    "rosgraph_msgs",
    "rcl_interfaces",
    "builtin_interfaces",
    "lifecycle_msgs",
    "ament_index_python",
    "launch",
    "launch_ros",
    *(p.name for p in package_dirs()),
}
# Needed at run time without an import statement.
RUNTIME_ONLY = {
    "elhs_bringup": {
        "rosgraph_msgs": "the recorder records /clock, its type imported by name",
        "elhs_plant_sim": "run.py and suite.launch.py start its executable",
        "elhs_controller": "run.py and suite.launch.py start its executables",
    },
}
# Imported when present, with a fallback when not.
OPTIONAL = {
    "elhs_core": {"numba": "plant_kernel.py compiles with it when installed, else CPython"},
    "elhs_lab": {"ament_index_python": "bag.py falls back to AMENT_PREFIX_PATH"},
}
# Installed with pip (setup.py install_requires is what pip installs).
PIP_PACKAGES = ("elhs_core", "elhs_lab")
# The packages of the closed loop (plant, EDO, controller): no plotting anywhere below.
LOOP_PACKAGES = ("elhs_core", "elhs_ros", "elhs_plant_sim", "elhs_controller")

# Mismatches in package.xml files that are being rewritten elsewhere. The tests
# expect exactly these and report them as xfail; fix the package.xml, then drop
# the entry (a test fails once the mismatch is gone, so the entry cannot linger).
PENDING: dict[tuple[str, str], set[str]] = {}

PYTHON_PACKAGES = [p.name for p in package_dirs() if build_type(p) == "ament_python"]


def _sources(pkg: str) -> list[Path]:
    root = SRC / pkg
    return sorted([*(root / pkg).rglob("*.py"), *(root / "launch").glob("*.py")])


def imports(pkg: str) -> dict[str, list[str]]:
    """Top-level module imported -> where (file:line), without stdlib and ``pkg``."""
    out: dict[str, list[str]] = {}
    for path in _sources(pkg):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top in sys.stdlib_module_names or top in ("__future__", pkg):
                    continue
                where = f"{path.relative_to(SRC)}:{node.lineno}"
                out.setdefault(top, []).append(where)
    return out


def _key(module: str) -> str:
    if module in THIRD_PARTY:
        return THIRD_PARTY[module][0]
    assert module in ROS_PACKAGES, (
        f"import of {module}: unknown module; add it to THIRD_PARTY (rosdep key, pip name)"
        " or ROS_PACKAGES"
    )
    return module


def _expect(pkg: str, kind: str, found: set[str], what: str) -> None:
    pending = PENDING.get((pkg, kind), set())
    assert found == pending, f"{pkg}/package.xml {what}: {sorted(found)}" + (
        f" (pending: {sorted(pending)})" if pending else ""
    )
    if pending:
        pytest.xfail(f"{pkg}/package.xml, pending fix: {what} {sorted(pending)}")


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_package_xml_declares_every_import(pkg: str) -> None:
    declared = xml_depends(SRC / pkg)
    optional = OPTIONAL.get(pkg, {})
    missing = {_key(m) for m in imports(pkg) if m not in optional and _key(m) not in declared}
    where = {_key(m): w[0] for m, w in imports(pkg).items()}
    _expect(pkg, "missing", missing, f"lacks <exec_depend> for {[where[k] for k in missing]}")


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_package_xml_declares_nothing_unused(pkg: str) -> None:
    used = {_key(m) for m in imports(pkg)} | set(RUNTIME_ONLY.get(pkg, {}))
    unused = xml_depends(SRC / pkg) - used
    _expect(pkg, "unused", unused, "declares what the package neither imports nor runs")


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_install_requires_is_what_pip_must_install(pkg: str) -> None:
    requires = install_requires(SRC / pkg)
    if pkg not in PIP_PACKAGES:
        # ament_python: dependencies belong in package.xml (colcon and rosdep read it)
        assert requires <= {"setuptools"}, f"{pkg}/setup.py install_requires {requires}"
        return
    optional = OPTIONAL.get(pkg, {})
    wanted = set()
    for module in imports(pkg):
        if module in optional:
            continue
        assert module in THIRD_PARTY or module in PIP_PACKAGES, (
            f"{pkg} imports {module}, which pip cannot install: {pkg} must stay ROS-free"
        )
        wanted.add(THIRD_PARTY[module][1] if module in THIRD_PARTY else module)
    assert requires == wanted, f"{pkg}/setup.py install_requires"


def _closure(pkg: str) -> set[str]:
    """Every package.xml key reached from ``pkg`` through the workspace's packages."""
    names = {p.name for p in package_dirs()}
    seen: set[str] = set()
    todo = [pkg]
    while todo:
        for dep in xml_depends(SRC / todo.pop()):
            if dep not in seen:
                seen.add(dep)
                if dep in names:
                    todo.append(dep)
    return seen


@pytest.mark.parametrize("pkg", LOOP_PACKAGES)
def test_the_loop_needs_no_matplotlib(pkg: str) -> None:
    assert "matplotlib" not in imports(pkg)
    assert THIRD_PARTY["matplotlib"][0] not in _closure(pkg)
    assert "matplotlib" not in install_requires(SRC / pkg)


def test_the_import_reader_sees_imports() -> None:
    # the reader itself: elhs_ros imports rclpy, elhs_core imports numpy
    assert "rclpy" in imports("elhs_ros") and "numpy" in imports("elhs_core")
    assert "elhs_core" not in imports("elhs_core")
