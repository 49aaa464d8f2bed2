"""The ROS-free packages as a user installs them: ``pip install`` into a plain venv
(``python -m venv``, no system site-packages, no ROS), then runs from that venv.

First elhs_core alone (it must install and run a closed loop without matplotlib),
then elhs_lab on top (the offline ``sim`` CLI). pip resolves the dependencies from
the configured index, constrained to requirements/lock.txt. The sources are copied
to a temporary directory first, so pip's in-tree build leaves nothing in src/.
pip does not byte-compile (``--no-compile``: the venv's few processes compile what
they import): 80 s here instead of 112 s.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from install_util import LOCK, ROOT, SRC, bare_env, is_inside

PIP_TIMEOUT_S = 600.0

# Run in the venv: a closed loop of the core, what it can import, where from.
PROBE = """
import importlib.util, json, sys
from elhs_core.params import from_mapping
from elhs_core.runner import run_closed_loop
result = run_closed_loop(from_mapping({"controller.name": "pid", "loop.duration_s": 0.5}))
print(json.dumps({
    "samples": len(result.series["t_s"]),
    "diverged": result.metrics.diverged,
    "found": {m: importlib.util.find_spec(m) is not None
              for m in ("matplotlib", "rclpy", "elhs_msgs", "elhs_lab")},
    "loaded": sorted({m.split(".")[0] for m in sys.modules}),
    "sys_path": sys.path,
}))
"""


@dataclass
class Venv:
    root: Path
    env: dict[str, str]

    @property
    def python(self) -> str:
        return str(self.root / "bin" / "python")

    def run(
        self, *args: str, cwd: Path, timeout: float = 300.0
    ) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [self.python, *args],
            env=self.env,
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    def pip_install(self, *paths: Path, cwd: Path) -> None:
        proc = self.run(
            "-m", "pip", "install", "--progress-bar", "off", "--no-compile", "-c", str(LOCK),
            *map(str, paths), cwd=cwd, timeout=PIP_TIMEOUT_S,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]


@dataclass
class CoreOnly:
    venv: Venv
    probe: dict[str, Any]
    rclpy_import: subprocess.CompletedProcess[str]
    sources: dict[str, Path]


def _base_python() -> str:
    """The interpreter the workspace venv was made from (not the venv itself)."""
    return str(getattr(sys, "_base_executable", "") or sys.executable)


def _copy_sources(dest: Path) -> dict[str, Path]:
    out = {}
    for pkg in ("elhs_core", "elhs_lab"):
        out[pkg] = dest / pkg
        shutil.copytree(
            SRC / pkg, out[pkg], ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info")
        )
    return out


@pytest.fixture(scope="module")
def core_only(tmp_path_factory: pytest.TempPathFactory) -> CoreOnly:
    """A plain venv with ``pip install elhs_core``, probed before elhs_lab comes in."""
    base = tmp_path_factory.mktemp("pip")
    env = bare_env()
    subprocess.run(
        [_base_python(), "-m", "venv", str(base / "venv")], env=env, check=True, timeout=120
    )
    venv = Venv(base / "venv", env)
    sources = _copy_sources(base / "src")
    venv.pip_install(sources["elhs_core"], cwd=base)
    probe = venv.run("-c", PROBE, cwd=base)
    assert probe.returncode == 0, probe.stdout + probe.stderr
    rclpy_import = venv.run("-c", "import rclpy", cwd=base)
    return CoreOnly(venv, json.loads(probe.stdout), rclpy_import, sources)


def test_core_alone_installs_and_runs_a_closed_loop_without_matplotlib(
    core_only: CoreOnly,
) -> None:
    probe = core_only.probe
    assert probe["samples"] == 500 and probe["diverged"] is False, probe
    assert probe["found"] == {
        "matplotlib": False,
        "rclpy": False,
        "elhs_msgs": False,
        "elhs_lab": False,
    }
    assert "matplotlib" not in probe["loaded"]
    for entry in filter(None, probe["sys_path"]):
        assert not is_inside(entry, ROOT), f"the venv's sys.path holds {entry}"


def test_plain_venv_has_no_ros(core_only: CoreOnly) -> None:
    proc = core_only.rclpy_import
    assert proc.returncode != 0 and "No module named 'rclpy'" in proc.stderr, proc.stderr


def test_lab_installs_and_runs_the_offline_sim_cli(core_only: CoreOnly, tmp_path: Path) -> None:
    venv = core_only.venv
    venv.pip_install(core_only.sources["elhs_core"], core_only.sources["elhs_lab"], cwd=tmp_path)
    out = tmp_path / "sim"
    proc = venv.run(
        "-m", "elhs_lab.cli", "sim", "--controller", "pid", "--duration", "0.5",
        "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["controller"] == "pid" and metrics["duration_s"] == 0.5
    assert metrics["metrics"]["diverged"] is False
    assert (out / "plot.png").stat().st_size > 0 and (out / "timeseries.npz").is_file()
    controllers = venv.run("-c", "import elhs_core.controllers.pid", cwd=tmp_path)
    assert controllers.returncode == 0, controllers.stderr
    rclpy_import = venv.run("-c", "import rclpy", cwd=tmp_path)
    assert rclpy_import.returncode != 0, "rclpy is importable in the plain venv"


def test_lab_analyzes_a_bag_without_ros(core_only: CoreOnly, tmp_path: Path) -> None:
    """``elhs-analyze`` (the console script) and ``verify`` in the plain venv, on a bag in
    the recorder's layout (written here from an offline run: no ROS process)."""
    from synth_bag import write_bag

    venv = core_only.venv
    if venv.run("-c", "import elhs_lab.analysis.analyze", cwd=tmp_path).returncode != 0:
        venv.pip_install(
            core_only.sources["elhs_core"], core_only.sources["elhs_lab"], cwd=tmp_path
        )
    bag = write_bag(tmp_path / "bag")
    exe = str(venv.root / "bin" / "elhs-analyze")
    proc = subprocess.run(
        [exe, str(bag), "--out", str(tmp_path / "out")],
        env=venv.env, cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = Path(proc.stdout.strip().splitlines()[-1])
    assert report == tmp_path / "out" / "report.html" and "data:image/png" in report.read_text()
    runs = json.loads((tmp_path / "out" / "runs.json").read_text())
    assert runs[0]["samples"] == 500 and runs[0]["metrics"]["rmse_mm"] > 0
    verify = subprocess.run(
        [exe, "verify", str(bag)], env=venv.env, cwd=tmp_path, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip
    assert verify.returncode == 0 and "bit-identical" in verify.stdout, verify.stdout
    bad = subprocess.run(
        [exe, str(tmp_path)], env=venv.env, cwd=tmp_path, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip
    assert bad.returncode == 2 and str(tmp_path) in bad.stderr, bad.stderr
