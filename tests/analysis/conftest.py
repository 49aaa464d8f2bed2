"""The bags of the analysis tests: two short lockstep runs of the suite, recorded once per
session (about 20 s), and helpers to run the command-line tools."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from domains import PURPOSE_BAGS, domain_for

ROOT = Path(__file__).resolve().parents[2]
RUN_TIMEOUT_S = 180.0


@dataclass
class Bags:
    pid: Path  # pid on eq. 37, 1.5 s
    gismc: Path  # gismc_ppc on a 10 mm square wave of period 1 s (steps at 0.5, 1 s), 1.5 s
    env: dict[str, str]


def ros_env(purpose: int) -> dict[str, str]:
    """A ROS child environment on this host only, with a domain of its own
    (``domains.domain_for``: ``PURPOSE_BAGS`` or ``PURPOSE_PLAY``)."""
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain_for(purpose)),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
        PYTHONUNBUFFERED="1",
    )
    return env


def record(env: dict[str, str], out: Path, *args: str) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    before = set(out.iterdir())
    proc = subprocess.run(
        [sys.executable, "-m", "elhs_bringup.run", "--out", str(out), "--quiet", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
    )
    new = [p for p in out.iterdir() if p not in before and p.is_dir()]
    assert proc.returncode == 0 and len(new) == 1, proc.stdout + proc.stderr
    return new[0]


@pytest.fixture(scope="session")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Bags:
    env = ros_env(PURPOSE_BAGS)
    out = tmp_path_factory.mktemp("runs")
    pid = record(env, out, "--controller", "pid", "--trajectory", "sine", "--duration", "1.5")
    # 10 mm steps in mid-stroke: the rod stays off its end stops (where the offline
    # runner would stop the run early)
    square = ["--set", "trajectory.period_s=1.0", "--set", "trajectory.amplitude_m=0.01",
              "--set", "trajectory.offset_m=0.005"]  # fmt: skip
    gismc = record(env, out, "--controller", "gismc_ppc", "--trajectory", "square",
                   "--duration", "1.5", *square)  # fmt: skip
    return Bags(pid, gismc, env)


def analyze(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """``python -m elhs_lab.analysis.cli ARGS`` (the ``elhs-analyze`` command)."""
    return subprocess.run(
        [sys.executable, "-m", "elhs_lab.analysis.cli", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
