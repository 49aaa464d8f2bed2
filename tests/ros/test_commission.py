"""``make commission RIG=<file>`` against the bench emulator started apart (the rig's
DAQ on its loopback UDP bus), clean and with each wiring fault injected: each fault is
caught by the step that should catch it, with its cause.

The emulator's rod starts mid-stroke (10 mm) with no external load, as a rig is
commissioned: armed at 0 V the valve's null bias moves the rod a few mm/s, and from the
retracted end the pre-arm checks refuse to arm. The test rig file is the template on
that bus with 50 ms bridge watchdogs: with the default 5 ms this 2-core machine latches
a watchdog fault now and then under the loop over CAN (docs/bridge.md), and a step that
sees a fault fails.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from browser import screenshot
from suite_util import kill_group, loopback_rig_file, one_line_error, start_emulator

from elhs_bringup.run import free_port

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "config" / "rigs" / "example.yaml"
MID_STROKE = ["--set", "plant.initial_position_m=0.01", "--set", "plant.load=false"]


def _rig_file(tmp_path: Path, bridge_port: int, daq_port: int) -> Path:
    return loopback_rig_file(
        tmp_path, bridge_port, daq_port, command_timeout_s=0.05, sensor_timeout_s=0.05
    )


def commission(
    env: dict[str, str], tmp_path: Path, emulator_args: list[str], *args: str
) -> tuple[int, str, dict[str, Any], Path]:
    bridge_port, daq_port = free_port(), free_port()
    emulator = start_emulator(
        env, tmp_path / "emulator.ready", daq_port, bridge_port, [*MID_STROKE, *emulator_args]
    )
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "elhs_bringup.commission", "--rig",
             str(_rig_file(tmp_path, bridge_port, daq_port)), "--out", str(tmp_path / "out"),
             *args],
            env=env, capture_output=True, text=True, timeout=240,
        )  # fmt: skip
    finally:
        kill_group(emulator)
    text = proc.stdout + proc.stderr
    (folder,) = (tmp_path / "out" / "loopback").iterdir()
    return proc.returncode, text, json.loads((folder / "commission.json").read_text()), folder


STEPS = [
    "bus",
    "sensors at rest",
    "DAQ output watchdog",
    "estop",
    "polarity and gain",
    "first closed-loop motion",
]


@pytest.mark.realtime
def test_a_clean_rig_passes_every_step_and_the_report_shows_them(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    code, text, report, folder = commission(ros_child_env, tmp_path, [])
    steps = {s["step"]: s for s in report["steps"]}
    assert list(steps) == STEPS, text
    for name in STEPS[:5]:
        assert steps[name]["passed"], (name, text)
    wd = next(c for c in steps["DAQ output watchdog"]["checks"] if c["name"] == "output cut after")
    assert 19.0 <= wd["value"] <= 22.0, wd  # the emulator's 20 ms watchdog, on its own tick
    moves = [c["value"] for c in steps["polarity and gain"]["checks"] if c["name"].endswith("rod")]
    assert [np.sign(v) for v in moves] == [1, -1, -1, 1] and min(map(abs, moves)) > 1.0, moves
    # the first closed-loop motion is the real loop over CAN: it tracked; its run's own
    # exit is 0, or 4 with safety events of this machine (docs/bridge.md), reported
    fm = steps["first closed-loop motion"]
    checks = {c["name"]: c for c in fm["checks"]}
    if fm["passed"]:
        assert checks["RMSE"]["passed"] and checks["max |e|"]["passed"], fm
        assert code == 0 and report["passed"] and "every step passed" in text
    else:  # the controller's safe commands replaced its output: its tracking is not judged
        assert code == 1 and "safety events" in fm["message"], fm
        assert "RMSE" in checks and "max |e|" in checks, fm
    assert (folder / "commission.html").is_file()
    assert list((folder / "first_motion").glob("*/summary.json"))
    _screenshot(folder / "commission.html", tmp_path)


WIRING = [
    (["--wiring", "dead-p1"], "sensors at rest", "a pressure transducer reads nothing",
     "P1 reads 0.00 MPa"),
    # the rod at 2 mm reads -3 mm: outside the soft stroke at rest
    (["--set", "plant.initial_position_m=0.002", "--position-offset-mm", "-5"],
     "sensors at rest", "the rod reads outside the soft stroke", "-3.00 mm at rest"),
    (["--wiring", "no-watchdog"], "DAQ output watchdog",
     "the DAQ's output watchdog did not cut the output", "kept its output enabled"),
    (["--wiring", "reversed-valve"], "polarity and gain", "the rod moved against the command",
     "moved the rod against the command"),
    (["--wiring", "swapped-pressures"], "polarity and gain",
     "P1 and P2 answered the wrong way round", "P1 answered as P2 should"),
]  # fmt: skip


@pytest.mark.realtime
@pytest.mark.parametrize(("fault", "step", "cause", "message"), WIRING, ids=lambda v: str(v))
def test_each_wiring_fault_is_caught_by_its_step(
    ros_child_env: dict[str, str],
    tmp_path: Path,
    fault: list[str],
    step: str,
    cause: str,
    message: str,
) -> None:
    code, text, report, _ = commission(ros_child_env, tmp_path, fault)
    assert code == 1, text
    failed = report["steps"][-1]
    assert failed["step"] == step and not failed["passed"], text
    assert failed["cause"] == cause and message in failed["message"], failed
    assert all(s["passed"] for s in report["steps"][:-1]), text
    assert f"commission: FAILED at {step}: " in text and "check: " in text
    assert "first closed-loop motion" in report["not_run"]


def test_a_bad_rig_file_is_refused_before_anything_starts(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    data = yaml.safe_load(EXAMPLE.read_text())
    data["bridge"]["sensor_timeout_s"] = 5.0
    rig = tmp_path / "bad.yaml"
    rig.write_text(yaml.safe_dump(data))
    proc = subprocess.run(
        [sys.executable, "-m", "elhs_bringup.commission", "--rig", str(rig), "--out",
         str(tmp_path / "out")],
        env=ros_child_env, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    line = one_line_error(proc)
    assert line.startswith("error: bridge.sensor_timeout_s = 5.0"), line
    assert not (tmp_path / "out").exists()


def _screenshot(page: Path, tmp_path: Path) -> None:
    """The report in a real browser: its screenshot has the steps' tables and the
    polarity figure (colored plot lines)."""
    shot = screenshot(page, tmp_path / "commission.png", tmp_path / "profile", "1200,3000")
    if shot is None:
        return
    shutil.copy(shot, page.with_name("commission_screenshot.png"))  # for a person to look at
    from matplotlib.image import imread

    img = imread(str(shot))[..., :3]
    colored = float(np.mean(np.ptp(img, axis=2) > 0.25))
    assert float(img.std()) > 0.05 and colored > 0.001, colored


def test_the_calibration_is_written_to_the_rig_file_with_its_comments(tmp_path: Path) -> None:
    from elhs_bringup.commission import write_calibration
    from elhs_core.errors import ParameterError
    from elhs_core.rig import load_rig

    rig = tmp_path / "rig.yaml"
    rig.write_text(EXAMPLE.read_text())
    backup = write_calibration(rig, 0.0498, 5.12)
    assert backup.read_text() == EXAMPLE.read_text()
    text = rig.read_text()
    assert "  position_gain: 0.0498\n" in text and "  position_offset_v: 5.12\n" in text
    assert text.count("\n") == EXAMPLE.read_text().count("\n")  # the comments kept
    loaded = load_rig(rig)
    assert loaded.bridge["bridge.position_gain"] == 0.0498
    # an offset the schema refuses (0-10 V): the rig file as it was
    before = rig.read_text()
    with pytest.raises(ParameterError, match="position_offset_v"):
        write_calibration(rig, 0.05, 12.0)
    assert rig.read_text() == before


@pytest.mark.realtime
def test_a_calibration_whose_rod_did_not_move_is_refused(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    bridge_port, daq_port = free_port(), free_port()
    emulator = start_emulator(
        ros_child_env, tmp_path / "emulator.ready", daq_port, bridge_port, MID_STROKE
    )
    rig = _rig_file(tmp_path, bridge_port, daq_port)
    before = rig.read_text()
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "elhs_bringup.commission", "--rig", str(rig),
             "--out", str(tmp_path / "out"), "--calibrate=-2.5,22.5"],
            env=ros_child_env, input="\n\n", capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    finally:
        kill_group(emulator)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "calibration FAILED" in proc.stdout and "must be moved" in proc.stdout, proc.stdout
    assert rig.read_text() == before
