"""A bag in the recorder's layout, written without ROS from an offline closed loop
(:mod:`elhs_lab.bags.simbag`), for tests that must not start ROS processes."""

from __future__ import annotations

from pathlib import Path

from elhs_core.params import from_mapping
from elhs_lab.bags.simbag import write_offline_bag


def write_bag(bag_dir: Path, controller: str = "pid", duration_s: float = 0.5) -> Path:
    params = from_mapping({"controller.name": controller, "loop.duration_s": duration_s})
    return write_offline_bag(bag_dir, params, revision="synthetic")
