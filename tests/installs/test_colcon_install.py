"""The workspace as a bench PC builds it: plain ``colcon build`` (copies, no
``--symlink-install``) into a fresh build and install tree, then a short lockstep run
started from that tree alone.

The build uses scripts/colcon_build.sh (the command of ``make setup`` without
``--symlink-install``) with ``--build-base``/``--install-base`` in a temporary
directory. The run's environment is scripts/env.sh with ``ELHS_INSTALL_BASE`` set
to that tree, sourced from a shell without the workspace: ROS (the .venv or
/opt/ros/jazzy) plus the fresh tree, neither src/ nor the workspace's install/ on
any path. The build takes about 20 s on two cores, the run about 7 s.
"""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest
from install_util import (
    ROOT,
    SRC,
    bare_env,
    build_type,
    console_scripts,
    is_inside,
    package_dirs,
    path_list,
    sourced_env,
)

BUILD_TIMEOUT_S = 600.0
RUN_TIMEOUT_S = 180.0
PYTHON_PACKAGES = [p.name for p in package_dirs() if build_type(p) == "ament_python"]
# The modules the processes of a run import (nodes and orchestrator).
LOOP_MODULES = (
    "elhs_plant_sim.plant_node",
    "elhs_controller.edo_node",
    "elhs_controller.controller_node",
    "elhs_controller.composed",
    "elhs_bringup.critical_path",
    "elhs_daq_bridge.bridge_node",
    "elhs_bringup.recorder",
    "elhs_bringup.run",
)


@dataclass
class FreshInstall:
    install: Path
    env: dict[str, str]  # scripts/env.sh over the fresh tree, nothing of the workspace


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> FreshInstall:
    base = tmp_path_factory.mktemp("colcon")
    env = bare_env()
    env["COLCON_LOG_PATH"] = str(base / "log")
    proc = subprocess.run(
        [
            str(ROOT / "scripts" / "colcon_build.sh"),
            "--build-base",
            str(base / "build"),
            "--install-base",
            str(base / "install"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=BUILD_TIMEOUT_S,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    run_env = sourced_env(env, ELHS_INSTALL_BASE=str(base / "install"))
    return FreshInstall(base / "install", run_env)


def _site_packages(install: Path, pkg: str) -> Path:
    found = sorted((install / pkg / "lib").glob("python3*/site-packages"))
    assert len(found) == 1, f"{pkg}: no single site-packages in {install / pkg / 'lib'}"
    return found[0]


def _python(env: dict[str, str], code: str, cwd: Path) -> str:
    proc = subprocess.run(
        ["python", "-c", code], env=env, cwd=cwd, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_plain_build_installs_every_module_as_a_copy(fresh: FreshInstall, pkg: str) -> None:
    source = SRC / pkg / pkg
    site = _site_packages(fresh.install, pkg) / pkg
    wanted = {p.relative_to(source) for p in source.rglob("*.py")}
    installed = {p.relative_to(site) for p in site.rglob("*.py")}
    assert wanted - installed == set(), f"{pkg}: modules missing from the install"
    for rel in wanted:
        assert not (site / rel).is_symlink(), f"{pkg}/{rel} is a symlink"
    for name in console_scripts(SRC / pkg):
        exe = fresh.install / pkg / "lib" / pkg / name
        assert exe.is_file(), f"ros2 run {pkg} {name}: no {exe}"


def test_run_environment_holds_the_fresh_tree_and_no_workspace_path(
    fresh: FreshInstall, tmp_path: Path
) -> None:
    env = fresh.env
    python_path = path_list(env, "PYTHONPATH")
    assert any(is_inside(p, fresh.install) for p in python_path), python_path
    # only the fresh tree and (system ROS) /opt/ros/jazzy
    assert all(is_inside(p, fresh.install) or p.startswith("/opt/ros/") for p in python_path), (
        python_path
    )
    for name in ("PYTHONPATH", "AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH", "LD_LIBRARY_PATH"):
        for p in path_list(env, name):
            for where in ("src", "install", "build"):
                assert not is_inside(p, ROOT / where), f"{name} holds {p}"
    # Every package, its modules and its ament prefix come from the fresh tree.
    packages = [*PYTHON_PACKAGES, "elhs_msgs"]
    code = (
        "import importlib, sys\n"
        "from ament_index_python.packages import get_package_prefix\n"
        f"for pkg in {packages!r}:\n"
        "    print(pkg, importlib.import_module(pkg).__file__, get_package_prefix(pkg))\n"
        "print('sys.path', *sys.path)\n"
    )
    lines = _python(env, code, tmp_path).splitlines()
    for line in lines[:-1]:
        pkg, module_file, prefix = line.split()
        assert is_inside(module_file, fresh.install), line
        assert Path(prefix) == fresh.install / pkg, line
    for entry in lines[-1].split()[1:]:  # (the empty entry, the cwd, prints as nothing)
        for where in ("src", "install", "build"):
            assert not is_inside(entry, ROOT / where), f"sys.path holds {entry}"


def test_the_loop_imports_no_matplotlib(fresh: FreshInstall, tmp_path: Path) -> None:
    code = (
        "import importlib, sys\n"
        f"for name in {LOOP_MODULES!r}:\n"
        "    importlib.import_module(name)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))\n"
    )
    assert _python(fresh.env, code, tmp_path).strip() == "[]"


def _mcap_counts(path: Path) -> dict[str, int]:
    """Messages per topic, read from the MCAP file itself (its summary section)."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None, f"{path}: no summary"
    channels = summary.channels
    return {channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}


def test_lockstep_run_from_the_fresh_install_tree(
    fresh: FreshInstall, ros_module_env: dict[str, str], tmp_path: Path
) -> None:
    env = dict(fresh.env)
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "PYTHONUNBUFFERED"):
        env[key] = ros_module_env[key]
    out = tmp_path / "runs"
    args = ["--duration", "0.5", "--controller", "pid", "--quiet", "--out", str(out)]
    proc = subprocess.run(
        ["python", "-m", "elhs_bringup.run", *args],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
    )
    runs = sorted(out.iterdir()) if out.is_dir() else []
    logs = "".join(
        f"\n--- {log.name}\n{log.read_text(errors='replace')[-2000:]}"
        for run in runs
        for log in sorted((run / "logs").glob("*.log"))
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr + logs
    assert len(runs) == 1, runs
    summary = json.loads((runs[0] / "summary.json").read_text())
    assert summary["samples"] == 500 and summary["missing_messages"] == 0, summary
    assert not summary["metrics"]["diverged"]
    bags = sorted(runs[0].glob("*.mcap"))
    assert len(bags) == 1, bags
    counts = _mcap_counts(bags[0])
    for topic in ("/elhs/state", "/elhs/command", "/elhs/estimate", "/elhs/status"):
        assert counts.get(topic) == 500, counts
