"""Test the working tree: the core and node packages are imported from src/.

Fixtures shared by the multi-process tests (tests/ros, tests/installs): the
environment of a ROS child process.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from domains import PURPOSE_FUNCTION, PURPOSE_MODULE, domain_for

ROOT = Path(__file__).resolve().parents[1]
for pkg in (
    "elhs_core",
    "elhs_lab",
    "elhs_ros",
    "elhs_plant_sim",
    "elhs_controller",
    "elhs_bringup",
    "elhs_daq_bridge",
):
    path = str(ROOT / "src" / pkg)
    if path not in sys.path:
        sys.path.insert(0, path)


def _ros_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def ros_child_env() -> dict[str, str]:
    """Environment for ROS child processes: this host only, a domain of their own
    (``domains.domain_for``)."""
    return _ros_env(domain_for(PURPOSE_FUNCTION))


@pytest.fixture(scope="module")
def ros_module_env() -> dict[str, str]:
    """As ``ros_child_env``, for a module-scoped run: a domain of its own."""
    return _ros_env(domain_for(PURPOSE_MODULE))
